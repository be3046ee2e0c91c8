"""Theorem 3: a leader-follower tree, decided one vehicle at a time from the root down.

Each vehicle keeps the constraints with its leader (and its own), given the leader's motion:
the decentralized problem that one follower node solves. A pair row off the tree's edges
(``separation between: all`` in a tree) is kept by the reciprocal split, each side half of
its allowance, or whole by the side that can give way when the other cannot
(:meth:`~coord_ros.core.task.Task.off_edge`); the tree's deciding order puts such a partner
first (:attr:`~coord_ros.core.task.Task.order`). :func:`check_tree` runs the
feasibility recursion from the root to the leaves; :func:`make_follower_step` builds one
vehicle's per-period step (the hot path); :class:`LeaderFollowerController` chains them.
"""
import math
from types import SimpleNamespace

import numpy as np

from coord_ros.core.active_set import ACTIVE_TOL
from coord_ros.core.constraints import Distance, DistanceBand, RelativePosition
from coord_ros.core.control_step import ControlStep
from coord_ros.core.deadlock import make_handler
from coord_ros.core.distributed import listen_floors
from coord_ros.core.feasibility import check, check_with_limits
from coord_ros.core.follower import FollowerProgram
from coord_ros.core.motion import MotionOptions
from coord_ros.core.nominal import (
    make_input_nominal, make_nominal_inputs, make_pursuit, PursuitGains)
from coord_ros.core.system import follower_system
from coord_ros.core.task import Task, UNDIRECTED


def pursuit_distance(task, vid):
    """The distance ``d*`` a follower's pursuit aims at, from its constraints with its leader.

    A distance equality gives ``d``; a band its middle; a relative position its offset's
    length at ``t = 0``; otherwise the initial distance.
    """
    v = task.by_id[vid]
    for c in task.responsible(vid):
        if isinstance(c, Distance):
            return c.distance
        if isinstance(c, DistanceBand):
            return 0.5 * (c.lower + c.upper)
        if isinstance(c, RelativePosition):
            return math.hypot(*c.offset_at(0.0))
    leader = task.by_id[v.leader]
    a = (np.asarray(leader.initial)[[leader.model.index('x'), leader.model.index('y')]]
         - np.asarray(v.initial)[[v.model.index('x'), v.model.index('y')]])
    return float(np.hypot(*a))


def make_follower_step(task, vid, options=MotionOptions(), gains=PursuitGains()):
    """The per-period step of vehicle ``vid`` (Theorem 3): a :class:`~.follower.FollowerProgram`.

    Call it as ``step(states, leader_velocity, t) -> Motion``: ``states`` maps the vehicle and
    its leader to their states, ``leader_velocity`` is the leader's ``p'`` (None for a root).
    A follower without nominal inputs pursues its leader (:func:`~.nominal.make_pursuit`).
    """
    vehicle = task.by_id[vid]
    if vehicle.leader is not None and not vehicle.nominal:
        nominal = make_pursuit(task.by_id[vehicle.leader].model, vehicle.model,
                               pursuit_distance(task, vid), gains)
    else:
        nominal = make_input_nominal(vehicle.model, make_nominal_inputs(vehicle))
    return FollowerProgram(task, vid, options, nominal)


class LeaderFollowerController:
    """The whole tree, root first: each vehicle's step gets its leader's new velocity."""

    def __init__(self, task, options=MotionOptions(), gains=PursuitGains()):
        self.task = task
        self.options = options
        self.gains = gains
        self.steps = {vid: make_follower_step(task, vid, options, gains) for vid in task.order}
        #: deadlock detection (:mod:`~coord_ros.core.deadlock`; a tree is not resolved: each
        #: follower's nominal is its pursuit of its leader)
        self.deadlock = make_handler(task, options.deadlock)

    def step(self, P, t, nominal=None):
        """``{id: Motion}`` for every vehicle at ``(P, t)``; ``nominal``: nominal inputs
        stacked in ``task.input_names`` order (a user's controller to filter), or a law
        ``nominal(P, t)`` giving them, optional."""
        task = self.task
        if callable(nominal):
            nominal = np.asarray(nominal(P, t), dtype=float)
        states = task.split(np.asarray(P, dtype=float))
        velocities, motions = {}, {}
        for vid in task.order:
            leader = task.by_id[vid].leader
            own = None if nominal is None else nominal[task.input_slices[vid]]
            step = self.steps[vid]
            motion = step(states, velocities.get(leader), t, own,
                          {p: velocities[p] for p in step.whole} if step.whole else None)
            motions[vid] = motion
            velocities[vid] = motion.velocities
        return motions

    def control(self, P, t, nominal=None):
        """The :class:`~coord_ros.core.controller.ControlStep` at ``(P, t)``."""
        task = self.task
        P = np.asarray(P, dtype=float)
        if callable(nominal):
            nominal = np.asarray(nominal(P, t), dtype=float)
        motions = self.step(P, t, nominal)
        inputs = np.empty(task.n_inputs)
        velocities = np.empty(task.n_states)
        asked = np.empty(task.n_states)
        for vid, m in motions.items():
            inputs[task.input_slices[vid]] = m.inputs
            velocities[task.state_slices[vid]] = m.velocities
            asked[task.state_slices[vid]] = m.nominal
        status = tuple(motions[v].status for v in task.ids)
        reasons = {v: motions[v].reason for v, s in zip(task.ids, status) if s != 'optimal'}
        deadlocks = self.deadlock.observe(
            t, asked, velocities, lambda held: self._held_problem(P, t, motions, held), inputs)
        return ControlStep(inputs, velocities, status, reasons, motions,
                           None if nominal is None else np.asarray(nominal, float), deadlocks)

    def _held_problem(self, P, t, motions, held):
        """The held followers' motion QPs (their inequality rows and linear cost terms)
        placed side by side over the task's inputs: what deadlock detection reads."""
        task = self.task
        states = task.split(P)
        blocks, h, names = [], [], []
        f = np.zeros(task.n_inputs)
        for vid, is_held in zip(task.ids, held):
            if not is_held:
                continue
            follower = self.steps[vid]
            leader = task.by_id[vid].leader
            lv = None if leader is None else motions[leader].velocities
            kv = follower.known_velocity(lv, {p: motions[p].velocities for p in follower.whole})
            problem = follower.program.build(follower.layout.stack(states), t,
                                             np.asarray(motions[vid].nominal, float), kv)
            cols = task.input_slices[vid]
            G = np.zeros((problem.qp.h.size, task.n_inputs))
            G[:, cols] = np.asarray(problem.qp.G)
            blocks.append(G)
            h.append(problem.qp.h)
            names.extend(problem.ineq_names)
            f[cols] = problem.qp.f
        G = np.vstack(blocks) if blocks else np.zeros((0, task.n_inputs))
        qp = SimpleNamespace(G=G, h=np.concatenate(h) if h else np.zeros(0), f=f)
        return SimpleNamespace(qp=qp, ineq_names=tuple(names))

    def deadlock_log(self):
        """Every :class:`~coord_ros.core.deadlock.Deadlock` episode so far (detected, not
        resolved: README: Deadlocks)."""
        return self.deadlock.log()

    def check(self, P, t=0.0, method='exact', active_tol=ACTIVE_TOL, limits=True):
        """Theorem 3's recursion (:func:`check_tree`): ``{id: FeasibilityResult}``."""
        return check_tree(self.task, P, t, method, active_tol, self.options, self.gains, limits)


