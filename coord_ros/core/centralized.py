"""Theorems 1-2: the whole group on an undirected graph, decided together.

:func:`check_centralized` decides feasibility at a state (exactly, or with Algorithm 1);
:class:`CentralizedController` generates every vehicle's motion from one QP per step.
"""
import numpy as np

from coord_ros.core.active_set import ACTIVE_TOL
from coord_ros.core.commands import SettableNominals
from coord_ros.core.control_step import ControlStep
from coord_ros.core.deadlock import make_handler
from coord_ros.core.feasibility import check, check_with_limits
from coord_ros.core.motion import MotionOptions, MotionProgram
from coord_ros.core.nominal import make_fleet_nominal, nominal_now
from coord_ros.core.system import centralized_system, without_limits


def check_centralized(task, P, t=0.0, method='exact', active_tol=ACTIVE_TOL, limits=True):
    """Theorem 2 at stacked state ``P``, as a :class:`~.feasibility.FeasibilityResult`.

    ``limits``: decide within the vehicles' input limits (and say when only they forbid a
    motion); ``False``: the paper's test alone.
    """
    if not limits:
        return check(centralized_system(task, P, t, active_tol), method)
    limited = centralized_system(task, P, t, active_tol, limits=True)
    return check_with_limits(limited, without_limits(limited), method)


class CentralizedController(SettableNominals):
    """One QP over all vehicles' inputs per step (the motion layer of Theorem 2), on one
    compiled :class:`~coord_ros.core.motion.MotionProgram`. It remembers the inputs it
    returned last (``held``, the predictor of sampled equalities) and the state of deadlock
    handling (``deadlock``, :mod:`coord_ros.core.deadlock`: turns, held timers, episodes);
    :meth:`reset` forgets both.
    """

    def __init__(self, task, options=MotionOptions()):
        self.task = task
        self.options = options
        self._nominal = make_fleet_nominal(task)
        self.program = MotionProgram(task, task.ids, task.constraints, options)
        #: the inputs held over the last period (the sampled-equality predictor)
        self.held = None
        #: deadlock detection and resolution (:class:`~coord_ros.core.deadlock.DeadlockHandler`)
        self.deadlock = make_handler(task, options.deadlock)
        #: the deadlocks open at the last step, and the nominal inputs it was given
        self.deadlocks = ()
        self.last_nominal = None

    def reset(self):
        """Forget the inputs held over the last period and the deadlock state (a new run)."""
        self.held = None
        self.deadlock.reset()
        self.deadlocks, self.last_nominal = (), None

    def deadlock_log(self):
        """Every :class:`~coord_ros.core.deadlock.Deadlock` episode so far."""
        return self.deadlock.log()

    def nominal_inputs(self, P, t):
        """The scenario's nominal inputs at ``(P, t)``, stacked in ``task.input_names`` order
        (formulas of each vehicle's own state and ``t``, or goal laws)."""
        return self._nominal(P, t)

    def step(self, P, t, nominal=None):
        """Inputs for all vehicles at ``(P, t)`` as one :class:`~coord_ros.core.motion.Motion`.

        Args:
            nominal: nominal inputs ``u_nom`` for this step, stacked in ``task.input_names``
                order (a user's controller to filter), or the user's controller itself as
                a law ``nominal(P, t) -> u_nom`` (then deadlock resolution reads the way
                it heads for whatever its gains); default: the scenario's. Where
                separation rows exist, deadlock resolution (``options.deadlock``) may turn it
                before the QP; the deadlocks open after the step are ``self.deadlocks``.
        """
        P = np.asarray(P, dtype=float)
        u_nom, law, given = nominal_now(nominal, self._nominal, P, t)
        self.last_nominal = u_nom
        lay = self.program.layout
        f0, F = lay.fields(P)
        u_ask = self.deadlock.nominal(P, t, u_nom, law, given)
        p_nom = lay.velocities(f0, F, u_nom)
        p_ask = p_nom if u_ask is u_nom else lay.velocities(f0, F, u_ask)
        motion = self.program.step(P, t, p_ask, held=self.held)
        self.held = motion.inputs
        self.deadlocks = self.deadlock.observe(t, p_nom, motion.velocities,
                                               self.program.problem, motion.inputs)
        return motion

    def control(self, P, t, nominal=None):
        """The :class:`~coord_ros.core.controller.ControlStep` at ``(P, t)``: the columns of
        the one motion are the task's own order (``task.input_names``, ``task.variables``)."""
        m = self.step(P, t, nominal)
        n = len(self.task.ids)
        reasons = {} if m.status == 'optimal' else {v: m.reason for v in self.task.ids}
        return ControlStep(m.inputs, m.velocities, (m.status,) * n, reasons,
                           {'all vehicles': m}, self.last_nominal, self.deadlocks)

    def check(self, P, t=0.0, method='exact', active_tol=ACTIVE_TOL, limits=True):
        """Theorem 2 (:func:`check_centralized`): ``{'all vehicles': FeasibilityResult}``."""
        return {'all vehicles': check_centralized(self.task, P, t, method, active_tol,
                                                  limits)}
