"""Any solver ``qpsolvers`` has on this machine, by its name (``osqp``, ``clarabel``,
``proxqp``, ``quadprog``...), with sparse matrices where the solver takes them; also as
``qpsolvers:<name>`` to force the wrapper for a name that has a direct backend."""
import time

import numpy as np
import qpsolvers
import scipy.sparse as sp

from coord_ros.core.errors import SolverNotFound
from coord_ros.core.qp.backend import Backend, dense as _dense
from coord_ros.core.qp.problem import QPSolution

#: qpsolvers backends that take sparse matrices.
SPARSE = {'osqp', 'clarabel', 'proxqp', 'scs', 'highs', 'piqp', 'qpalm', 'gurobi', 'mosek',
          'cvxopt', 'ecos', 'kvxopt', 'qpswift', 'hpipm'}


def _solve_qpsolvers(name, qp, warm_start=None, **settings):
    if name not in qpsolvers.available_solvers:
        raise SolverNotFound(
            f'QP solver {name!r} is not available through qpsolvers (it has: '
            f'{", ".join(sorted(qpsolvers.available_solvers))}); install it, e.g. '
            f'pip install {name}')
    if name in SPARSE:
        conv = sp.csc_matrix
    else:
        conv = _dense
    settings = {'verbose': False, **settings}
    if name == 'osqp':
        # tight tolerances (its defaults err by ~7e-3); no polishing: OSQP 1.x prints
        # "Polishing not needed" on stdout whatever its verbose setting
        settings = {'eps_abs': 1e-7, 'eps_rel': 1e-7, **settings}
    elif name == 'proxqp':
        # its defaults leave errors of ~5e-3 (measured: 0.0053 on a 2-variable QP)
        settings = {'eps_abs': 1e-9, 'eps_rel': 0.0, **settings}
    problem = qpsolvers.Problem(
        conv(qp.H), qp.f,
        conv(qp.G) if qp.h.size else None, qp.h if qp.h.size else None,
        conv(qp.A) if qp.b.size else None, qp.b if qp.b.size else None,
        qp.lb if np.any(np.isfinite(qp.lb)) else None,
        qp.ub if np.any(np.isfinite(qp.ub)) else None)
    start = time.perf_counter()
    sol = qpsolvers.solve_problem(problem, solver=name, initvals=warm_start, **settings)
    elapsed = time.perf_counter() - start
    found = bool(sol.found) and sol.x is not None and bool(np.all(np.isfinite(sol.x)))
    return QPSolution(np.asarray(sol.x) if found else None, found, name,
                      'found' if found else 'not found', elapsed)


def backends():
    """One :class:`Backend` per solver ``qpsolvers`` finds here."""
    out = []
    for name in sorted(qpsolvers.available_solvers):
        def solve(qp, warm_start=None, _name=name, **settings):
            return _solve_qpsolvers(_name, qp, warm_start, **settings)
        out.append(Backend(name, solve, dense=name not in SPARSE, sparse=name in SPARSE,
                           doc=f'{name} through qpsolvers'))
    return out


def solve_named(name, qp, warm_start=None, **settings):
    """The wrapper for ``name`` (raises :class:`SolverNotFound` when qpsolvers lacks it)."""
    return _solve_qpsolvers(name, qp, warm_start, **settings)