def partner_floors(task, options=MotionOptions()):
    """Per follower of a tree with pairs off its edges, the smallest listen radius [m] within
    which it must have its partners' states for its QP to be exact (the reach of those rows,
    :func:`~coord_ros.core.distributed.listen_floors`; its leader is always heard, so its
    edge's rows do not count); only the followers with such partners."""
    out = {}
    for vid in task.ids:
        off = task.off_edge(vid)
        if off:
            rows = Task(task.vehicles, [c for c, _, _ in off], UNDIRECTED)
            out[vid] = listen_floors(rows, options, (vid,))[vid]
    return out


class FollowerWatch:
    """Deadlock detection for one follower alone (what its node runs): the core's detection
    (:mod:`~coord_ros.core.deadlock`) over the follower and the vehicles its rows name, whose
    motion is given. It finds the follower held against its rows, balanced (KKT), as
    :class:`LeaderFollowerController` finds it for the whole tree; the episodes of the
    followers of one deadlock join in whoever reads them all (the supervisor on ROS)."""

    def __init__(self, task, step, options=MotionOptions()):
        self.step, self.vid = step, step.vid
        ids = (step.vid,) + step.kept.known
        #: the follower first (its inputs are the first columns), then the known vehicles
        self.local = Task([task.by_id[v] for v in ids], step.kept.constraints, UNDIRECTED)
        self.handler = make_handler(self.local, options.deadlock)
        self._m = step.model.n_inputs

    def observe(self, t, states, motion, leader_velocity=None, partner_velocities=None):
        """The deadlocks open at ``t`` that hold this follower, after its step ``motion`` at
        ``states`` (``{id: p}`` of it and the vehicles its rows name)."""
        local, m = self.local, self._m
        sl = local.state_slices[self.vid]
        p_nom, p = np.zeros(local.n_states), np.zeros(local.n_states)
        p_nom[sl], p[sl] = motion.nominal, motion.velocities
        u = np.zeros(local.n_inputs)
        u[:m] = motion.inputs

        def problem(held):
            step = self.step
            kv = step.known_velocity(leader_velocity, partner_velocities)
            built = step.program.build(step.layout.stack(states), t,
                                       np.asarray(motion.nominal, float), kv)
            G = np.zeros((built.qp.h.size, local.n_inputs))
            G[:, :m] = np.asarray(built.qp.G)
            f = np.zeros(local.n_inputs)
            f[:m] = built.qp.f
            return SimpleNamespace(qp=SimpleNamespace(G=G, h=built.qp.h, f=f),
                                   ineq_names=built.ineq_names)
        return tuple(d for d in self.handler.observe(t, p_nom, p, problem, u)
                     if self.vid in d.vehicles)


def check_tree(task, P, t=0.0, method='exact', active_tol=ACTIVE_TOL, options=MotionOptions(),
               gains=PursuitGains(), limits=True):
    """Theorem 3's recursion: ``{id: FeasibilityResult}`` from the root to the leaves.

    Each vehicle is checked given the motion its leader will actually make (the motion QP's
    answer); when a leader has no admissible motion its witness (or the QP's least-violating
    motion) is passed down, and its followers are checked against that.
    """
    controller = LeaderFollowerController(task, options, gains)
    motions = controller.step(P, t)
    results = {}
    for vid in task.order:
        leader = task.by_id[vid].leader
        lv = motions[leader].velocities if leader else None
        pv = {p: motions[p].velocities for _, share, p in task.off_edge(vid) if share == 1.0}
        plain = follower_system(task, vid, P, lv, t, active_tol, partner_velocities=pv)
        results[vid] = (check_with_limits(follower_system(task, vid, P, lv, t, active_tol,
                                                          limits=True, partner_velocities=pv),
                                          plain, method)
                        if limits else check(plain, method))
    return results
