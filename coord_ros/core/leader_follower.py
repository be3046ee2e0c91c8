"""Theorem 3: a leader-follower tree, decided one vehicle at a time from the root down.

Each vehicle keeps only the constraints with its leader (and its own), given the leader's
motion: the decentralized problem that one follower node solves. :func:`check_tree` runs the
feasibility recursion from the root to the leaves; :func:`make_follower_step` builds one
vehicle's per-period step (the hot path); :class:`LeaderFollowerController` chains them.
"""
import math

import numpy as np

from coord_ros.core.active_set import ACTIVE_TOL
from coord_ros.core.centralized import nominal_inputs
from coord_ros.core.constraints import Distance, DistanceBand, RelativePosition
from coord_ros.core.feasibility import check
from coord_ros.core.motion import build_motion_problem, MotionOptions, solve_motion
from coord_ros.core.nominal import input_nominal, pursuit, PursuitGains
from coord_ros.core.system import follower_system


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
    """The per-period step of vehicle ``vid`` (Theorem 3), as a closure.

    Returns ``step(states, leader_velocity, t) -> Motion``: ``states`` maps the vehicle and its
    leader to their states, ``leader_velocity`` is the leader's ``p'`` (ignored for a root).
    """
    vehicle = task.by_id[vid]
    constraints = task.responsible(vid)
    leader_id = vehicle.leader
    own_nominal = nominal_inputs(vehicle)
    use_pursuit = leader_id is not None and not vehicle.nominal
    distance = pursuit_distance(task, vid) if use_pursuit else 0.0
    leader_model = task.by_id[leader_id].model if leader_id else None
    decide = (vid,)

    def step(states, leader_velocity, t):
        p = states[vid]
        if use_pursuit:
            nom = pursuit(leader_model, states[leader_id], leader_velocity, vehicle.model, p,
                          distance, gains)
        else:
            nom = input_nominal(vehicle.model, p, own_nominal(t))
        known = {leader_id: leader_velocity} if leader_id else None
        problem = build_motion_problem(task, states, t, decide, constraints, {vid: nom},
                                       options, known)
        return solve_motion(problem, options)
    return step


class LeaderFollowerController:
    """The whole tree, root first: each vehicle's step gets its leader's new velocity."""

    def __init__(self, task, options=MotionOptions(), gains=PursuitGains()):
        self.task = task
        self.options = options
        self.steps = {vid: make_follower_step(task, vid, options, gains) for vid in task.order}

    def step(self, P, t):
        """``{id: Motion}`` for every vehicle at ``(P, t)``."""
        states = self.task.split(np.asarray(P, dtype=float))
        velocities, motions = {}, {}
        for vid in self.task.order:
            leader = self.task.by_id[vid].leader
            motion = self.steps[vid](states, velocities.get(leader), t)
            motions[vid] = motion
            velocities[vid] = motion.velocities
        return motions


def check_tree(task, P, t=0.0, method='exact', active_tol=ACTIVE_TOL, options=MotionOptions(),
               gains=PursuitGains()):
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
        results[vid] = check(follower_system(task, vid, P, lv, t, active_tol), method)
    return results
