"""Nominal motions that the motion QP stays closest to.

* :func:`input_nominal`: ``p'_nom = f0 + F u_nom`` from nominal inputs.
* :func:`make_nominal_inputs`: a vehicle's ``u_nom(p, t)`` from its scenario ``nominal``:
  formulas of its own state and ``t`` (zero inputs where none are given), or a built-in
  go-to-point law (:func:`make_goal_nominal`).
* :func:`make_pursuit`: a follower's nominal velocity: move with the leader and close the gap
  to the point at distance ``d*`` on the line of sight, turning to face the leader.
"""
from dataclasses import dataclass
import math

import numpy as np

from coord_ros.core.angles import wrap, wrap_array
from coord_ros.core.models.planar import HEADING, heading_index, HOLONOMIC, UNKNOWN


@dataclass(frozen=True)
class PursuitGains:
    """Gains of :func:`pursuit`: ``position`` [1/s], ``heading`` [1/s]."""

    position: float = 1.0
    heading: float = 2.0


def input_nominal(model, p, u_nom):
    """``f0(p) + F(p) u_nom``."""
    f0, F = model.vector_fields(p)
    return f0 + F @ np.asarray(u_nom, dtype=float)


def nominal_now(nominal, law, P, t):
    """``(u, law, given)`` of a controller's step: its own ``law`` (the scenario's) when
    ``nominal`` is None; a user's nominal law (a callable ``nominal(P, t) -> u``, stacked in
    ``task.input_names`` order), which deadlock resolution can read whatever its gains; or
    a user's numbers (``given`` True: where they are not the scenario law's, the resolution
    has only them)."""
    if nominal is None:
        return law(P, t), law, False
    if callable(nominal):
        u = np.asarray(nominal(P, t), dtype=float)
        return u, nominal, False
    return np.asarray(nominal, dtype=float), law, True


def make_pursuit(leader_model, model, distance, gains=PursuitGains()):
    """A follower's pursuit nominal as ``nominal(p, p_leader, v_leader, t) -> p'_nom``.

    With ``a = p_leader - p`` (positions), the follower's planar velocity is the leader's plus
    ``gains.position * a (1 - d*/|a|)`` (closing on the point at distance ``d*`` on the line of
    sight) and its heading's rate (a model with one, :meth:`~coord_ros.core.models.base.
    VehicleModel.planar_motion`) ``gains.heading * wrap(angle(a) - th)`` (turning to face the
    leader); other states get 0. State indices are resolved once (this runs every step).
    """
    ix, iy = model.index('x'), model.index('y')
    lx, ly = leader_model.index('x'), leader_model.index('y')
    ith = heading_index(model)
    n = model.n_states
    kp, kh = gains.position, gains.heading

    def nominal(p, p_leader, v_leader, t):
        ax, ay = p_leader[lx] - p[ix], p_leader[ly] - p[iy]
        r = math.hypot(ax, ay)
        out = [0.0] * n
        k = kp * (1.0 - distance / r) if r > 1e-9 else 0.0
        out[ix] = v_leader[lx] + k * ax
        out[iy] = v_leader[ly] + k * ay
        if ith is not None and r > 1e-9:
            out[ith] = kh * wrap(math.atan2(ay, ax) - p[ith])
        return out
    return nominal


def make_input_nominal(model, u_nom):
    """``nominal(p, p_leader, v_leader, t) -> f0 + F u_nom(p, t)`` for a vehicle without a
    leader to pursue (or with its own nominal inputs)."""
    def nominal(p, p_leader, v_leader, t):
        return input_nominal(model, p, u_nom(p, t))
    return nominal


@dataclass(frozen=True)
class GoalGains:
    """Gains of :func:`make_goal_nominal`: ``position`` [1/s], ``heading`` [1/s], ``speed``
    the largest nominal speed [m/s], ``bias`` [rad] a turn to the right of the goal's
    direction that fades near the goal (a roundabout: it breaks the symmetric deadlocks of a
    crowd that a safety filter alone cannot resolve)."""

    position: float = 1.0
    heading: float = 2.0
    speed: float = 1.0
    bias: float = 0.0


def has_goal_law(model):
    """Whether the go-to-point law can drive ``model``: its inputs carry planar motion in a
    known way (:meth:`~coord_ros.core.models.base.VehicleModel.planar_motion`)."""
    return model.planar_motion() is not None


#: Why a model without :func:`has_goal_law` has none (the end of a one-line error).
NO_GOAL_LAW = f'{UNKNOWN}; write its nominal inputs as formulas'


