"""What a controller decided at one state: the result type every controller returns
(:mod:`coord_ros.core.controller` picks the controller; each one builds this)."""
from typing import NamedTuple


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
