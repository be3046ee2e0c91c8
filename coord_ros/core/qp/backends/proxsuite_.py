"""proxsuite's dense ProxQP called directly, tolerances tightened to 1e-9 (its defaults leave
errors up to ~5e-3). Its ``WARM_START_WITH_PREVIOUS_RESULT`` option returned wrong solutions
while reporting success on this machine, so a QP object is built per call."""
import time

import numpy as np
from proxsuite import proxqp

from coord_ros.core.qp.backend import Backend, dense as _dense, finite as _finite
from coord_ros.core.qp.problem import QPSolution


def solve(qp, warm_start=None, eps_abs=1e-9, **settings):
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


BACKEND = Backend('proxsuite', solve, dense=True, sparse=False, finite_bounds=True,
                  doc='proxsuite ProxQP (dense), called directly, eps_abs 1e-9')
