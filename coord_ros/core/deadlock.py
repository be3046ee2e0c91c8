"""Deadlock of the safety filter: detection from the QP's optimality conditions, and resolution.

A CBF-QP filter keeps every row but can freeze a crowd: at the motion QP's optimum (module
:mod:`~coord_ros.core.motion`) the KKT stationarity condition reads

    H u* + f + G' lambda = 0,      with  -f = F' (p'_nom - f0)  the nominal's pull at u = 0,

so when the filtered motion ``u*`` is (near) zero the active rows' multipliers balance the
nominal, ``G_act' lambda = -f``: a force equilibrium on the boundary of the safe set (Grover,
Liu and Sycara, *Deadlock analysis and resolution for multi-robot systems*, 2020).

**Detection.** A vehicle with planar states ``x, y`` is *held* at a step when its nominal asks
for planar motion (``|p'_nom,xy| >= pull_min``) and its filtered planar motion is near zero
(``|p'_xy| <= still_ratio |p'_nom,xy|``). Vehicles held for ``window`` seconds and pressed
against tight inequality rows of the QP, connected through those rows, form a group; the
group is *balanced* when non-negative multipliers on its tight rows account for its pull,
``min_{lambda >= 0} |G_act' lambda + f| <= kkt_tol |f|`` over the group's input columns (an
NNLS fit). A balanced group is a :class:`Deadlock`, dated from when its vehicles were first
held; it ends at the last step they were held, once no balanced group
has continued it for ``2 window`` seconds.

**Resolution** (``mode: resolve``, acting through the nominal only: every row and limit of
the QP stays as it is, so every constraint holds at every step). Along each pair of a
separation row, the vehicles' *intended* planar velocities ``w`` (below) give the time to
contact ``tau = (|a| - r) / closing speed``; a vehicle's conflict level is
``c = max over its pairs of clip(1 - tau / horizon, 0, 1)`` (1 for a held vehicle). Its turn
``beta`` follows ``turn_max * c`` (first order, time constant ``rise`` going up, ``fade``
going down), and its nominal is turned to the right by ``beta`` (clockwise about +z: every
vehicle keeps right, so a crowd circulates counter-clockwise about its centre, the
right-hand rule; a head-on pair passes left side to left side). What it does to a vehicle
follows from how its inputs carry planar motion
(:meth:`~coord_ros.core.models.base.VehicleModel.planar_motion`), never from its model's
name. A holonomic vehicle's nominal planar velocity is rotated by ``-beta``. For a vehicle
with a heading (turn, then drive: unicycles, constant-speed unicycles, cars, a user's
generic model of those forms) ``w`` points the way its nominal heads for, read from the
nominal's law where there is one (asked at other headings, :func:`intent`: whatever its
gains, and known even while the vehicle still faces away), else ``omega_nom / k_h`` off the
heading with ``k_h`` read from the numbers (:class:`GainEstimate`), at the speed it would
drive facing that way; its turn is the law at the heading turned by ``beta``, or adds
``-k_h beta`` to its turn input and gives its speed input the speed it would have facing
the turned direction (a constant-speed one only turns). A vehicle with planar states whose
inputs fit no known form is detected but not turned (:func:`unturned`). The turn fades once
a vehicle's pairs no longer close in.

A heading model cannot move sideways: where its turned direction still runs into what it
touches (a partner or an obstacle within :data:`SLIDE_REACH` that it heads towards), the
filter cancels its speed and nothing turns it, since its heading does not enter the rows.
Such a vehicle, once it is turned or held and drives at less than :data:`SLOW` of its
intended speed, is turned further for a window: onto the free direction nearest the turned
one among its contacts' tangents (:func:`slide_turns`), so it slides round its partner as a
single integrator's filter would slide it.

**Giving way.** A vehicle is *stuck* when for a window it has moved less than :data:`STALL`
of its intended planar speed (judged from the states it went through; a heading vehicle only
while it faces within :data:`FACING` of its intended velocity, since turning on the spot
towards it is progress). Where a stuck vehicle touches a partner whose intended velocity
opposes its own (two vehicles meeting head-on in a passage one wide), one of them turns back
(its nominal turned by pi) for ``give_way`` seconds: the stuck one, or the later in task
order when both are stuck. Of two stuck vehicles that touch where one of them is against an
obstacle (jammed at a door's mouth, or queued along a wall), the one heading into the other
turns back (the later when both do). The other goes on, and while one of a pair gives way
the other is not made to (with each vehicle's own QP it can follow only at a distance, and
would otherwise count as stuck and turn back too). Stuck vehicles that touch heading the
same way, not against an obstacle (the closed ring that forms round the centre of a large
swap, which each vehicle's own QP cannot turn, as each would close on the one ahead), send
back a scattered few: each one that outranks every such partner by a fixed draw from its
id (:attr:`Crowd.rank`) turns back, so that the others can close up behind it.
This reads only states, nominals and ids, which each robot's own controller hears of its
partners, so it decides as the bulk step does.

Among obstacles (:mod:`coord_ros.core.obstacles`): a round obstacle counts like a pair, its
time to contact the time until the vehicle reaches its clearance from it (relative to a
moving obstacle's centre), so a vehicle whose goal lies straight behind a pillar turns round
it. Polygons (walls, doorways) are not turned round: the goal law routes round them
(:mod:`coord_ros.core.routing`), and a vehicle held by an obstacle's rows alone, with no
partner within :data:`TOUCH` of its distance, is not turned (its goal law's own turn frees
it). Vehicles meeting in a door from both sides give way to each other as above: in the
shipped ``doorway_six`` (six vehicles, a 0.5 m door) every hold ends, but a jam at a
bottleneck is not guaranteed to clear; detection reports one that stays. The
state is the turns, the held, slide and give-way timers, the gain estimates and the
episodes, advanced only by the states, nominals and ``t`` it is given (no randomness): the
same run gives the same motion, in ``coord sim`` and in lock-step on ROS.
"""
from dataclasses import dataclass, field
import math
from typing import Optional
import zlib

import numpy as np

from coord_ros.core.angles import wrap_array
from coord_ros.core.models.planar import heading_index, HOLONOMIC
from coord_ros.core.nominal import GoalGains
from coord_ros.core.obstacle_table import compile_obstacles, ObstacleTable
from coord_ros.core.obstacles import Obstacle, segment_sq_distance
from coord_ros.core.pair_family import pair_columns
from coord_ros.core.planar_cone import cone_distances
from coord_ros.core.pruning import PairPruner

RESOLVE, REPORT, OFF = 'resolve', 'report', 'off'
MODES = (RESOLVE, REPORT, OFF)
#: A QP inequality row is tight when ``G u - h >= -TIGHT`` [row units / s].
TIGHT = 1e-6
#: A held vehicle found unbalanced is checked again this many windows later.
RECHECK = 0.2


@dataclass(frozen=True)
class DeadlockOptions:
    """Detection and resolution settings (``controller: {deadlock: ...}`` in a scenario).

    Attributes:
        mode: ``'resolve'`` (detect and turn nominals; acts where separation rows or
            obstacles exist), ``'report'`` (detect only) or ``'off'``.
        pull_min: planar nominal speed [m/s] from which a vehicle's nominal asks for motion.
        still_ratio: filtered planar speed, as a fraction of the nominal's, below which a
            vehicle is held.
        window: seconds a group must stay held to be a deadlock.
        kkt_tol: largest KKT residual, as a fraction of the group's pull, of a balanced group.
        horizon: time to contact [s] at which a pair's conflict starts to turn its vehicles.
        turn_max: the largest turn [rad] of a nominal.
        rise, fade: time constants [s] of the turn going up and going down.
        heading_gain: ``k_h`` [1/s] of a heading model's nominal given as numbers (a
            planner's twist, a user's array), until its own is read from how its turn rate
            answers its heading (:class:`GainEstimate`); a nominal law needs none.
        give_way: seconds a stuck vehicle turns back to let a partner it meets head-on (or
            jams with against a wall) go first (0: never; :meth:`DeadlockHandler._give_way`).
    """

    mode: str = RESOLVE
    pull_min: float = 0.05
    still_ratio: float = 0.1
    window: float = 0.5
    kkt_tol: float = 0.2
    horizon: float = 2.0
    turn_max: float = 1.2
    rise: float = 0.3
    fade: float = 1.0
    heading_gain: float = 2.0
    give_way: float = 2.0

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f'deadlock mode must be one of {", ".join(MODES)}, '
                             f'got {self.mode!r}')
        for name in ('pull_min', 'still_ratio', 'window', 'kkt_tol', 'horizon', 'turn_max',
                     'rise', 'fade', 'heading_gain', 'give_way'):
            value = getattr(self, name)
            if isinstance(value, bool) or not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f'deadlock {name} must be a finite number >= 0, '
                                 f'got {value!r}')
        if not self.turn_max <= math.pi / 2:
            raise ValueError(f'deadlock turn_max must be at most pi/2, got {self.turn_max}')


@dataclass(frozen=True)
class Deadlock:
    """One deadlock episode.

    Attributes:
        vehicles: ids of the group (task order).
        rows: the tight rows that hold them (QP inequality row names).
        start: when its vehicles were first held [s]; ``end``: when they moved again
            (``None`` while it lasts).
        kkt_residual: the group's largest KKT residual while it lasted (fraction of its pull).
    """

    vehicles: tuple
    rows: tuple
    start: float
    end: Optional[float] = None
    kkt_residual: float = 0.0

    def to_dict(self):
        return {'vehicles': list(self.vehicles), 'rows': list(self.rows),
                'start': float(self.start), 'end': None if self.end is None else float(self.end),
                'kkt_residual': float(self.kkt_residual)}