def make_goal_nominal(model, goal, gains=GoalGains()):
    """``u_nom(p, t)`` driving a vehicle to the point ``goal = (x, y)`` [m].

    By how its inputs carry planar motion (:mod:`coord_ros.core.models.planar`), not by
    its name. Holonomic (the single integrator): the planar velocity ``k e`` (``e = goal -
    p``), its length at most ``speed``. Along a heading (unicycle) or steered (car): turn,
    then drive: with ``alpha = wrap(angle(e) - theta)``,
    ``v = min(k |e|, speed) max(cos alpha, 0)``; the unicycle turns at ``omega = k_h alpha``,
    (with a ``bias``, ``alpha`` is taken from the direction ``angle(e) - bias tanh(|e|)``),
    the car (which cannot turn on the spot) drives at ``min(k |e|, speed) max(cos alpha, 1/4)``
    and steers towards ``phi_d = clip(alpha, -0.6, 0.6)`` at ``k_h (phi_d - phi)``.
    A heading model without a speed input (the constant-speed unicycle) only turns.
    """
    batch = goal_batch(model, [goal], gains)      # one law, written once (in numpy)

    def u_nom(p, t):
        return batch(np.asarray(p, dtype=float)[None, :], t)[0]
    return u_nom


def make_nominal_inputs(vehicle):
    """``u_nom(p, t)`` of a vehicle from its scenario ``nominal`` (in its model's input order):
    ``{goal: [x, y], ...gains}`` (:func:`make_goal_nominal`) or formulas of its own state
    and ``t`` by input name (0 where none is given)."""
    from coord_ros.core.expressions import compiled_formula
    model, spec = vehicle.model, dict(vehicle.nominal)
    if 'goal' in spec:
        gains = GoalGains(**{k: float(spec[k]) for k in ('position', 'heading', 'speed', 'bias')
                             if k in spec})
        return make_goal_nominal(model, spec['goal'], gains)
    symbols = tuple(model.state_names) + ('t',)
    fns = [compiled_formula(spec[name], symbols) if name in spec else None
           for name in model.input_names]
    constant = all(fn is None for fn in fns)

    def u_nom(p, t):
        if constant:
            return np.zeros(len(fns))
        args = list(p) + [t]
        return np.array([0.0 if fn is None else fn(*args) for fn in fns])
    return u_nom


def goal_batch(model, goals, gains=GoalGains(), route=None):
    """The law of :func:`make_goal_nominal` for ``N`` vehicles of one model at once: ``goals``
    ``(N, 2)``, returns ``u_nom(X, t)`` with ``X`` ``(N, n)`` -> ``(N, m)`` (or ``(K N, n)``:
    ``K`` states of each vehicle, the vehicles in order within each). ``route``
    (:meth:`~coord_ros.core.routing.Router.targets`): where each vehicle heads on its way
    round walls, instead of straight for its goal."""
    final = goals = np.asarray(goals, dtype=float)
    kp, kh, vmax, bias = gains.position, gains.heading, gains.speed, gains.bias
    motion = model.planar_motion()
    if motion is None:
        raise ValueError(f'the {model.kind} model has no goal law: {NO_GOAL_LAW}')
    ix, iy, m = motion.x, motion.y, model.n_inputs
    planar = np.linalg.inv(np.array(motion.planar)).T      # planar velocity -> inputs

    last = {}                 # the positions last routed, and their targets

    def routed(xy):
        """``route`` at positions ``xy`` of the vehicles in order, the last answer again for
        the same positions (a step asks the law at other headings too, where the route,
        which reads positions alone, is the same)."""
        key = xy.tobytes()
        if last.get('key') != key:
            last['key'], last['goals'] = key, route(xy, final)
        return last['goals']

    def u_nom(X, t):
        reps = X.shape[0] // max(len(final), 1)       # several states of each vehicle at once
        goals = final if reps == 1 else np.tile(final, (reps, 1))
        if route is not None:
            xy = X[:, [ix, iy]]
            n = len(final)
            if reps == 1 or np.array_equal(xy, np.tile(xy[:n], (reps, 1))):
                goals = np.tile(routed(xy[:n]), (reps, 1))
            else:
                goals = route(xy, goals)
        ex, ey = goals[:, 0] - X[:, ix], goals[:, 1] - X[:, iy]
        dist = np.hypot(ex, ey)
        if bias:
            turn = -bias * np.tanh(dist)
            c, s = np.cos(turn), np.sin(turn)
            ex, ey = c * ex - s * ey, s * ex + c * ey
        out = np.zeros((X.shape[0], m))
        if motion.way == HOLONOMIC:
            scale = np.where(kp * dist <= vmax, kp, vmax / np.maximum(dist, 1e-12))
            out[:, [motion.speed, motion.turn]] = np.stack([scale * ex, scale * ey],
                                                           axis=1) @ planar
            return out
        alpha = np.where(dist > 1e-9, wrap_array(np.arctan2(ey, ex) - X[:, motion.heading]),
                         0.0)
        speed = np.minimum(kp * dist, vmax)
        if motion.way == HEADING:
            if motion.speed is not None:
                out[:, motion.speed] = speed * np.maximum(np.cos(alpha), 0.0) / \
                    motion.speed_scale
            out[:, motion.turn] = kh * alpha / motion.turn_scale
            return out
        out[:, motion.speed] = speed * np.maximum(np.cos(alpha), 0.25) / motion.speed_scale
        out[:, motion.turn] = kh * (np.clip(alpha, -0.6, 0.6) - X[:, motion.steer]) / \
            motion.turn_scale
        return out
    return u_nom


