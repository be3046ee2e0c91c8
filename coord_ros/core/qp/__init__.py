"""QP problems and the solver interface."""
from coord_ros.core.qp.problem import QP, QPError, QPSolution
from coord_ros.core.qp.solvers import available, resolve, solve

__all__ = ['QP', 'QPError', 'QPSolution', 'solve', 'resolve', 'available']