@dataclass(frozen=True)
class Crowd:
    """The compiled description of the vehicles that deadlock handling reads: where each
    vehicle's ``x, y`` (and heading) sit in the stacked state, its input columns, how its
    inputs carry planar motion (:meth:`~coord_ros.core.models.base.VehicleModel.
    planar_motion`, by what the model can do, not by its name), and the pairs of its
    separation rows, as index arrays for bulk numpy. Built once per task
    (:func:`compile_crowd`)."""

    ids: tuple
    ix: np.ndarray              # (N,) position of x in P, -1 without planar states
    iy: np.ndarray
    ith: np.ndarray             # (N,) position of the heading, -1 without
    iu: np.ndarray              # (N,) first input column
    nu: np.ndarray              # (N,) number of inputs
    way: tuple                  # HOLONOMIC / HEADING / STEERED, '' (not turned) per vehicle
    heading_gain: np.ndarray    # (N,) k_h of a nominal given as numbers (no law to probe)
    pair_i: np.ndarray          # (E,) vehicle indices of separation pairs
    pair_j: np.ndarray
    pair_r: np.ndarray          # (E,) their distances
    planar_sel: np.ndarray      # (H,) the holonomic vehicles
    planar_cols: np.ndarray     # (H, 2) their two planar input columns
    planar_B: np.ndarray        # (H, 2, 2) (x', y') = B u[planar_cols]
    planar_inv: np.ndarray      # (H, 2, 2) B^-1
    steer_sel: np.ndarray       # (S,) the vehicles with a heading (HEADING or STEERED)
    steer_v: np.ndarray         # (S,) their speed column, -1 for a constant speed
    steer_turn: np.ndarray      # (S,) their turn (or steering-rate) column
    speed_scale: np.ndarray     # (S,) planar speed per unit of the speed input
    turn_scale: np.ndarray      # (S,) heading (steering) rate per unit of the turn input
    drift_speed: np.ndarray     # (S,) the constant speed of those without a speed input
    steer_phi: np.ndarray       # (S,) position of a steered vehicle's steering angle, -1
    xy: np.ndarray              # (2, N) positions of x and y in P (0 without planar states)
    is_planar: np.ndarray       # (N,) whether the vehicle has planar states
    xy_floats: tuple            # the same as (ix, iy, planar) per vehicle, on Python values
    obstacles: ObstacleTable = None     # every obstacle clearance row
    # (N,) a fixed draw in [0, 1) per vehicle from its id alone (CRC-32), the same in the
    # bulk step and in each robot's own controller: whom a jam of vehicles heading the same
    # way sends back (:meth:`DeadlockHandler._give_way`), scattered whatever the task order
    rank: np.ndarray = None
    #: the distance every separation pair shares (None: they differ): a pair reach computed
    #: once a step instead of once per pair (half a million at N = 1000)
    pair_r_one: float = None

    def lawful(self, u, law_u):
        """Per vehicle, whether its inputs in ``u`` are exactly those of the law (``law_u``,
        both stacked): a vehicle whose nominal came from the law can be probed through it."""
        same = (np.asarray(u) == np.asarray(law_u)).astype(int)
        out = np.ones(len(self.ids), dtype=bool)
        has = self.nu > 0
        out[has] = np.add.reduceat(same, self.iu[has]) >= self.nu[has]
        return out


def compile_crowd(task, options=DeadlockOptions()):
    """The :class:`Crowd` of ``task``: its vehicles, how each one's inputs carry planar
    motion, and every separation row's pair."""
    ids = task.ids
    index = {v: k for k, v in enumerate(ids)}
    ix, iy, ith, iu, nu, way, gain = [], [], [], [], [], [], []
    planar, steer = [], []
    for k, v in enumerate(task.vehicles):
        motion = v.model.planar_motion()
        start, col = task.state_slices[v.id].start, task.input_slices[v.id].start
        ix.append(-1 if motion is None else start + motion.x)
        iy.append(-1 if motion is None else start + motion.y)
        heading = heading_index(v.model)
        ith.append(-1 if heading is None else start + heading)
        iu.append(col)
        nu.append(v.model.n_inputs)
        way.append('' if motion is None else motion.way)
        goal = dict(v.nominal)
        gain.append(float(goal.get('heading', GoalGains.heading)) if 'goal' in goal
                    else options.heading_gain)
        if motion is None:
            continue
        if motion.way == HOLONOMIC:
            planar.append((k, col + motion.speed, col + motion.turn, motion.planar))
        else:
            steer.append((k, -1 if motion.speed is None else col + motion.speed,
                          col + motion.turn, motion.speed_scale, motion.turn_scale,
                          motion.drift_speed,
                          -1 if motion.steer is None else start + motion.steer))
    pi, pj, pr = pair_columns(task, lambda c: c.type_name == 'separation',
                              lambda c: c.distance)
    ints = lambda a: np.asarray(a, dtype=int).reshape(-1)     # noqa: E731
    column = lambda rows, k, kind=float: np.array([r[k] for r in rows], kind)  # noqa: E731
    B = np.array([r[3] for r in planar], float).reshape(-1, 2, 2)
    obstacles = compile_obstacles(task, index)
    return Crowd(tuple(ids), ints(ix), ints(iy), ints(ith), ints(iu), ints(nu), tuple(way),
                 np.asarray(gain, float), ints(pi), ints(pj), np.asarray(pr, float),
                 ints(column(planar, 0, int)),
                 np.stack([ints(column(planar, 1, int)), ints(column(planar, 2, int))],
                          axis=1), B, np.linalg.inv(B) if len(B) else B,
                 ints(column(steer, 0, int)), ints(column(steer, 1, int)),
                 ints(column(steer, 2, int)), column(steer, 3), column(steer, 4),
                 column(steer, 5), ints(column(steer, 6, int)),
                 np.maximum(np.stack([ints(ix), ints(iy)]), 0), ints(ix) >= 0,
                 tuple((max(a, 0), max(b, 0), a >= 0) for a, b in zip(ix, iy)), obstacles,
                 np.array([zlib.crc32(v.encode()) / 2.0 ** 32 for v in ids]),
                 _one_value(pr))


def _one_value(values):
    """The value every entry of ``values`` holds, or None (none, or several)."""
    values = np.asarray(values, dtype=float)
    if values.size and np.all(values == values.flat[0]):
        return float(values.flat[0])
    return None


#: Heading offsets [rad] at which :func:`intent` evaluates a nominal law, in increasing order
#: round the circle: where the law's turn input changes sign from turning left to turning
#: right is the direction it turns the vehicle to.
PROBES = np.linspace(-0.75 * math.pi, math.pi, 8)
#: Each probe's step to the next round the circle [rad] (a column), and the next's index.
PROBE_STEP = np.diff(np.r_[PROBES, PROBES[0] + 2.0 * math.pi])[:, None]
PROBE_NEXT = (np.arange(PROBES.size) + 1) % PROBES.size


@dataclass(frozen=True)
class Intent:
    """What the nominal of each vehicle with a heading (``crowd.steer_sel``) asks for:
    ``alpha`` [rad] the direction it turns to, off the heading; ``speed`` [m/s] the planar
    speed it would drive at facing that way; ``probed`` whether it
    was read from the nominal's law (else from the numbers, with the heading gain ``gain``
    [1/s], :class:`GainEstimate`)."""

    alpha: np.ndarray
    speed: np.ndarray
    probed: np.ndarray
    gain: np.ndarray


def _at_headings(crowd, P, t, law, offsets, straight=True):
    """``law`` at ``P`` with every heading turned by each of ``offsets`` and, with
    ``straight``, a steered vehicle's wheels straight (where a law is asked which way it
    would drive straight): ``(K, n_inputs)``, the inputs of the vehicles with a heading in
    one call where the law has ``at_headings`` (the scenario's, :func:`~coord_ros.core.
    nominal.make_fleet_nominal`), else one call per offset."""
    states = np.repeat(np.asarray(P, dtype=float)[None, :], len(offsets), axis=0)
    states[:, crowd.ith[crowd.steer_sel]] += np.asarray(offsets).reshape(len(offsets), -1)
    if straight:
        states[:, crowd.steer_phi[crowd.steer_phi >= 0]] = 0.0
    fast = getattr(law, 'at_headings', None)
    if fast is not None:
        return fast(states, t)
    return np.stack([np.asarray(law(q, t), dtype=float) for q in states])


def intent(crowd, P, u, t=0.0, law=None, lawful=None, gain=None, drive=None):
    """The :class:`Intent` of the heading vehicles under nominal inputs ``u`` at ``(P, t)``.

    With the nominal's ``law`` (``law(P, t) -> u``, stacked), for each vehicle whose inputs
    came from it (``lawful``, default all): the law is evaluated with the vehicle's heading
    turned by each of :data:`PROBES` (a steered vehicle's wheels straight), and the offset
    where its turn input goes from turning left to turning right (linear between probes; the
    one nearest the heading) is the direction it asks for, whatever its gain; its speed is
    the speed input at the nearer probe over the cosine of that probe's offset from it (the
    law's speed facing that way, for a law that drives at ``s max(cos error, 0)``). A law
    without such a change (a planner's command, a constant) and a nominal given as numbers:
    ``alpha = c u_turn / k_h`` (``gain``, per vehicle of ``steer_sel``: the gain
    :class:`GainEstimate` read from the nominal's response, else ``heading_gain``; a steered
    vehicle's steering angle added), clipped to ``[-pi, pi]``, at the speed ``v / cos
    alpha``, or, while it faces away (``cos alpha <`` :data:`FACING_SPEED`), at least
    ``drive`` (the speed it drove at when it last faced its way, :class:`GainEstimate`)."""
    sel = crowd.steer_sel
    S = sel.size
    gain = crowd.heading_gain[sel] if gain is None else np.asarray(gain, dtype=float)
    v = np.where(crowd.steer_v >= 0, u[np.maximum(crowd.steer_v, 0)] * crowd.speed_scale,
                 crowd.drift_speed)
    turn = u[crowd.steer_turn] * crowd.turn_scale
    alpha = turn / np.maximum(gain, 1e-9)
    steered = crowd.steer_phi >= 0
    alpha[steered] += P[crowd.steer_phi[steered]]
    alpha = np.clip(alpha, -math.pi, math.pi)
    speed = np.where(v > 0.0, v / np.maximum(np.cos(alpha), 0.2), 0.0)
    if drive is not None:          # facing away, a turn-then-drive nominal's speed input is 0
        speed = np.where(np.cos(alpha) < FACING_SPEED, np.maximum(speed, drive), speed)
    probed = np.zeros(S, dtype=bool)
    if law is not None and S:
        ask = np.ones(S, dtype=bool) if lawful is None else lawful[sel]
        if ask.any():
            probes = _at_headings(crowd, P, t, law, PROBES)
            g = probes[:, crowd.steer_turn] * np.sign(crowd.turn_scale)
            nxt, step = g[PROBE_NEXT], PROBE_STEP
            cross = (g > 0.0) & (nxt <= 0.0)
            frac = g / np.where(cross, g - nxt, 1.0)
            root = wrap_array(PROBES[:, None] + step * frac)
            cost = np.where(cross, np.abs(root), np.inf)
            best = np.argmin(cost, axis=0)
            cols = np.arange(S)
            found = ask & np.isfinite(cost[best, cols])
            if found.any():
                # the speed facing that way: the nearer probe's over the cosine of its offset
                # from there (exact for a law that drives at s max(cos error, 0))
                near = np.where(frac[best, cols] <= 0.5, best, (best + 1) % PROBES.size)
                off = np.where(near == best, frac[best, cols], frac[best, cols] - 1.0) * \
                    step[best, 0]
                facing = np.where(crowd.steer_v >= 0,
                                  probes[near, np.maximum(crowd.steer_v, 0)]
                                  * crowd.speed_scale, crowd.drift_speed) / np.cos(off)
                alpha = np.where(found, root[best, cols], alpha)
                speed = np.where(found, np.maximum(facing, 0.0), speed)
                probed = found
    return Intent(alpha, speed, probed, gain)