def make_fleet_nominal(task):
    """``u_nom(P, t)``: every vehicle's scenario nominal at once, stacked in
    ``task.input_names`` order (:func:`make_nominal_inputs` for a whole task): vehicles with
    the same model and the same formulas (or the same goal law) are evaluated together.
    ``u_nom.at_headings(states, t)``: the vehicles with a heading at several stacked states
    at once, as deadlock resolution asks a law at other headings."""
    from coord_ros.core.expressions import compiled_formula_numpy, parse
    groups = {}
    for v in task.vehicles:
        spec = dict(v.nominal)
        if 'goal' in spec:
            gains = tuple(float(spec.get(k, getattr(GoalGains(), k)))
                          for k in ('position', 'heading', 'speed', 'bias'))
            # the route round walls is the vehicle's own (the scenario gave it), so that a
            # controller that knows only some of the task's rows routes it the same way
            key = ('goal', v.model.batch_key(), gains, spec.get('route'))
        else:
            key = ('formula', v.model.batch_key(),
                   tuple(str(spec.get(u, '0')) for u in v.model.input_names))
        groups.setdefault(key, (v.model, []))[1].append(v)
    compiled = []
    for key, (model, members) in groups.items():
        sidx = np.array([np.arange(task.state_slices[v.id].start, task.state_slices[v.id].stop)
                         for v in members])
        uidx = np.array([np.arange(task.input_slices[v.id].start, task.input_slices[v.id].stop)
                         for v in members])
        if key[0] == 'goal':
            fn = goal_batch(model, [members[k].nominal['goal'] for k in range(len(members))],
                            GoalGains(*key[2]), None if key[3] is None else key[3].targets)
        else:
            symbols = tuple(model.state_names) + ('t',)
            exprs = [parse(text, symbols) for text in key[2]]
            # a constant formula ('1.0', '0') is a number, filled without a call
            fns = [None if not e.free_symbols else compiled_formula_numpy(text, symbols)
                   for e, text in zip(exprs, key[2])]
            consts = [float(e) if f is None else 0.0 for e, f in zip(exprs, fns)]

            def fn(X, t, fns=fns, consts=consts):
                out = np.empty((X.shape[0], len(fns)))
                cols = None
                for k, f in enumerate(fns):
                    if f is None:
                        out[:, k] = consts[k]
                    else:
                        cols = list(X.T) + [t] if cols is None else cols
                        out[:, k] = f(*cols)
                return out
        motion = model.planar_motion()
        compiled.append((fn, sidx, uidx, motion is not None and motion.turns))
    n = task.n_inputs

    def u_nom(P, t):
        out = np.zeros(n)
        P = np.asarray(P, dtype=float)
        for fn, sidx, uidx, _ in compiled:
            out[uidx] = fn(P[sidx], t)
        return out

    def at_headings(states, t):
        """The nominal inputs of the vehicles with a heading at ``K`` stacked states at once
        (``(K, n_states)`` -> ``(K, n_inputs)``, the others' columns 0): how deadlock
        resolution asks a law at other headings (:func:`~coord_ros.core.deadlock.intent`)."""
        out = np.zeros((states.shape[0], n))
        for fn, sidx, uidx, turns in compiled:
            if turns:
                X = states[:, sidx]
                out[:, uidx] = fn(X.reshape(-1, X.shape[-1]), t).reshape(
                    states.shape[0], *uidx.shape)
        return out
    u_nom.at_headings = at_headings
    return u_nom
