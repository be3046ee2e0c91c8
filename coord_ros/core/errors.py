"""The one root of every error coord_ros raises on misuse.

Infeasibility is not an error: it is reported as data in result objects
(:class:`coord_ros.core.feasibility.FeasibilityResult`, :class:`coord_ros.core.motion.Motion`).
"""


class CoordError(Exception):
    """Root of all coord_ros errors."""


class ExpressionError(CoordError):
    """An expression string is not a safe, well-formed formula in the allowed symbols."""


class ModelError(CoordError):
    """A vehicle model is ill-defined (wrong shapes, unknown state, dependent input fields)."""


class ConstraintError(CoordError):
    """A constraint is ill-defined (bad bounds, vehicles lacking the states it needs)."""


class SolverNotFound(CoordError):
    """The QP solver asked for by name is not installed or not known."""


class ScenarioError(CoordError):
    """A scenario file is malformed; the message names the file and the key."""

    def __init__(self, source, key, message):
        self.source = str(source)
        self.key = key
        self.detail = message
        where = f'{self.source}: ' if source else ''
        at = f'{key}: ' if key else ''
        super().__init__(f'{where}{at}{message}')

    def __reduce__(self):                        # picklable across process pools
        return (type(self), (self.source, self.key, self.detail))