#: A heading vehicle facing within ``acos`` of this of the way it heads for drives at the
#: speed it asks for; farther off, its nominal may hold its speed back while it turns.
FACING_SPEED = 0.5
#: :class:`GainEstimate` keeps the speed a vehicle drove at while it faced within ``acos`` of
#: this of its way (read through the gain estimated: a gain misread by half again leaves the
#: speed read within 15 %, where at :data:`FACING_SPEED` it could read next to nothing)
DRIVE_FACING = 0.9
#: :class:`GainEstimate`: the memory [s] of its sums, the excitation [rad^2/s] (``int
#: theta'^2 dt`` over that memory) from which it trusts them, and the range it keeps to.
GAIN_MEMORY, GAIN_EXCITED, GAIN_RANGE = 1.0, 0.01, (0.25, 25.0)


#: :class:`GainEstimate` also fits the turn to the heading changes this many steps before,
#: for a nominal computed from a state that late (a planner on another computer, its
#: commands a step or two behind the state the filter sees)
GAIN_LAGS = 4

#: :class:`GainEstimate` takes a fit only where it explains this much of the turn's changes
#: (``r^2``); else it keeps the gain it last took
GAIN_FIT = 0.5


@dataclass
class GainEstimate:
    """The heading gain ``k_h`` of each heading vehicle's nominal (``crowd.steer_sel``),
    read from how its turn input answers its heading: for a nominal given as numbers (a
    planner's commands, a user's array) there is no law to ask at other headings, but from
    step to step ``d(c u_turn) = -k_h d(theta)`` for a turn-then-drive law (the way it
    heads for moves little in a step). The least-squares slope over the last
    :data:`GAIN_MEMORY` seconds, ``k_h = -sum d(c u_turn) d(theta) / sum d(theta)^2``
    (each term over ``dt``, exponentially forgotten), once the heading has turned by
    :data:`GAIN_EXCITED` (``int theta'^2 dt``), clipped to :data:`GAIN_RANGE`; before,
    ``heading_gain``. A nominal computed from a state ``l`` steps old answers the heading
    change of ``l`` steps before: the slope is fitted for each lag up to :data:`GAIN_LAGS`
    and the lag whose fit explains most of the turn's changes is taken (fitted at lag 0, a
    late planner's answer to a heading that swings reads as a gain near 0, which misreads
    where it heads for). The heading a planner answers is not the one the filter sees at its
    step (a planner on its own timer reads the robot a few ms earlier or later), and that
    noise in ``d(theta)`` pulls a least-squares slope towards 0 (errors in the variables:
    0.3-1.5 for a true 2, on a busy machine). So the gain taken is the reduced major axis,
    ``sqrt(sum d(c u_turn)^2 / sum d(theta)^2)``, which a clean fit (``r^2 = 1``) gives
    the same as the slope, and only where the fit explains at least :data:`GAIN_FIT`
    of the turn's changes; else the gain last taken stays. It also keeps the speed each
    drove at when it last faced its way (``drive``, :func:`intent`). It reads only states
    and nominals, so every controller that hears the vehicle's states and nominal estimates
    the same."""

    prior: np.ndarray
    theta: np.ndarray = None
    turn: np.ndarray = None
    sxy: np.ndarray = None
    sxx: np.ndarray = None
    drive: np.ndarray = None

    def __post_init__(self):
        lags = (GAIN_LAGS + 1,) + np.shape(self.prior)
        self.sxy, self.sxx = np.zeros(lags), np.zeros(lags)
        self.syy = np.zeros(np.shape(self.prior))
        self._past = np.zeros(lags)           # the heading changes of the last steps
        self.drive = np.zeros_like(self.prior)
        self.gain = np.array(self.prior, dtype=float)      # the gain last taken

    def facing(self, heading):
        """Remember the speed of the vehicles that face their way in ``heading`` (their
        :class:`Intent`, read from numbers)."""
        seen = ~heading.probed & (np.cos(heading.alpha) >= DRIVE_FACING)
        self.drive = np.where(seen, heading.speed, self.drive)

    def update(self, crowd, P, u, dt):
        """Take the step to ``(P, u)`` after ``dt`` [s]; returns the gains ``(S,)``."""
        sel = crowd.steer_sel
        theta = P[crowd.ith[sel]]
        turn = u[crowd.steer_turn] * crowd.turn_scale
        if self.theta is not None and dt > 0.0:
            d_theta, d_turn = theta - self.theta, turn - self.turn
            self._past[1:] = self._past[:-1]         # one lag older (numpy copies overlap)
            self._past[0] = d_theta
            keep = math.exp(-dt / GAIN_MEMORY)
            self.sxy = keep * self.sxy - d_turn * self._past / dt
            self.sxx = keep * self.sxx + self._past * self._past / dt
            self.syy = keep * self.syy + d_turn * d_turn / dt
        self.theta, self.turn = theta, turn
        sxx = np.maximum(self.sxx, 1e-300)
        explained = np.where(self.sxy > 0.0, self.sxy * self.sxy / sxx, -1.0)
        lag = np.argmax(explained, axis=0)                   # the first on a tie
        every = np.arange(lag.size)
        sxy, sxx = self.sxy[lag, every], self.sxx[lag, every]
        fits = ((sxx >= GAIN_EXCITED) & (sxy > 0.0)
                & (sxy * sxy >= GAIN_FIT * sxx * self.syy))
        axis = np.sqrt(self.syy / np.maximum(sxx, 1e-300))
        self.gain = np.where(fits, np.clip(axis, *GAIN_RANGE), self.gain)
        return self.gain


def intended_velocity(crowd, P, u, t=0.0, law=None, lawful=None, heading=None):
    """``w``: each vehicle's intended planar velocity ``(N, 2)`` under nominal inputs ``u``
    (0 for vehicles whose inputs carry no planar motion in a known way). ``heading``: the
    :func:`intent` of its heading vehicles, if already known."""
    w = np.zeros((len(crowd.ids), 2))
    sel = crowd.planar_sel
    if sel.size:
        w[sel] = np.einsum('hij,hj->hi', crowd.planar_B, u[crowd.planar_cols])
    sel = crowd.steer_sel
    if sel.size:
        heading = intent(crowd, P, u, t, law, lawful) if heading is None else heading
        angle = P[crowd.ith[sel]] + heading.alpha
        w[sel, 0], w[sel, 1] = heading.speed * np.cos(angle), heading.speed * np.sin(angle)
    return w


#: From this many separation pairs on, :func:`conflict_levels` looks only at the pairs that
#: can meet within the horizon (found by a k-d tree) instead of at every pair.
NEAR_PAIRS = 2000


def near_pairs(crowd):
    """A :class:`~coord_ros.core.pruning.PairPruner` over the crowd's separation pairs, for
    :func:`conflict_levels` on large crowds (``None`` below :data:`NEAR_PAIRS` pairs)."""
    if crowd.pair_i.size < NEAR_PAIRS:
        return None
    return PairPruner(crowd.pair_i, crowd.pair_j, np.full(crowd.pair_i.size, np.inf),
                      np.stack([crowd.ix, crowd.iy], axis=1))


def contact_level(dist, reach, approach, horizon):
    """``clip(1 - tau / horizon, 0, 1)`` with ``tau = (dist - reach) / closing`` the time to
    contact, ``approach`` the closing speed times ``dist`` (0 where it does not close in),
    written without a division by 0."""
    gap = np.maximum(dist - reach, 0.0)
    level = 1.0 - gap * dist / np.maximum(approach * horizon, 1e-300)
    np.clip(level, 0.0, 1.0, out=level)
    level[approach <= 0.0] = 0.0
    return level


def near_obstacles(crowd, P, t, margin):
    """The obstacle rows (:class:`~coord_ros.core.obstacle_table.NearObstacles`) whose vehicle
    may be within ``margin`` [m] of its clearance at ``(P, t)``: the only ones the rules below
    can act on (:meth:`~coord_ros.core.obstacle_table.ObstacleTable.near`)."""
    return crowd.obstacles.near(np.column_stack([P[crowd.xy[0]], P[crowd.xy[1]]]), t, margin)


def obstacle_reach(crowd, w, horizon, t=0.0, margin=0.0):
    """How far [m] beyond its clearance a vehicle can be from an obstacle and still reach it
    within the horizon at the intended velocities ``w`` (relative to the fastest moving
    obstacle): the margin :func:`obstacle_levels` asks of :func:`near_obstacles` (at least
    ``margin``)."""
    speed = crowd.obstacles.max_speed(t) + float(np.max(np.hypot(w[:, 0], w[:, 1])))
    return max(speed * horizon * (1.0 + 1e-9), margin) + 1e-9


