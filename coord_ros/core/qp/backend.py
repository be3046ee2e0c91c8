"""What a QP backend declares about itself (the registry of :mod:`.solvers` reads it)."""
from dataclasses import dataclass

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


def finite(v, big=1e30):
    """Infinite bounds as +-big (what DAQP and proxsuite take for 'no bound')."""
    return np.clip(v, -big, big)


def row_scale(A):
    """``1/max(|A_k|, 1e-12)`` per row: DAQP's tolerances are absolute,
    so rows are brought to unit norm before solving, or a nearly singular row (e.g. at
    ``<a_ij, b_j> ~ 0``) would be treated as already satisfied."""
    return 1.0 / np.maximum(np.sqrt(np.einsum('ij,ij->i', A, A)), 1e-12)
