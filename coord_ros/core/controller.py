"""One controller interface for both graph kinds.

* an undirected graph (Theorems 1-2): :class:`~.centralized.CentralizedController`, one QP over
  every vehicle's inputs;
* a leader-follower tree (Theorem 3): :class:`~.leader_follower.LeaderFollowerController`,
  follower by follower from the root, each given its leader's new motion;
* an undirected graph of inequalities with ``options.distributed``:
  :class:`~.distributed.DistributedController`, every vehicle its own QP.

Both offer ``control(P, t, nominal=None) -> ControlStep`` (every vehicle's inputs and
velocities stacked in the task's order, per-vehicle status and reason, the deadlocks open),
``check(P, t, ...) -> {block: FeasibilityResult}`` and ``deadlock_log()`` (every deadlock
episode so far, :mod:`~coord_ros.core.deadlock`); :func:`make_controller` picks the one for a
task, so the simulator and the CLI never branch on the graph type.
"""
from typing import NamedTuple

from coord_ros.core.motion import MotionOptions
from coord_ros.core.nominal import PursuitGains
from coord_ros.core.task import LEADER_FOLLOWER


class ControlStep(NamedTuple):
    """What a controller decided at one state.

    Attributes:
        inputs: stacked inputs of every vehicle, ``task.input_names`` order.
        velocities: stacked ``P'``, ``task.variables`` order.
        status: per vehicle (task order): ``optimal``, ``relaxed``, ``degraded`` or ``failed``.
        reasons: per vehicle id whose status is not optimal, the one-line reason.
        motions: the underlying :class:`~coord_ros.core.motion.Motion` objects by block (one
            per follower in a tree, ``'all vehicles'`` for a centralized step).
        nominal: the nominal inputs the step was asked to stay closest to, stacked like
            ``inputs`` (before any deadlock resolution; ``None`` where the nominal is a
            velocity, as a follower's pursuit).
        deadlocks: the :class:`~coord_ros.core.deadlock.Deadlock` episodes open at this step.
    """

    inputs: object
    velocities: object
    status: tuple
    reasons: dict
    motions: dict
    nominal: object = None
    deadlocks: tuple = ()


def make_controller(task, options=MotionOptions(), gains=PursuitGains()):
    """The controller for ``task``'s graph (see the module docstring)."""
    if task.graph == LEADER_FOLLOWER:
        from coord_ros.core.leader_follower import LeaderFollowerController
        return LeaderFollowerController(task, options, gains)
    if options.distributed:
        from coord_ros.core.distributed import DistributedController
        return DistributedController(task, options)
    from coord_ros.core.centralized import CentralizedController
    return CentralizedController(task, options)