def obstacle_levels(crowd, P, w, horizon, t=0.0, near=None):
    """Per vehicle, ``max over the round obstacles of clip(1 - tau / horizon, 0, 1)`` with
    ``tau`` the time until the vehicle, moving at its intended velocity ``w`` (relative to a
    moving obstacle's centre), reaches its clearance from the obstacle. (Polygons are not
    turned round: the goal law routes round them, :mod:`coord_ros.core.routing`.) A vehicle
    farther than the horizon's travel from an obstacle's clearance has level 0 from it, so
    only the rows ``near`` (:func:`near_obstacles`) are evaluated, all at once."""
    level = np.zeros(len(crowd.ids))
    if horizon <= 0.0 or not crowd.obstacles:
        return level
    if near is None:
        near = near_obstacles(crowd, P, t, obstacle_reach(crowd, w, horizon, t))
    k = near.k
    if k.size:
        d = np.column_stack([P[crowd.ix[k]], P[crowd.iy[k]]]) - near.center
        rel = w[k] - near.velocity
        dist = np.hypot(d[:, 0], d[:, 1])
        approach = -(rel[:, 0] * d[:, 0] + rel[:, 1] * d[:, 1])        # closing speed * dist
        np.maximum.at(level, k, contact_level(dist, near.radius + near.clearance, approach,
                                              horizon))
    return level


def conflict_reach(crowd, w, horizon, margin=0.0):
    """Per separation pair, the distance beyond which it cannot close its gap within the
    horizon at the intended velocities ``w``: ``r + 2 max|w| horizon`` (at least
    ``r + margin``); one number when every pair has the same ``r``."""
    r = crowd.pair_r if crowd.pair_r_one is None else crowd.pair_r_one
    reach = r + max(2.0 * float(np.max(np.hypot(w[:, 0], w[:, 1]))) * horizon, margin)
    return reach * (1.0 + 1e-9) + 1e-12


def conflict_levels(crowd, P, w, horizon, near=None, edges=None, offsets=None):
    """Per vehicle, ``max over its separation pairs of clip(1 - tau / horizon, 0, 1)`` with
    ``tau`` the time to contact of the pair moving at their intended velocities ``w``.

    A pair's level is 0 unless it closes its gap within the horizon, which it cannot from
    farther apart than ``r + 2 max|w| horizon``: with ``near`` (:func:`near_pairs`) only the
    pairs within that distance are evaluated, the same levels at a fraction of the cost on a
    large crowd (a test compares both ways). ``offsets``: the :func:`pair_offsets` of
    ``edges``, if known."""
    level = np.zeros(len(crowd.ids))
    if crowd.pair_i.size == 0 or horizon <= 0.0:
        return level
    i, j = crowd.pair_i, crowd.pair_j
    r = crowd.pair_r
    if near is not None or edges is not None:
        if edges is None:
            edges = near.within(P, conflict_reach(crowd, w, horizon))
        i, j, r = i[edges], j[edges], r[edges]
        if not edges.size:
            return level
    if offsets is None or edges is None:
        x, y = P[crowd.ix], P[crowd.iy]
        dx, dy = x[i] - x[j], y[i] - y[j]
    else:
        dx, dy = offsets
    dist = np.sqrt(dx * dx + dy * dy)
    wx, wy = w[:, 0], w[:, 1]
    approach = (wx[j] - wx[i]) * dx + (wy[j] - wy[i]) * dy          # closing speed * dist
    pair = contact_level(dist, r, approach, horizon)
    closing = np.flatnonzero(~(pair <= 0.0))    # the rest leave their vehicles' 0
    pair, i, j = pair[closing], i[closing], j[closing]
    np.maximum.at(level, i, pair)
    np.maximum.at(level, j, pair)
    return level


#: A held vehicle within this much [m] of a separation partner's distance is held by the pair
#: (turned); one held only by obstacle rows is left to the route (:mod:`.routing`).
TOUCH = 0.1


def pair_offsets(crowd, P, edges):
    """``(dx, dy)``: the separation pairs ``edges``' ``x_i - x_j`` and ``y_i - y_j`` at
    ``P``, as :meth:`~coord_ros.core.pruning.PairPruner.within` returns them with the pairs
    it finds (a pruner over ``crowd``'s pairs, :func:`near_pairs`)."""
    i, j = crowd.pair_i[edges], crowd.pair_j[edges]
    return P[crowd.ix[i]] - P[crowd.ix[j]], P[crowd.iy[i]] - P[crowd.iy[j]]


def in_contact(crowd, P, edges, offsets=None):
    """The separation pairs of ``edges`` (indices, sorted) whose gap at ``P`` is at most
    ``max(TOUCH, SLIDE_REACH)`` (with a hair of slack): a superset of the pairs that
    :func:`touching`, :func:`contact_normals` and giving way act on, a few of the pairs in
    reach at crowd density (about 180 of 5,900 at the centre of the swap of 200), so that
    each of them reads only those. ``offsets``: the pairs' :func:`pair_offsets`, if known."""
    dx, dy = pair_offsets(crowd, P, edges) if offsets is None else offsets
    reach = (crowd.pair_r[edges] + max(TOUCH, SLIDE_REACH)) * (1.0 + 1e-9) + 1e-12
    return edges[dx * dx + dy * dy <= reach * reach]


def touching(crowd, P, near=None, edges=None):
    """Per vehicle, whether some separation partner is within its distance plus
    :data:`TOUCH`."""
    out = np.zeros(len(crowd.ids), dtype=bool)
    if crowd.pair_i.size == 0:
        return out
    i, j, r = crowd.pair_i, crowd.pair_j, crowd.pair_r
    if near is not None or edges is not None:
        if edges is None:
            edges = near.within(P, r + TOUCH)
        i, j, r = i[edges], j[edges], r[edges]
    dx, dy = P[crowd.ix[i]] - P[crowd.ix[j]], P[crowd.iy[i]] - P[crowd.iy[j]]
    close = dx * dx + dy * dy <= (r + TOUCH) ** 2
    out[i[close]] = out[j[close]] = True
    return out


def turned_velocity(w, beta):
    """``w`` (:func:`intended_velocity`) with each vehicle's turned right by ``beta``."""
    c, s = np.cos(beta), np.sin(beta)
    return np.column_stack([c * w[:, 0] + s * w[:, 1], -s * w[:, 0] + c * w[:, 1]])


#: How near [m] a partner or an obstacle is a contact that :func:`slide_turns` steers along.
SLIDE_REACH = 0.1
#: A contact beyond a vehicle's nearest counts from this gap [m] on (one that presses on it).
PRESSED = 0.02
#: How many of its nearest contacts :func:`slide_turns` steers a heading vehicle clear of.
CONTACTS = 3


def contact_normals(crowd, P, w, t=0.0, near=None, which=None, edges=None,
                    near_obstacle=None):
    """Per vehicle, the directions ``psi`` [rad] ``(N, CONTACTS)`` from it to the nearest
    things it touches and heads towards, nearest first: separation partners within their
    distance plus :data:`SLIDE_REACH` and obstacles within the clearance plus
    :data:`SLIDE_REACH` that its own intended velocity (``w``) moves towards (whatever the
    partner does: a distributed filter gives each side only its own share of the pair);
    ``nan`` where there are fewer. ``which``: only for these vehicles (a mask; all by
    default); ``edges``: the separation pairs to look at (a superset of those in reach,
    e.g. from ``near``); ``near_obstacle``: per obstacle, the vehicles to look at (a superset
    of those within :data:`SLIDE_REACH`, :func:`near_obstacles`)."""
    n = len(crowd.ids)
    if which is None:
        which = np.ones(n, dtype=bool)
    ks, gs, angs = [np.zeros(0, int)], [np.zeros(0)], [np.zeros(0)]
    if crowd.pair_i.size:
        i, j, r = crowd.pair_i, crowd.pair_j, crowd.pair_r
        if near is not None or edges is not None:
            if edges is None:
                edges = near.within(P, r + SLIDE_REACH)
            i, j, r = i[edges], j[edges], r[edges]
        mine = which[i] | which[j]
        i, j, r = i[mine], j[mine], r[mine]
        dx, dy = P[crowd.ix[j]] - P[crowd.ix[i]], P[crowd.iy[j]] - P[crowd.iy[i]]
        dist = np.hypot(dx, dy)
        near_ = dist <= r + SLIDE_REACH
        into_i = near_ & (w[i, 0] * dx + w[i, 1] * dy > 0.0)       # i heads towards j
        into_j = near_ & (w[j, 0] * dx + w[j, 1] * dy < 0.0)
        g = dist - r
        ks += [i[into_i], j[into_j]]
        gs += [g[into_i], g[into_j]]
        angs += [np.arctan2(dy[into_i], dx[into_i]), np.arctan2(-dy[into_j], -dx[into_j])]
    contacts = []                                  # (vehicles, gaps, towards the obstacle)
    if crowd.obstacles:
        if near_obstacle is None:
            near_obstacle = near_obstacles(crowd, P, t, SLIDE_REACH + 1e-9)
        rows = near_obstacle.only(which)
        k = rows.k                                     # the round obstacles, all at once
        toward = rows.center - np.column_stack([P[crowd.ix[k]], P[crowd.iy[k]]])
        gap = np.hypot(toward[:, 0], toward[:, 1]) - rows.radius - rows.clearance
        contacts.append((k, gap, toward))
        for ob, k, clearance in rows.polygons:
            if k.size:
                xy = np.column_stack([P[crowd.ix[k]], P[crowd.iy[k]]])
                d2, q = segment_sq_distance(xy[:, None, :], *ob.edges)
                nearest = (np.arange(len(k)), np.argmin(d2, axis=1))
                contacts.append((k, np.sqrt(d2[nearest]) - clearance, q[nearest] - xy))
    for k, g, toward in contacts:
        close = (g <= SLIDE_REACH) & (np.einsum('nk,nk->n', w[k], toward) > 0.0)
        ks.append(k[close])
        gs.append(g[close])
        angs.append(np.arctan2(toward[close, 1], toward[close, 0]))
    k, g, ang = np.concatenate(ks), np.concatenate(gs), np.concatenate(angs)
    psi = np.full((n, CONTACTS), np.nan)
    if k.size:
        order = np.lexsort((g, k))
        k, g, ang = k[order], g[order], ang[order]
        at = np.arange(k.size)
        new = np.ones(k.size, dtype=bool)        # each vehicle's first contact (k sorted)
        new[1:] = k[1:] != k[:-1]
        rank = at - np.maximum.accumulate(np.where(new, at, 0))
        keep = (rank < CONTACTS) & ((rank == 0) | (g <= PRESSED))
        psi[k[keep], rank[keep]] = ang[keep]
    return psi


