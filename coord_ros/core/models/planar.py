"""How a model's inputs carry planar motion: the capability that the go-to-point law, the
deadlock resolution, twist commands and odometry read, instead of a model's name.

A :class:`PlanarMotion` is one of three ways (``way``):

* :data:`HOLONOMIC`: two inputs move ``x, y`` directly, ``(x', y') = B (u_a, u_b)`` with a
  constant invertible ``B`` (the single integrator: ``B = I``). A planar velocity turns by
  rotating it.
* :data:`HEADING`: the planar motion runs along a heading state ``theta``, ``(x', y') =
  s u_speed (cos theta, sin theta) + f0_xy``, and one input turns it, ``theta' = c u_turn``
  (the unicycle; the constant-speed unicycle, whose speed is its drift and which has no
  speed input; a boat in a current, whose current is its drift).
* :data:`STEERED`: as a heading model, but the heading turns through a steering angle
  ``phi``: ``theta' = s u_speed tan(phi) / l``, ``phi' = c u_turn`` (the kinematic car).

Built-in models state theirs (:meth:`~coord_ros.core.models.base.VehicleModel.
planar_motion`); a model written as formulas gets it from its fields by
:func:`find_planar_motion`, which checks the forms above at test states (a test finds each
built-in model's own this way). A model with no ``x, y`` or none of these forms has none:
the go-to-point law and the deadlock resolution refuse it, or leave it, by saying so.
"""
from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

HOLONOMIC, HEADING, STEERED = 'holonomic', 'heading', 'steered'
#: Why a model without a planar motion gets no goal law, twist or turn (for one-line errors).
UNKNOWN = ('its inputs carry no planar motion in a known way (two inputs moving x, y; a '
           "speed along a heading and a turn rate; or a car's speed and steering rate)")
#: A steered model's steering-rate gain [1/s] towards the steering angle that gives a turn
#: rate asked for (:meth:`PlanarMotion.inputs_for`).
STEER_GAIN = 2.0


@dataclass(frozen=True)
class PlanarMotion:
    """How a model's inputs carry planar motion (module docstring). Indices are positions in
    the model's own state and input vectors.

    Attributes:
        way: :data:`HOLONOMIC`, :data:`HEADING` or :data:`STEERED`.
        x, y: the planar states.
        heading: the heading state (``None`` for a holonomic model).
        speed: the input that drives along the heading (``None``: a constant speed, the
            planar drift; a holonomic model's first planar input).
        turn: the input that turns the heading (heading) or the steering angle (steered);
            a holonomic model's second planar input.
        speed_scale, turn_scale: ``s`` and ``c`` above.
        steer: the steering-angle state of a steered model; ``wheelbase``: its ``l``.
        planar: a holonomic model's ``B`` as ``((b11, b12), (b21, b22))``.
        drift_speed: a heading model without a speed input: its constant planar speed.
        current: whether a model with a speed input drifts in the plane besides (a boat in
            a current; its planar speed has no bound from its inputs alone).
    """

    way: str
    x: int
    y: int
    heading: Optional[int] = None
    speed: Optional[int] = None
    turn: Optional[int] = None
    speed_scale: float = 1.0
    turn_scale: float = 1.0
    steer: Optional[int] = None
    wheelbase: float = 1.0
    planar: tuple = ((1.0, 0.0), (0.0, 1.0))
    drift_speed: float = 0.0
    current: bool = False

    @property
    def turns(self):
        """Whether its direction of motion is a state that an input turns (not holonomic)."""
        return self.way != HOLONOMIC

    @property
    def takes_twist(self):
        """Whether it is driven by a body twist ``(linear.x, angular.z)`` as it stands: a
        heading model with a direct turn input (``cmd_vel`` of a differential-drive robot)."""
        return self.way == HEADING

    def inputs_for(self, n_inputs, p, linear_x, linear_y, angular_z):
        """The inputs (``n_inputs`` of them, the others 0) at state ``p`` that a twist asks
        for: a holonomic model's ``(linear_x, linear_y)`` in the world frame; a heading
        model's speed ``linear_x`` (a constant-speed model keeps its own) and turn rate
        ``angular_z``; a steered model's speed and the steering rate ``STEER_GAIN (phi* -
        phi)`` towards ``phi* = atan(l angular_z / linear_x)`` (0 at rest)."""
        u = np.zeros(n_inputs)
        if self.way == HOLONOMIC:
            u[[self.speed, self.turn]] = np.linalg.solve(np.array(self.planar),
                                                         [linear_x, linear_y])
            return u
        if self.speed is not None:
            u[self.speed] = linear_x / self.speed_scale
        if self.way == HEADING:
            u[self.turn] = angular_z / self.turn_scale
            return u
        target = math.atan(self.wheelbase * angular_z / linear_x) if linear_x != 0.0 else 0.0
        u[self.turn] = STEER_GAIN * (target - float(p[self.steer])) / self.turn_scale
        return u

    def body_twist(self, u):
        """``(linear_x, angular_z)`` of a heading model's inputs ``u`` (its ``cmd_vel``)."""
        v = self.drift_speed if self.speed is None else self.speed_scale * float(u[self.speed])
        return v, self.turn_scale * float(u[self.turn])

    def speed_bound(self, lower, upper):
        """An upper bound on ``|(x', y')|`` over inputs in ``[lower, upper]``; ``inf`` where an
        input is unbounded or the model drifts in a current."""
        if self.current:
            return float('inf')
        if self.way == HOLONOMIC:
            a = max(abs(lower[self.speed]), abs(upper[self.speed]))
            b = max(abs(lower[self.turn]), abs(upper[self.turn]))
            return float(np.linalg.norm(np.abs(np.array(self.planar)) @ [a, b]))
        if self.speed is None:
            return abs(self.drift_speed)
        return abs(self.speed_scale) * float(max(abs(lower[self.speed]),
                                                 abs(upper[self.speed])))


