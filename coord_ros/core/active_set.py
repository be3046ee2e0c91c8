"""The active set ``chi(P)`` of inequality rows (paper eq. (14))."""
import numpy as np

#: Default tolerance: a row with ``g >= -ACTIVE_TOL`` counts as active.
ACTIVE_TOL = 1e-6


def active_set(values, tol=ACTIVE_TOL):
    """Boolean mask of the active rows: ``g >= -tol`` (violated rows are active too)."""
    return np.asarray(values, dtype=float) >= -float(tol)