def slide_turns(crowd, P, heading, beta, psi):
    """For the vehicles with a heading (``heading``: their :func:`intent`): the turn that,
    added to ``beta``, points a vehicle whose turned direction runs into what it touches
    (``psi``, :func:`contact_normals`) along a free direction instead: the nearest to the
    turned one among the tangents of its contacts that run into none of them (the right one
    first on a tie; none where it is boxed in). A unicycle cannot move sideways, so without
    it a vehicle whose turned direction points at its partner stands still: the filter
    cancels its speed, and its heading error, which the filter cannot see, stays 0. A
    holonomic vehicle needs none (its filter slides it along the boundary)."""
    sel = crowd.steer_sel
    extra = np.zeros(len(crowd.ids))
    if not sel.size:
        return extra
    psi = psi[sel]
    touched = np.isfinite(psi[:, 0])
    if not touched.any():
        return extra
    sel, psi = sel[touched], psi[touched]
    phi = (P[crowd.ith[sel]] + heading.alpha[touched] - beta[sel])[:, None]   # turned way
    # candidates: the turned direction, then each contact's right and left tangent
    cand = np.concatenate([phi, psi - 0.5 * math.pi, psi + 0.5 * math.pi], axis=1)
    into = np.cos(cand[:, :, None] - psi[:, None, :]) > 1e-9          # runs into a contact
    free = ~np.any(into & np.isfinite(psi)[:, None, :], axis=2) & np.isfinite(cand)
    cost = np.where(free, np.abs(wrap_array(cand - phi)), np.inf)
    cost[:, 1 + CONTACTS:] += 1e-6                                  # a tie goes right
    best = np.argmin(cost, axis=1)
    every = np.arange(len(sel))
    pick = cand[every, best]
    ok = np.isfinite(cost[every, best])
    extra[sel[ok]] = wrap_array(phi[ok, 0] - pick[ok])
    return extra


def turn_nominal(crowd, P, u, beta, heading=None, t=0.0, law=None):
    """Nominal inputs ``u`` with each vehicle's nominal turned right by ``beta`` [rad] (see
    the module docstring; vehicles whose inputs carry no known planar motion keep theirs).
    A holonomic vehicle's planar velocity is rotated. A vehicle with a heading whose
    :func:`intent` (``heading``) was read from its ``law``: the law at its heading turned by
    ``beta`` (what it asks for when the way it heads for lies ``beta`` to the right), for
    any gain. Else its turn input gets ``-k_h beta`` (``heading.gain``: the nominal's own
    gain, :class:`GainEstimate`) and its speed input the speed it would have facing the
    turned direction."""
    out = np.array(u, dtype=float, copy=True)
    sel = crowd.planar_sel
    if sel.size:
        c, s = np.cos(beta[sel]), np.sin(beta[sel])
        vel = np.einsum('hij,hj->hi', crowd.planar_B, u[crowd.planar_cols])
        turned = np.stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]],
                          axis=1)
        out[crowd.planar_cols] = np.einsum('hij,hj->hi', crowd.planar_inv, turned)
    sel = crowd.steer_sel
    if sel.size:
        heading = intent(crowd, P, u, t, law) if heading is None else heading
        alpha, b = heading.alpha, beta[sel]
        facing = heading.speed * (np.maximum(np.cos(alpha - b), 0.0)
                                  - np.maximum(np.cos(alpha), 0.0))
        drive = crowd.steer_v >= 0
        out[crowd.steer_v[drive]] = u[crowd.steer_v[drive]] + (
            facing / crowd.speed_scale)[drive]
        out[crowd.steer_turn] = u[crowd.steer_turn] - heading.gain * b / crowd.turn_scale
        by_law = heading.probed & (b != 0.0)
        if by_law.any():
            asked = _at_headings(crowd, P, t, law, [np.where(by_law, b, 0.0)], False)[0]
            cols = np.concatenate([crowd.steer_turn[by_law], crowd.steer_v[by_law & drive]])
            out[cols] = asked[cols]
    return out


#: Up to this many vehicles :func:`held_vehicles` runs on Python floats (a numpy call costs
#: more than a small crowd's arithmetic; ``test_deadlock`` compares both ways).
SMALL_CROWD = 16


def held_vehicles(crowd, p_nom, p, options, bulk=None):
    """Per vehicle: its nominal asks for planar motion and its filtered planar motion is near
    zero (``p_nom``, ``p``: stacked state velocities). ``bulk``: numpy over all vehicles
    (default above :data:`SMALL_CROWD` vehicles) or Python floats."""
    pull_min2, still2 = options.pull_min ** 2, options.still_ratio ** 2
    if bulk is None:
        bulk = len(crowd.ids) > SMALL_CROWD
    if bulk:
        v = np.stack((p_nom, p))[:, crowd.xy]                 # (2, 2, N): which, axis, n
        pull2, moving2 = np.einsum('akn,akn->an', v, v)
        return crowd.is_planar & (pull2 >= pull_min2) & (moving2 <= still2 * pull2)
    a, b = p_nom.tolist(), p.tolist()
    out = []
    for ix, iy, planar in crowd.xy_floats:
        pull2 = a[ix] * a[ix] + a[iy] * a[iy]
        out.append(planar and pull2 >= pull_min2
                   and b[ix] * b[ix] + b[iy] * b[iy] <= still2 * pull2)
    return np.array(out, dtype=bool)


#: A vehicle moving at less than this fraction of its intended planar speed has stalled (for
#: giving way, :meth:`DeadlockHandler._give_way`).
STALL = 0.1
#: A heading vehicle stalls only while it faces within this angle [rad] of its intended
#: velocity (one turning on the spot towards it is on its way).
FACING = math.pi / 3
#: A heading vehicle moving at less than this fraction of its intended planar speed is slowed:
#: the slide turns (:func:`slide_turns`) act on slowed vehicles only.
SLOW = 0.8


def kkt_residual(G, f, rows, cols):
    """``min_{lambda >= 0} |G[rows, cols]' lambda + f[cols]| / |f[cols]|``: how far the tight
    rows' multipliers are from balancing the nominal's pull ``-f`` (0: balanced; one group
    of :func:`kkt_residuals`)."""
    return float(kkt_residuals(G, f, rows, cols)[0])


def kkt_residuals(G, f, rows, cols, col_group=None, n_groups=1):
    """:func:`kkt_residual` of each of ``n_groups`` held groups at once: group ``g`` has the
    columns ``cols[col_group == g]`` (default: one group) and the rows of ``rows`` that
    touch them; no row touches two groups' columns (the groups are connected through their
    rows). The problem falls apart into the blocks of inputs the rows couple (each
    vehicle's own rows in the distributed filter, each jam's in the centralized one): the
    blocks of one or two inputs (one vehicle's) are fitted all at once in closed form
    (:func:`~coord_ros.core.planar_cone.cone_distances`), any larger one by one small NNLS
    each; never one NNLS of the whole crowd, nor one pass per group."""
    from coord_ros.core.null_space import entry_labels
    cols = np.asarray(cols, dtype=np.int64)
    col_group = (np.zeros(cols.size, dtype=np.int64) if col_group is None
                 else np.asarray(col_group, dtype=np.int64))
    pull = -np.asarray(f, dtype=float)[cols]
    pull2 = np.bincount(col_group, weights=pull * pull, minlength=n_groups)
    if rows.size == 0:
        return np.where(pull2 > 0.0, 1.0, 0.0)
    sub = G[rows][:, cols]
    if hasattr(sub, 'tocoo'):             # its entries, without a dense pass
        sub = sub.tocsr()
        sub.sum_duplicates()
        sub = sub.tocoo()
        nz = sub.data != 0.0
        i, j, v = sub.row[nz], sub.col[nz], sub.data[nz]
    else:
        sub = np.asarray(sub)
        i, j = np.nonzero(sub)
        v = sub[i, j]
    entries = (i.astype(np.int64), j.astype(np.int64), v)
    row_label, col_label = entry_labels((len(rows), cols.size), entries[0], entries[1])
    return _block_fit(entries, pull, row_label, col_label, col_group, n_groups, pull2)


def _block_fit(entries, pull, row_label, col_label, col_group, n_groups, pull2):
    """Each group's :func:`kkt_residuals` from the entries ``(i, j, value)`` of its tight
    rows' matrix (``j``: positions in the columns, whose pulls are ``pull``) and a label per
    row and column that no entry crosses: its blocks, or blocks made of several of them (a
    union of uncoupled blocks has the sum of their squared residuals, so any such labelling
    gives the same fit)."""
    i, j, v = entries
    n_labels = int(max(row_label.max(initial=-1), col_label.max(initial=-1))) + 1
    n_rows = np.bincount(row_label, minlength=n_labels)
    n_cols = np.bincount(col_label, minlength=n_labels)
    # inputs no tight row touches: all of their pull is left
    res2 = np.where(n_rows == 0, np.bincount(col_label, weights=pull * pull,
                                             minlength=n_labels), 0.0)
    small = (n_rows > 0) & (n_cols > 0) & (n_cols <= 2)
    res2 += _small_blocks(entries, pull, row_label, col_label, small, n_rows)
    for b in np.flatnonzero((n_rows > 0) & (n_cols > 2)):
        r, c = np.flatnonzero(row_label == b), np.flatnonzero(col_label == b)
        A = np.zeros((r.size, c.size))
        e = row_label[i] == b
        A[np.searchsorted(r, i[e]), np.searchsorted(c, j[e])] = v[e]
        res2[b] = _nnls2(A, pull[c])
    group_of = np.zeros(n_labels, dtype=np.int64)       # each block's group, by its columns
    group_of[col_label] = col_group
    fit2 = np.bincount(group_of[n_cols > 0], weights=res2[n_cols > 0], minlength=n_groups)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(pull2 > 0.0, np.sqrt(fit2) / np.sqrt(pull2), 0.0)