def heading_index(model):
    """The position of ``model``'s heading in its state (the state its planar motion runs
    along), or None (a holonomic model, or one with no known planar motion)."""
    motion = model.planar_motion()
    return motion.heading if motion is not None and motion.turns else None


#: Test states per detection, and the relative tolerance of its checks.
_PROBES, _TOL = 7, 1e-9


def _close(a, b):
    return np.allclose(a, b, rtol=0.0, atol=_TOL)


def find_planar_motion(model, heading=None):
    """The :class:`PlanarMotion` of ``model`` found from its vector fields at test states,
    or ``None``. ``heading``: the name of its heading state if the model declares one (else
    every state but ``x, y`` is tried). Checks the forms of the module docstring at
    :data:`_PROBES` states spread over ``[-2, 2]`` in every state (a heading in radians)."""
    names = model.state_names
    if 'x' not in names or 'y' not in names:
        return None
    ix, iy = names.index('x'), names.index('y')
    rng = np.random.default_rng(20261221)
    X = rng.uniform(-1.4, 1.4, (_PROBES, model.n_states))
    try:
        fields = [model.vector_fields(p) for p in X]
    except Exception:                          # noqa: BLE001  a user's formula failing
        return None
    f0 = np.array([f for f, _ in fields])
    F = np.array([G for _, G in fields])       # (K, n, m)
    if not (np.all(np.isfinite(f0)) and np.all(np.isfinite(F))):
        return None
    Fxy = F[:, [ix, iy], :]                    # (K, 2, m)
    m = model.n_inputs
    moving = [j for j in range(m) if not _close(Fxy[:, :, j], 0.0)]
    planar_drift = not _close(f0[:, [ix, iy]], 0.0)
    # holonomic: two inputs with constant planar columns of full rank, nothing else planar
    if len(moving) == 2 and not planar_drift:
        B = Fxy[0][:, moving]
        if _close(Fxy[:, :, moving], B[None]) and abs(np.linalg.det(B)) > 1e-6:
            return PlanarMotion(HOLONOMIC, ix, iy, speed=moving[0], turn=moving[1],
                                planar=tuple(tuple(float(v) for v in row) for row in B))
    candidates = ([names.index(heading)] if heading in names else
                  [k for k in range(model.n_states) if k not in (ix, iy)])
    for h in candidates:
        along = np.stack([np.cos(X[:, h]), np.sin(X[:, h])], axis=1)     # (K, 2)
        found = _heading_form(model, X, f0, F, ix, iy, h, along, moving, planar_drift)
        if found is not None:
            return found
    return None


def _heading_form(model, X, f0, F, ix, iy, h, along, moving, planar_drift):
    """A heading or steered :class:`PlanarMotion` with heading state ``h``, or None."""
    m = model.n_inputs
    speed, scale, drift_speed = None, 1.0, 0.0
    if len(moving) == 1:
        col = F[:, [ix, iy], moving[0]]                            # (K, 2)
        s = np.einsum('kd,kd->k', col, along)
        if not (_close(col, s[:, None] * along) and _close(s, s[0]) and abs(s[0]) > 1e-9):
            return None
        speed, scale = moving[0], float(s[0])
    elif len(moving) == 0 and planar_drift:              # a constant speed: the drift
        d = f0[:, [ix, iy]]
        s = np.einsum('kd,kd->k', d, along)
        if not (_close(d, s[:, None] * along) and _close(s, s[0])):
            return None
        drift_speed = float(s[0])
    else:
        return None
    others = [j for j in range(m) if j != speed]
    if len(others) != 1:
        return None
    t = others[0]
    rows = [k for k in range(model.n_states) if k not in (ix, iy)]
    turn_col = F[:, :, t]
    # heading: the turn input moves the heading alone, by a constant
    if (_close(turn_col[:, [k for k in rows if k != h]], 0.0)
            and _close(turn_col[:, h], turn_col[0, h]) and abs(turn_col[0, h]) > 1e-9
            and (speed is None or _close(F[:, h, speed], 0.0))):
        return PlanarMotion(HEADING, ix, iy, heading=h, speed=speed, turn=t,
                            speed_scale=scale, turn_scale=float(turn_col[0, h]),
                            drift_speed=drift_speed,
                            current=speed is not None and planar_drift)
    # steered: the turn input moves a steering state phi alone, and the speed input turns
    # the heading at s tan(phi) / l
    if speed is None or not _close(turn_col[:, h], 0.0):
        return None
    for phi in rows:
        if phi == h or not (_close(turn_col[:, [k for k in rows if k != phi]], 0.0)
                            and _close(turn_col[:, phi], turn_col[0, phi])
                            and abs(turn_col[0, phi]) > 1e-9):
            continue
        tan = np.tan(X[:, phi])
        ratio = F[:, h, speed] / np.where(np.abs(tan) > 1e-9, tan, np.nan)
        if np.all(np.isfinite(ratio)) and _close(ratio, ratio[0]) and abs(ratio[0]) > 1e-9:
            return PlanarMotion(STEERED, ix, iy, heading=h, speed=speed, turn=t,
                                speed_scale=scale, turn_scale=float(turn_col[0, phi]),
                                steer=phi, wheelbase=float(scale / ratio[0]),
                                current=planar_drift)
    return None
