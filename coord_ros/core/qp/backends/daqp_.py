"""DAQP called directly: dense, active-set; the fastest path for the small per-follower and
fleet problems (``qpsolvers``' generic wrapper would cost tens of µs a call). Rows are scaled
to unit norm (its tolerances are absolute)."""
import threading

import daqp  # noqa: F401 (this backend exists only where DAQP imports)
import numpy as np

from coord_ros.core.qp.backend import (
    Backend, BIG, DAQP_EQUALITY, daqp_stacked, dense as _dense, finite as _finite, row_scale)
from coord_ros.core.qp.problem import QPSolution
#: per thread, the stacked-row buffer of the last shape: a fresh 1 MB array each call costs
#: more in first-touch page faults than the solve (measured on the 1,225-row fleet QP)
_WORK = threading.local()


def _buffer(shape):
    buf = getattr(_WORK, 'rows', None)
    if buf is None or buf.shape != shape:
        buf = _WORK.rows = np.empty(shape)
    return buf


def solve(qp, warm_start=None, **settings):
    n, nb, nh = qp.n, qp.b.size, qp.h.size
    # one pass: unit-norm rows written straight into one stacked matrix
    A = _buffer((nb + nh, n))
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
    blower = np.concatenate([lo_b, b, np.full(nh, -BIG)])
    sense = np.zeros(bupper.shape, dtype=np.int32)
    sense[lo_b.size:lo_b.size + nb] = DAQP_EQUALITY
    if warm_start is not None:
        settings['primal_start'] = np.asarray(warm_start, dtype=float)
    x, elapsed, flag = daqp_stacked(_dense(qp.H), qp.f, A, bupper, blower, sense, settings)
    return QPSolution(x, x is not None, 'daqp', f'exitflag {flag}', elapsed)


BACKEND = Backend('daqp', solve, dense=True, sparse=False, finite_bounds=True,
                  doc='DAQP, dense active-set, called directly')