class OwnRows:
    """Inequality rows each on one vehicle's own inputs (a distributed filter's: each
    vehicle keeps its own halves of the pair rows), held as each vehicle's rows over its own
    inputs, with the cost's linear term ``f`` over the task's input columns: what
    :meth:`DeadlockHandler.observe` reads of a QP (which rows are tight, each held group's
    balance) without a matrix over every input. A vehicle's inputs are one block of the
    balance fit (:func:`_block_fit`), so no graph of rows and columns is built. The rows are
    numbered vehicle by vehicle (owner order). :meth:`stacked` is the same rows as one
    sparse matrix, for :func:`kkt_residuals`; a test compares the two ways.

    ``G`` ``(n, K, m)``, ``h`` ``(n, K)``: vehicle ``k``'s rows ``G[k, :counts[k]] v <=
    h[k, :counts[k]]`` on its inputs ``v``, the task's input columns ``first[k] + 0 ..
    width[k] - 1`` (the rest of the ``m`` entries unused), padded as its QP has them (no row
    is copied out); ``names``: a :class:`RowNames` of the rows, with their pairs."""

    def __init__(self, G, h, counts, first, width, f, names):
        self._G, self._h, self.counts = G, h, counts
        self.first, self.width = first, width
        self.f, self.ineq_names = f, names
        self._row_first = np.cumsum(counts) - counts        # each vehicle's first row
        m = G.shape[2]
        self._grid = first[:, None] + np.arange(m)[None, :]  # (n, m) each entry's column
        self._used = np.arange(m)[None, :] < width[:, None]
        self._owner_of = np.full(f.size, -1, dtype=np.int64)  # each input column's owner
        self._owner_of[self._grid[self._used]] = np.repeat(np.arange(width.size), width)

    def _at(self, rows):
        """Each row's ``(vehicle, place among its rows)``: the vehicle is the last whose
        first row is at most the row (one with none shares its first with the next)."""
        owner = np.searchsorted(self._row_first, rows, side='right') - 1
        return owner, rows - self._row_first[owner]

    @property
    def h(self):
        """Every row's right-hand side, in row order."""
        owner = np.repeat(np.arange(self.counts.size), self.counts)
        return self._h[owner, np.arange(owner.size) - self._row_first[owner]]

    def tight(self, u, tol=TIGHT):
        """The rows (indices) with ``a u - h >= -tol`` at the task-order inputs ``u``."""
        n, K, m = self._G.shape
        U = np.zeros((n, m))
        U[self._used] = u[self._grid[self._used]]
        slack = np.einsum('nkm,nm->nk', self._G, U) - self._h
        owner, place = np.nonzero((np.arange(K)[None, :] < self.counts[:, None])
                                  & (slack >= -tol))
        return self._row_first[owner] + place

    def balance(self, rows, cols, col_group=None, n_groups=1):
        """:func:`kkt_residuals` of rows ``rows`` over the input columns ``cols`` (in groups
        ``col_group``), each vehicle's inputs one block."""
        cols = np.asarray(cols, dtype=np.int64)
        col_group = (np.zeros(cols.size, dtype=np.int64) if col_group is None
                     else np.asarray(col_group, dtype=np.int64))
        pull = -self.f[cols]
        pull2 = np.bincount(col_group, weights=pull * pull, minlength=n_groups)
        if rows.size == 0:
            return np.where(pull2 > 0.0, 1.0, 0.0)
        owner, place = self._at(rows)
        vehicle = self._owner_of[cols]
        fast = self._whole_vehicles(vehicle, cols, col_group)
        if fast is not None:
            return self._cone_fit(owner, place, vehicle, cols, pull, fast, n_groups, pull2)
        where = np.full(self.f.size, -1, dtype=np.int64)
        where[cols] = np.arange(cols.size)
        j = where[self._grid[owner]]
        v = self._G[owner, place]
        e = self._used[owner] & (j >= 0) & (v != 0.0)
        i = np.broadcast_to(np.arange(rows.size)[:, None], e.shape)[e]
        return _block_fit((i, j[e], v[e]), pull, owner, vehicle, col_group, n_groups, pull2)

    def _whole_vehicles(self, vehicle, cols, col_group):
        """Each vehicle's group (``(n,)``, -1 for one without columns here) where the columns
        ``cols`` are whole vehicles of at most two inputs each, a vehicle's all in one group
        (what the observation asks); else None."""
        if self._G.shape[2] > 2 or np.any(vehicle < 0):
            return None
        n = self.width.size
        have = np.bincount(vehicle, minlength=n)
        group = np.full(n, -1, dtype=np.int64)
        group[vehicle] = col_group
        if (np.any((have > 0) & (have != self.width))
                or np.any(group[vehicle] != col_group)):
            return None
        return group

    def _cone_fit(self, owner, place, vehicle, cols, pull, group, n_groups, pull2):
        """:meth:`balance` where every block is one whole vehicle of at most two inputs
        (:meth:`_whole_vehicles`): the distance of each vehicle's pull from the cone of its
        tight rows, all vehicles in one padded stack (:func:`~coord_ros.core.planar_cone.
        cone_distances`); the same fit as :func:`_block_fit`'s blocks, without labelling
        entries."""
        here = np.flatnonzero(group >= 0)                   # the vehicles, ascending
        slot = np.full(group.size, -1, dtype=np.int64)
        slot[here] = np.arange(here.size)
        p = np.zeros((here.size, 2))
        p[slot[vehicle], cols - self.first[vehicle]] = pull
        keep = slot[owner] >= 0                             # rows on these vehicles' inputs
        owner, place = owner[keep], place[keep]
        if np.any(owner[1:] < owner[:-1]):
            by = np.argsort(owner, kind='stable')
            owner, place = owner[by], place[by]
        at = np.arange(owner.size)                          # each row's rank on its vehicle
        new = np.ones(owner.size, dtype=bool)
        new[1:] = owner[1:] != owner[:-1]
        rank = at - np.maximum.accumulate(np.where(new, at, 0))
        m = self._G.shape[2]
        A = np.zeros((here.size, int(rank.max(initial=-1)) + 1, 2))
        A[slot[owner], rank, :m] = np.where(self._used[owner], self._G[owner, place], 0.0)
        d = cone_distances(A, p)
        fit2 = np.bincount(group[here], weights=d * d, minlength=n_groups)
        with np.errstate(invalid='ignore', divide='ignore'):
            return np.where(pull2 > 0.0, np.sqrt(fit2) / np.sqrt(pull2), 0.0)

    def stacked(self):
        """The rows as one CSR matrix over the task's input columns (row by row, each row's
        columns ascending)."""
        import scipy.sparse as sp
        owner, place = self._at(np.arange(int(self.counts.sum())))
        on = self._used[owner]
        indptr = np.concatenate([[0], np.cumsum(on.sum(axis=1))])
        return sp.csr_matrix((self._G[owner, place][on], self._grid[owner][on], indptr),
                             shape=(owner.size, self.f.size))


def _nnls2(A, p):
    """``min_{lambda >= 0} |A' lambda - p|^2`` by NNLS: a block of more than two inputs."""
    from scipy.optimize import nnls
    return float(nnls(A.T, p)[1]) ** 2


def _small_blocks(entries, pull, row_label, col_label, small, n_rows):
    """The squared residual of each block (an array over the labels, 0 but for the blocks
    ``small``: labels of one or two columns) from the entries ``(i, j, value)`` of the
    tight rows' matrix: each block's rows and columns gathered into one padded stack,
    blocks of similar row counts together (counts rounded up to a power of two)."""
    total = np.zeros(small.size)
    if not small.any():
        return total
    # each row's and column's place within its block, in index order
    r_order = np.argsort(row_label, kind='stable')
    r_pos = np.empty_like(r_order)
    r_count = np.bincount(row_label)
    r_first = np.cumsum(r_count) - r_count
    r_pos[r_order] = np.arange(r_order.size) - r_first[row_label[r_order]]
    c_order = np.argsort(col_label, kind='stable')
    c_pos = np.empty_like(c_order)
    c_count = np.bincount(col_label, minlength=small.size)
    c_first = np.cumsum(c_count) - c_count
    c_pos[c_order] = np.arange(c_order.size) - c_first[col_label[c_order]]
    width = 2 ** np.ceil(np.log2(np.maximum(n_rows, 1))).astype(int)
    i, j, v = entries
    for w in np.unique(width[small]):
        labels = np.flatnonzero(small & (width == w))
        slot = np.full(small.size, -1)
        slot[labels] = np.arange(labels.size)
        A = np.zeros((labels.size, int(w), 2))
        p = np.zeros((labels.size, 2))
        e = slot[row_label[i]] >= 0
        A[slot[row_label[i[e]]], r_pos[i[e]], c_pos[j[e]]] = v[e]
        c = np.flatnonzero(slot[col_label] >= 0)
        p[slot[col_label[c]], c_pos[c]] = pull[c]
        d = cone_distances(A, p)
        total[labels] = d * d
    return total


class RowNames:
    """The names of some of a layout's rows (``names[ids]``), looked up only when asked for,
    with each row's vehicle pair known (``pair_i``, ``pair_j``: indices of the handler's
    crowd, -1 for none): what the distributed filter's stacked problem hands the deadlock
    handler each step instead of thousands of new name strings to look up again."""

    def __init__(self, names, ids, pair_i, pair_j):
        self._names, self._ids = names, np.asarray(ids)
        self.pair_i, self.pair_j = np.asarray(pair_i), np.asarray(pair_j)

    def __len__(self):
        return int(self._ids.size)

    def __getitem__(self, k):
        return self._names[int(self._ids[k])]

    def __iter__(self):
        return (self._names[int(k)] for k in self._ids)

    def layout_ids(self, rows):
        """The layout indices of rows ``rows`` (positions in this list), as a list: what
        :meth:`name_of` names."""
        return self._ids[rows].tolist()

    def name_of(self, k):
        """The name of the row of layout index ``k``."""
        return self._names[k]


