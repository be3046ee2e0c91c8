"""What a QP backend declares about itself (the registry of :mod:`.solvers` reads it)."""
from dataclasses import dataclass
import time

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class Backend:
    """One QP solver adapter.

    Attributes:
        name: the name a scenario's ``controller.solver`` gives.
        solve: ``solve(qp, warm_start=None, **settings) -> QPSolution``.
        dense: it takes dense matrices (a layout then fills dense buffers).
        sparse: it takes scipy.sparse matrices (CSC).
        finite_bounds: it needs finite bounds (infinite ones are sent as +-1e30 or 1e20).
        doc: one line for the documentation.
    """

    name: str
    solve: object
    dense: bool = True
    sparse: bool = False
    finite_bounds: bool = False
    doc: str = ''


def dense(m):
    """A matrix as a dense float array."""
    return m.toarray() if sp.issparse(m) else np.asarray(m, dtype=float)


#: what DAQP and proxsuite take for "no bound"
BIG = 1e30
#: DAQP's sense flag of an equality row (``lower = upper``)
DAQP_EQUALITY = 5


def finite(v, big=BIG):
    """Infinite bounds as +-big (what DAQP and proxsuite take for 'no bound')."""
    return np.clip(v, -big, big)


def daqp_stacked(H, f, M, upper, lower, sense, settings=None):
    """One dense DAQP call on rows already stacked as DAQP takes them (simple bounds first,
    then ``lower <= M x <= upper``, equalities flagged :data:`DAQP_EQUALITY`, rows scaled to
    unit norm by the caller, :func:`row_scale`): ``(x or None, seconds, exit flag)``, ``x``
    only when DAQP found a finite solution. Every caller of DAQP goes through here: the
    motion QP's backend, the decomposition's blocks, feasibility's least-norm witness, the
    follower's generated step."""
    import daqp
    start = time.perf_counter()
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(H, dtype=float),
                               np.ascontiguousarray(f, dtype=float),
                               np.ascontiguousarray(M, dtype=float),
                               np.ascontiguousarray(upper, dtype=float),
                               np.ascontiguousarray(lower, dtype=float),
                               np.ascontiguousarray(sense, dtype=np.int32), **(settings or {}))
    elapsed = time.perf_counter() - start
    found = flag >= 1 and bool(np.all(np.isfinite(x)))
    return (np.asarray(x) if found else None), elapsed, flag


def row_scale(A):
    """``1/max(|A_k|, 1e-12)`` per row: DAQP's tolerances are absolute,
    so rows are brought to unit norm before solving, or a nearly singular row (e.g. at
    ``<a_ij, b_j> ~ 0``) would be treated as already satisfied."""
    return 1.0 / np.maximum(np.sqrt(np.einsum('ij,ij->i', A, A)), 1e-12)
