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
from coord_ros.core.active_set import ACTIVE_TOL
from coord_ros.core.centralized import CentralizedController, check_centralized
from coord_ros.core.control_step import ControlStep  # noqa: F401 (the result type, here too)
from coord_ros.core.distributed import DistributedController
from coord_ros.core.leader_follower import check_tree, LeaderFollowerController
from coord_ros.core.motion import MotionOptions
from coord_ros.core.nominal import PursuitGains
from coord_ros.core.task import LEADER_FOLLOWER


def make_controller(task, options=MotionOptions(), gains=PursuitGains()):
    """The controller for ``task``'s graph (see the module docstring)."""
    if task.graph == LEADER_FOLLOWER:
        return LeaderFollowerController(task, options, gains)
    if options.distributed:
        return DistributedController(task, options)
    return CentralizedController(task, options)


def check_task(task, P, t=0.0, method='exact', active_tol=ACTIVE_TOL, limits=True,
               options=MotionOptions(), gains=PursuitGains()):
    """What the controller of ``task`` decides at ``P`` (its ``check``), without compiling
    its motion program: Theorem 2 on all rows for an undirected graph, centralized or
    distributed (``{'all vehicles': result}``), Theorem 3's recursion for a tree
    (``{id: result}``)."""
    if task.graph == LEADER_FOLLOWER:
        return check_tree(task, P, t, method, active_tol, options, gains, limits)
    return {'all vehicles': check_centralized(task, P, t, method, active_tol, limits)}