@dataclass
class DeadlockHandler:
    """The state of deadlock handling in one controller: each vehicle's turn and held timer,
    and the episodes so far. :meth:`nominal` turns the nominal before the QP;
    :meth:`observe` reads the QP's answer after it."""

    crowd: Crowd
    options: DeadlockOptions
    # QP inequality row -> (i, j or -1): a dict, or a callable that makes it (on first use)
    row_vehicles: object = field(default_factory=dict)
    beta: np.ndarray = None
    held_since: np.ndarray = None
    episodes: list = field(default_factory=list)
    _open: list = field(default_factory=list)
    _t: Optional[float] = None

    def __post_init__(self):
        n = len(self.crowd.ids)
        self.beta = np.zeros(n)
        self.held_since = np.full(n, np.nan)
        self._held, self._any_held = np.zeros(n, dtype=bool), False
        self._moved2 = np.full(n, np.inf)     # filtered planar speed^2 at the last step
        self._P, self._w = None, np.zeros((n, 2))  # the state, intended velocities, last step
        self._stalled_since = np.full(n, np.inf)  # since when each has barely moved [s]
        self.giving_way = np.full(n, -np.inf)     # until when each vehicle gives way [s]
        self._slide_until = np.full(n, -np.inf)   # and slides along its contacts
        self._recheck = np.full(n, -np.inf)
        self._resolving = (self.options.mode == RESOLVE
                           and (self.crowd.pair_i.size > 0 or bool(self.crowd.obstacles)))
        self._rows_of = (None, None, None)
        self._near = near_pairs(self.crowd)
        self._gain = GainEstimate(self.crowd.heading_gain[self.crowd.steer_sel])

    def _row_pairs(self, names):
        """``(row_i, row_j)`` vehicle indices of the QP inequality rows ``names`` (cached for
        the one tuple a barrier-mode program passes every step; read off a
        :class:`RowNames`)."""
        if isinstance(names, RowNames):
            return names.pair_i, names.pair_j
        if self._rows_of[0] is not names:
            if callable(self.row_vehicles):
                self.row_vehicles = self.row_vehicles()
            pairs = [self.row_vehicles.get(n, (-1, -1)) for n in names]
            self._rows_of = (names, np.array([p[0] for p in pairs], dtype=int).reshape(-1),
                             np.array([p[1] for p in pairs], dtype=int).reshape(-1))
        return self._rows_of[1], self._rows_of[2]

    def reset(self):
        self.__post_init__()
        self.episodes, self._open, self._t = [], [], None

    def nominal(self, P, t, u, law=None, given=False):
        """The nominal inputs the QP is to stay closest to at ``(P, t)``: ``u`` turned by
        each vehicle's ``beta`` (resolution), or ``u`` itself. ``law``: the nominal as a law,
        ``law(P, t) -> u`` (stacked), through which the way a vehicle with a heading heads
        for, and its turn, are read whatever its gain (:func:`intent`); ``given``: ``u`` was
        given by the caller, so only the vehicles whose inputs in it are the law's are read
        through it."""
        if not self._resolving:
            return u
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        o = self.options
        lawful = None
        if law is not None and given and self.crowd.steer_sel.size:
            lawful = self.crowd.lawful(u, law(P, t))
        gain = self._gain.update(self.crowd, P, u, dt)
        heading = intent(self.crowd, P, u, t, law, lawful, gain, self._gain.drive)
        self._gain.facing(heading)
        w = intended_velocity(self.crowd, P, u, heading=heading)
        # a large crowd: the pairs that can matter to any of the below, found once
        edges = offsets = touch = None
        if self._near is not None:
            edges, *offsets = self._near.within(P, conflict_reach(
                self.crowd, w, o.horizon, max(TOUCH, SLIDE_REACH)), offsets=True)
            # of those, the few at contact: all that giving way, touching and sliding read
            touch = in_contact(self.crowd, P, edges, offsets)
        # and, per obstacle, the vehicles near enough to matter to any of them
        near_obstacle = (near_obstacles(self.crowd, P, t, obstacle_reach(
            self.crowd, w, o.horizon, t, max(TOUCH, SLIDE_REACH)))
            if self.crowd.obstacles else None)
        if o.give_way > 0.0:
            self._stalls(P, t, w, dt)
            self._give_way(P, t, touch, near_obstacle)
        level = conflict_levels(self.crowd, P, w, o.horizon, self._near, edges, offsets)
        if self.crowd.obstacles:
            level = np.maximum(level, obstacle_levels(self.crowd, P, w, o.horizon, t,
                                                      near_obstacle))
        if self._any_held and not self.crowd.obstacles:
            level = np.where(self._held, 1.0, level)
        elif self._any_held:      # held by a partner: turn at once; held by an obstacle
            # alone: no turn (the goal law's own turn, and the route, free it)
            by_pair = touching(self.crowd, P, self._near, touch)
            level = np.where(self._held, np.where(by_pair, 1.0, 0.0), level)
        target = o.turn_max * level
        tau = np.where(target > self.beta, o.rise, o.fade)
        self.beta += np.minimum(dt / np.maximum(tau, 1e-9), 1.0) * (target - self.beta)
        self._t = t
        beta = self.beta
        if self.crowd.steer_sel.size:
            w2 = np.einsum('nk,nk->n', w, w)
            slow = ((w2 >= o.pull_min ** 2) & (self._moved2 <= SLOW ** 2 * w2)
                    & ((beta > 0.0) | self._held))
            # a vehicle slides from when it slows for a window on (not on and off by step)
            self._slide_until[slow] = t + o.window
            slow = (t < self._slide_until) & (t >= self.giving_way)
            if slow.any():
                psi = contact_normals(self.crowd, P, turned_velocity(w, beta),
                                      t, self._near, slow, touch, near_obstacle)
                psi[~slow] = np.nan
                beta = beta + slide_turns(self.crowd, P, heading, beta, psi)
        back = t < self.giving_way
        if back.any():
            beta = np.where(back, math.pi, beta)
        if not beta.any():
            return u                 # nothing turned: the caller's own array, unchanged
        return turn_nominal(self.crowd, P, u, beta, heading, t, law)

    def observe(self, t, p_nom, p, problem, u):
        """Read the QP's answer: held vehicles, and for those held for ``window`` seconds
        their groups through tight rows and whether each is balanced; returns the deadlocks
        open at ``t`` (a tuple of :class:`Deadlock`). ``problem``: the
        :class:`~coord_ros.core.motion.MotionProblem` solved (its ``qp.G``, ``qp.h``,
        ``qp.f`` and ``ineq_names``) or the same rows as :class:`OwnRows`, or a callable that
        makes one for given vehicles (a tree's followers; called only when one has been held
        for ``window``), ``u`` its solution."""
        o = self.options
        if o.mode == OFF:
            return ()
        held = held_vehicles(self.crowd, p_nom, p, o)
        if self._resolving and self.crowd.steer_sel.size:
            moved = p[self.crowd.xy]
            self._moved2 = np.where(self.crowd.is_planar, np.einsum('kn,kn->n', moved, moved),
                                    np.inf)
        any_held, was_held = bool(held.any()), self._any_held
        self._held, self._any_held = held, any_held
        if not (any_held or was_held or self._open):
            return ()                # nothing held now, before, or pending: nothing to do
        self.held_since = np.where(held, np.where(np.isnan(self.held_since), t,
                                                  self.held_since), np.nan)
        due = held & (self.held_since <= t - o.window + 1e-9)    # nan (not held): False
        # a vehicle found unbalanced (held by its kinematics or its limits, not by rows: a
        # unicycle pulled sideways) is looked at again RECHECK windows later, not every step
        self._recheck = np.where(held, self._recheck, -np.inf)
        due &= t >= self._recheck - 1e-9
        if not due.any():
            return self._episodes(t, [], ())
        if callable(problem):
            problem = problem(due)
        if isinstance(problem, OwnRows):
            tight, balance = problem.tight(u), problem.balance
        else:
            qp = problem.qp
            tight = (np.flatnonzero(qp.G @ u - qp.h >= -TIGHT) if qp.h.size
                     else np.zeros(0, dtype=int))

            def balance(rows, cols, col_group, n_groups):
                return kkt_residuals(qp.G, qp.f, rows, cols, col_group, n_groups)
        row_i, row_j = self._row_pairs(problem.ineq_names)
        ti, tj = row_i[tight], row_j[tight]
        touches = ((ti >= 0) & due[np.maximum(ti, 0)]) | ((tj >= 0) & due[np.maximum(tj, 0)])
        tight, ti, tj = tight[touches], ti[touches], tj[touches]
        on_row = np.zeros(due.size, dtype=bool)     # held against a tight row
        on_row[ti[ti >= 0]] = True
        on_row[tj[tj >= 0]] = True
        groups = []
        self._recheck[due & ~on_row] = t + RECHECK * o.window
        found = _groups(np.flatnonzero(due & on_row), ti, tj)
        if found:
            # every group's balance in one pass: each tight row in the group of the member
            # it touches, each member's input columns in its group
            order = np.concatenate(found)
            label = np.full(due.size, -1, dtype=np.int64)
            label[order] = np.repeat(np.arange(len(found)), [g.size for g in found])
            row_group = np.where(ti >= 0, label[np.maximum(ti, 0)], -1)
            row_group = np.where(row_group >= 0, row_group,
                                 np.where(tj >= 0, label[np.maximum(tj, 0)], -1))
            nu, iu = self.crowd.nu[order], self.crowd.iu[order]
            start = np.repeat(np.cumsum(nu) - nu, nu)
            cols = np.repeat(iu, nu) + np.arange(int(nu.sum())) - start
            col_group = np.repeat(label[order], nu)
            held_rows = row_group >= 0
            residual = balance(tight[held_rows], cols, col_group, len(found))
            row_group, rows_held = row_group[held_rows], tight[held_rows]
            by_group = np.argsort(row_group, kind='stable')      # each group's rows in order
            rows_of = np.split(rows_held[by_group], np.cumsum(
                np.bincount(row_group, minlength=len(found)))[:-1])
            balanced = residual <= o.kkt_tol
            self._recheck[order[~balanced[label[order]]]] = t + RECHECK * o.window
            groups = [(found[g], rows_of[g], float(residual[g]))
                      for g in np.flatnonzero(balanced).tolist()]
        return self._episodes(t, groups, problem.ineq_names)

    def _stalls(self, P, t, w, dt):
        """Track, from the states the vehicles went through, since when each has moved less
        than :data:`STALL` of its intended planar speed ``|w|``: what a robot's own
        controller, which hears its partners' states, can tell of them."""
        o, crowd = self.options, self.crowd
        self._w = w
        if self._P is not None and dt > 0.0:
            step = (P - self._P)[crowd.xy] / dt
            moved2 = np.einsum('kn,kn->n', step, step)
            w2 = np.einsum('nk,nk->n', w, w)
            stalled = crowd.is_planar & (w2 >= o.pull_min ** 2) & (moved2 <= STALL ** 2 * w2)
            sel = crowd.steer_sel
            if sel.size:               # turning on the spot towards its way is no stall
                th = P[crowd.ith[sel]]
                along = w[sel, 0] * np.cos(th) + w[sel, 1] * np.sin(th)
                stalled[sel] &= along >= math.cos(FACING) * np.sqrt(w2[sel])
            self._stalled_since = np.where(stalled, np.fmin(self._stalled_since, t), np.inf)
        self._P = np.array(P, dtype=float, copy=True)

    def _give_way(self, P, t, edges, near_obstacle):
        """Who gives way at ``(P, t)``: the rules of the module docstring ("Giving way") over
        the touching pairs with a stuck vehicle (:meth:`_stalls`) of which neither already
        gives way. All of it comes from the vehicles' states and nominals, which a robot's own
        controller hears of its partners, so it decides as the bulk step does."""
        o, crowd = self.options, self.crowd
        w = self._w
        stuck = t - self._stalled_since >= o.window - 1e-9
        if not stuck.any() or crowd.pair_i.size == 0:
            return
        i, j, r = crowd.pair_i, crowd.pair_j, crowd.pair_r
        if edges is not None:                 # a large crowd: only the pairs in reach
            i, j, r = i[edges], j[edges], r[edges]
        one = stuck[i] | stuck[j]
        i, j, r = i[one], j[one], r[one]
        dx, dy = P[crowd.ix[i]] - P[crowd.ix[j]], P[crowd.iy[i]] - P[crowd.iy[j]]
        walled = self._by_obstacle(P, t, stuck, near_obstacle)
        both = stuck[i] & stuck[j]
        # a pair one of which gives way already: the other is waiting for the way it clears
        free = (t >= self.giving_way[i]) & (t >= self.giving_way[j])
        opposed = np.einsum('nk,nk->n', w[i], w[j]) < 0.0
        into_i = w[i, 0] * dx + w[i, 1] * dy < 0.0             # i heads into j
        into_j = w[j, 0] * dx + w[j, 1] * dy > 0.0
        jam = both & (walled[i] | walled[j]) & (into_i | into_j)
        touch = dx * dx + dy * dy <= (r + TOUCH) ** 2
        meet = free & touch & (opposed | jam)
        self._send_back(t, i, j, touch & both & ~(opposed | jam))
        i, j, both, opposed = i[meet], j[meet], both[meet], opposed[meet]
        into_i, into_j = into_i[meet], into_j[meet]
        later = np.maximum(i, j)
        back = np.where(opposed, np.where(both, later, np.where(stuck[i], i, j)),
                        np.where(into_i & into_j, later, np.where(into_i, i, j)))
        self.giving_way[back] = t + o.give_way

    def _send_back(self, t, i, j, crowded):
        """Of stuck vehicles that touch heading the same way (pairs ``i, j`` where
        ``crowded``; a closed ring round the centre of a swap, which each vehicle's own QP
        cannot turn, as each would close on the one ahead), the ones that outrank every
        such partner (:attr:`Crowd.rank`) turn back, a scattered few of which no two touch,
        so that the others can close up behind them. Each one's choice reads only its own
        timer and its partners' states, nominals and ids, so a robot's own controller makes
        the choice the bulk step makes."""
        if not crowded.any():
            return
        i, j = i[crowded], j[crowded]
        rank = self.crowd.rank
        top = np.zeros(len(self.crowd.ids), dtype=bool)
        top[i] = top[j] = True
        top[np.where(rank[i] > rank[j], j, i)] = False
        self.giving_way[top & (t >= self.giving_way)] = t + self.options.give_way

    def _by_obstacle(self, P, t, which, near):
        """Per vehicle: one of ``which`` within its clearance plus :data:`TOUCH` of an
        obstacle at ``(P, t)`` (``near``: a superset of the rows within that,
        :func:`near_obstacles`)."""
        crowd = self.crowd
        out = np.zeros(len(crowd.ids), dtype=bool)
        if not crowd.obstacles:
            return out
        near = near.only(which)
        k = near.k
        d = np.column_stack([P[crowd.ix[k]], P[crowd.iy[k]]]) - near.center
        out[k[np.hypot(d[:, 0], d[:, 1]) - near.radius <= near.clearance + TOUCH]] = True
        for ob, k, clearance in near.polygons:
            if k.size:
                xy = np.column_stack([P[crowd.ix[k]], P[crowd.iy[k]]])
                out[k[ob.distance(xy, t) <= clearance + TOUCH]] = True
        return out

    def _join(self, t, groups, take):
        """This step's groups ``(members, rows, residual)`` joined with the open episodes:
        ``(vehicle indices, rows, start, kkt residual, last held, the episode it continues
        or None)`` per joined cluster, in order of its first group (the groups, then the
        open episodes). The groups are disjoint (connected components) and so are the open
        episodes (joined at the step before), so a cluster is a group and the open episodes
        it shares a vehicle with, transitively through further groups: a union-find over
        groups and episodes alone, not over vehicles. A cluster that continues two or more
        episodes has more vehicles than each, so it continues none."""
        opened, n_new = self._open, len(groups)
        parent = list(range(n_new + len(opened)))

        def root(k):
            while parent[k] != k:
                parent[k] = parent[parent[k]]
                k = parent[k]
            return k
        if n_new and opened:
            episode_of = np.full(len(self.crowd.ids), -1, dtype=np.int64)
            for e, (_, _, vehicles, _) in enumerate(opened):
                episode_of[list(vehicles)] = e
            for g, (members, _, _) in enumerate(groups):
                for e in set(episode_of[members].tolist()) - {-1}:
                    parent[root(g)] = root(n_new + e)
        joined = {}
        for k in range(len(parent)):
            joined.setdefault(root(k), []).append(k)
        clusters = []
        for nodes in joined.values():
            new = [groups[k] for k in nodes if k < n_new]
            old = [opened[k - n_new] for k in nodes if k >= n_new]
            if not new:                               # an open episode no group continues
                (e, last, vehicles, rows), = old
                clusters.append((vehicles, rows, e.start, e.kkt_residual, last, e))
                continue
            members = np.concatenate([g[0] for g in new])
            vehicles = set(members.tolist())
            rows = set(take(np.concatenate([g[1] for g in new])))
            start = float(np.nanmin(self.held_since[members]))
            residual = max(g[2] for g in new)
            for e, _, v, r in old:
                vehicles |= v
                rows |= r
                start, residual = min(start, e.start), max(residual, e.kkt_residual)
            clusters.append((vehicles, rows, start, residual, t,
                             old[0][0] if len(old) == 1 else None))
        return clusters

    def _episodes(self, t, groups, names):
        """Join this step's balanced groups with the open episodes they share a vehicle with
        (transitively). An episode that no group continues for ``2 window`` seconds (a new
        group is seen only after ``window``) ends at the last step it was held, so that a
        brief shuffle inside a frozen crowd does not split it; returns the episodes open at
        ``t`` (held, or not yet ended). Between steps an episode keeps its vehicles as task
        indices and its rows as a set (of names, or of layout indices named when it shows a
        new row), and one whose vehicles and rows did not change keeps its sorted tuples."""
        ids = self.crowd.ids
        if isinstance(names, RowNames):       # rows by layout index, named when shown
            take, name = names.layout_ids, names.name_of
        else:
            take, name = (lambda rows: [names[k] for k in rows]), (lambda k: k)
        clusters = self._join(t, groups, take)
        self._open = []
        for vehicles, rows, start, residual, last, before in clusters:
            if (before is not None and len(before.vehicles) == len(vehicles)
                    and len(before.rows) == len(rows)):
                # the same vehicles and rows (a union with its own sets, of the same size)
                episode = (before if (before.start, before.kkt_residual) == (start, residual)
                           else Deadlock(before.vehicles, before.rows, start, None, residual))
            else:
                episode = Deadlock(tuple(ids[k] for k in sorted(vehicles)),
                                   tuple(sorted(name(k) for k in rows)), start, None,
                                   residual)
            if t - last < 2.0 * self.options.window - 1e-9:
                self._open.append((episode, last, vehicles, rows))
            else:
                self.episodes.append(Deadlock(episode.vehicles, episode.rows, start, last,
                                              residual))
        return tuple(e[0] for e in self._open)

    def log(self):
        """Every episode so far, closed ones first, then those still open (``end`` None)."""
        return list(self.episodes) + [e[0] for e in self._open]


