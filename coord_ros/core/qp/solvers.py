"""One small interface to many QP solvers, chosen by name.

* ``'daqp'``: DAQP called directly (dense, active-set; the fastest path for the tiny
  per-follower problems, where ``qpsolvers``' generic wrapper would cost tens of µs a call).
* ``'proxsuite'``: proxsuite's dense ProxQP called directly, tolerances tightened to 1e-9
  (its defaults leave errors up to ~5e-3; its warm-start option is not used, see
  ``../shared/notes/measured-here.md``).
* any other name (``'osqp'``, ``'clarabel'``, ``'proxqp'``, ``'quadprog'``...): through
  ``qpsolvers.solve_problem`` with sparse matrices where the solver takes them.
* ``'auto'``: DAQP up to ``AUTO_DENSE_MAX`` variables, else ``AUTO_SPARSE`` (by measurement,
  see ``BENCHMARKS.md``).

Every backend returns a :class:`~coord_ros.core.qp.problem.QPSolution`; "no solution" is data
(``found=False``), never an exception. Unknown names raise
:class:`~coord_ros.core.errors.SolverNotFound` with an install hint.
"""
import time

import numpy as np
import scipy.sparse as sp

from coord_ros.core.errors import SolverNotFound
from coord_ros.core.qp.problem import QPSolution

#: Largest number of variables solved densely by ``'auto'``.
AUTO_DENSE_MAX = 150
#: The sparse backend ``'auto'`` uses beyond that.
AUTO_SPARSE = 'osqp'
_BIG = 1e30
_SPARSE_OK = {'osqp', 'clarabel', 'proxqp', 'scs', 'highs', 'piqp', 'qpalm', 'gurobi',
              'mosek', 'cvxopt', 'ecos', 'kvxopt', 'qpswift', 'hpipm'}


def _dense(m):
    return m.toarray() if sp.issparse(m) else np.asarray(m, dtype=float)


def _finite(v, big=_BIG):
    """Infinite bounds as +-big (what DAQP and proxsuite take for 'no bound')."""
    return np.clip(v, -big, big)


def row_scale(A):
    """``1/max(|A_k|, 1e-12)`` per row: DAQP's tolerances are absolute,
    so rows are brought to unit norm before solving, or a nearly singular row (e.g. at
    ``<a_ij, b_j> ~ 0``) would be treated as already satisfied."""
    return 1.0 / np.maximum(np.sqrt(np.einsum('ij,ij->i', A, A)), 1e-12)


def _solve_daqp(qp, warm_start=None, **settings):
    import daqp
    n, nb, nh = qp.n, qp.b.size, qp.h.size
    # one pass: unit-norm rows written straight into one stacked matrix
    A = np.empty((nb + nh, n))
    scale = np.empty(nb + nh)
    for block, rows in ((slice(0, nb), qp.A), (slice(nb, nb + nh), qp.G)):
        if block.stop > block.start:
            M = _dense(rows)
            scale[block] = row_scale(M)
            np.multiply(M, scale[block, None], out=A[block])
    has_bounds = np.any(np.isfinite(qp.lb)) or np.any(np.isfinite(qp.ub))
    lo_b = _finite(qp.lb) if has_bounds else np.zeros(0)
    up_b = _finite(qp.ub) if has_bounds else np.zeros(0)
    b, h = qp.b * scale[:nb], qp.h * scale[nb:]
    bupper = np.concatenate([up_b, b, h])
    blower = np.concatenate([lo_b, b, np.full(nh, -_BIG)])
    sense = np.zeros(bupper.shape, dtype=np.int32)
    sense[lo_b.size:lo_b.size + nb] = 5
    if warm_start is not None:
        settings['primal_start'] = np.asarray(warm_start, dtype=float)
    start = time.perf_counter()
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(_dense(qp.H)), np.ascontiguousarray(qp.f),
                               A, bupper, blower, sense, **settings)
    elapsed = time.perf_counter() - start
    found = flag >= 1 and bool(np.all(np.isfinite(x)))
    return QPSolution(np.asarray(x) if found else None, found, 'daqp', f'exitflag {flag}',
                      elapsed)


def _solve_proxsuite(qp, warm_start=None, eps_abs=1e-9, **settings):
    from proxsuite import proxqp
    n = qp.n
    G = _dense(qp.G)
    C = np.vstack([G, np.eye(n)])
    lower = np.concatenate([np.full(qp.h.shape, -1e20), _finite(qp.lb, 1e20)])
    upper = np.concatenate([qp.h, _finite(qp.ub, 1e20)])
    solver = proxqp.dense.QP(n, qp.b.size, C.shape[0])
    solver.settings.eps_abs = eps_abs
    solver.settings.eps_rel = 0.0
    for key, value in settings.items():
        setattr(solver.settings, key, value)
    A = _dense(qp.A) if qp.b.size else None
    b = qp.b if qp.b.size else None
    start = time.perf_counter()
    solver.init(_dense(qp.H), qp.f, A, b, C, lower, upper)
    solver.solve() if warm_start is None else solver.solve(np.asarray(warm_start), None, None)
    elapsed = time.perf_counter() - start
    status = solver.results.info.status
    found = status == proxqp.QPSolverOutput.PROXQP_SOLVED and bool(
        np.all(np.isfinite(solver.results.x)))
    return QPSolution(np.array(solver.results.x) if found else None, found, 'proxsuite',
                      str(status), elapsed)


def _solve_qpsolvers(name, qp, warm_start=None, **settings):
    import qpsolvers
    if name not in qpsolvers.available_solvers:
        raise SolverNotFound(
            f'QP solver {name!r} is not available (installed: '
            f'{", ".join(["daqp", "proxsuite"] + sorted(qpsolvers.available_solvers))}); '
            f'install it, e.g. pip install {name}')
    if name in _SPARSE_OK:
        conv = sp.csc_matrix
    else:
        conv = _dense
    settings = {'verbose': False, **settings}
    if name == 'osqp':
        # tight tolerances (its defaults err by ~7e-3); no polishing: OSQP 1.x prints
        # "Polishing not needed" on stdout whatever its verbose setting
        settings = {'eps_abs': 1e-7, 'eps_rel': 1e-7, **settings}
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


def resolve(name, n):
    """The backend name ``solve`` would use for ``name`` on ``n`` variables."""
    if name == 'auto':
        return 'daqp' if n <= AUTO_DENSE_MAX else AUTO_SPARSE
    return name


def solve(qp, solver='auto', warm_start=None, **settings):
    """Solve a :class:`~coord_ros.core.qp.problem.QP` with the solver named ``solver``.

    Extra keyword arguments are forwarded to the backend as its settings.
    """
    name = resolve(solver, qp.n)
    if name == 'daqp':
        return _solve_daqp(qp, warm_start, **settings)
    if name == 'proxsuite':
        return _solve_proxsuite(qp, warm_start, **settings)
    if name.startswith('qpsolvers:'):
        name = name.split(':', 1)[1]
    return _solve_qpsolvers(name, qp, warm_start, **settings)


def available():
    """Names ``solve`` accepts on this machine."""
    try:
        import qpsolvers
        others = sorted(qpsolvers.available_solvers)
    except ImportError:
        others = []
    return ['auto', 'daqp', 'proxsuite'] + [f'qpsolvers:{s}' for s in others] + others