def unturned(task, options=DeadlockOptions()):
    """The vehicles that resolution would turn but cannot, in task order: those with planar
    states ``x, y`` (so they are held and detected) whose inputs carry planar motion in no
    known way (:mod:`coord_ros.core.models.planar`), where it acts (``mode: resolve``, with
    separation rows or obstacles). ``coord sim`` names them in one line."""
    def turns(c):
        return c.type_name == 'separation' or isinstance(getattr(c, 'obstacle', None),
                                                         Obstacle)
    acts = options.mode == RESOLVE and any(   # a family's members as its representatives
        any(map(turns, family.reps if family is not None else task.constraints[lo:hi]))
        for lo, hi, family in task.spans())
    return tuple(v.id for v in task.vehicles if acts and v.model.planar_motion() is None
                 and v.model.has_states('x', 'y'))


def make_handler(task, options=DeadlockOptions()):
    """The :class:`DeadlockHandler` of a controller of ``task``: its :class:`Crowd` and, per
    constraint row, the indices of the vehicles it couples (``-1`` for a one-vehicle row)."""
    def rows():       # made when first needed (a held vehicle): one entry per row
        index = {v: k for k, v in enumerate(task.ids)}
        out = {}
        for lo, hi, family in task.spans():
            if family is not None:                # from its arrays, no member made
                at = np.array([index[v] for v in family.ids], dtype=np.int64)
                per = family.member_rows()
                pairs = zip(np.repeat(at[family.i], per).tolist(),
                            np.repeat(at[family.j], per).tolist())
                out.update(zip(family.row_names(), pairs))
                continue
            out.update((n, (index[c.vehicles[0]],
                            index[c.vehicles[1]] if len(c.vehicles) > 1 else -1))
                       for c in task.constraints[lo:hi] for n in c.row_names)
        return out
    return DeadlockHandler(compile_crowd(task, options), options, rows)


def _groups(members, row_i, row_j):
    """Connected components of ``members`` (vehicle indices) through rows ``(row_i, row_j)``
    that join two of them: each group's members ascending, the groups in order of their
    first member (union-find: groups are few and small, found only for vehicles held for a
    window; scipy's connected components cost three times as much here, in building its
    graph)."""
    parent = {int(k): int(k) for k in members}

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k
    for a, b in zip(row_i.tolist(), row_j.tolist()):
        if a in parent and b in parent:
            parent[root(a)] = root(b)
    out = {}
    for k in sorted(parent):
        out.setdefault(root(k), []).append(k)
    return [np.array(g, dtype=int) for g in out.values()]
