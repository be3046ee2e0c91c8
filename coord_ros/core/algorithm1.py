"""The paper's Algorithm 1, as written: one null-space vector ``K_l`` at a time.

For each ``l`` it asks whether some scalar ``w_l`` gives ``Omega_I (Kbar + K_l w_l) <= 0``
on the active set, and returns the first one found. It is a heuristic
(``docs/corrections.md``: "Algorithm 1 is incomplete"): with two or more active
inequalities it may report "not found" where a combination of several ``K_l`` works, and its
answer depends on the basis chosen. Use
:func:`coord_ros.core.feasibility.check` for the exact answer.
"""
import time

import numpy as np

from coord_ros.core.null_space import solve_equalities
from coord_ros.core.verdict import FeasibilityResult, structural_singularities

_TOL = 1e-12


def _interval(d, c):
    """``{w : d w <= c}`` as ``(lo, hi)``; empty when ``lo > hi``."""
    lo, hi = -np.inf, np.inf
    for dk, ck in zip(d, c):
        if dk > _TOL:
            hi = min(hi, ck / dk)
        elif dk < -_TOL:
            lo = max(lo, ck / dk)
        elif ck < -_TOL:
            return np.inf, -np.inf
    return lo, hi


def algorithm1(system, basis=None):
    """Run Algorithm 1 on a :class:`~coord_ros.core.system.MixedSystem`.

    Args:
        system: the stacked system at one state (active inequality rows only).
        basis: optional null-space basis (columns) to try instead of the SVD's orthonormal one.
    """
    start = time.perf_counter()
    eq = solve_equalities(system.A, system.b)
    K = eq.basis if basis is None else np.asarray(basis, dtype=float)
    common = dict(method='algorithm1', variables=system.variables, rank=eq.rank,
                  n_equations=system.A.shape[0], equalities_consistent=eq.consistent,
                  particular_solution=eq.particular, null_space=K,
                  active=system.ineq_names[:len(system.ineq_names) - len(system.limit_names)],
                  singularities=structural_singularities(system, eq), margin=np.nan)
    if not eq.consistent:
        return FeasibilityResult(feasible=False, witness=None, weights=None, conflict=(),
                                 reason='no solution of the equality rows (Algorithm 1 line 6)',
                                 solve_time=time.perf_counter() - start, **common)
    if not system.ineq_names:
        return FeasibilityResult(feasible=True, witness=eq.particular,
                                 weights=np.zeros(K.shape[1]), conflict=(),
                                 reason='no active inequality (line 11)',
                                 solve_time=time.perf_counter() - start, **common)
    c = system.h - system.G @ eq.particular
    if K.shape[1] == 0 and np.all(c >= -_TOL):
        return FeasibilityResult(feasible=True, witness=eq.particular, weights=np.zeros(0),
                                 conflict=(), reason='the unique motion Kbar keeps every '
                                 'active inequality', solve_time=time.perf_counter() - start,
                                 **common)
    for k in range(K.shape[1]):
        lo, hi = _interval(system.G @ K[:, k], c)
        if lo <= hi:
            w_k = float(np.clip(0.0, lo, hi))
            w = np.zeros(K.shape[1])
            w[k] = w_k
            return FeasibilityResult(
                feasible=True, witness=eq.particular + K[:, k] * w_k, weights=w, conflict=(),
                reason=f'K_{k + 1} with w = {w_k:.6g} keeps every active inequality (line 15)',
                solve_time=time.perf_counter() - start, **common)
    return FeasibilityResult(feasible=False, witness=None, weights=None, conflict=(),
                             reason='feasible solution not found: no single K_l works (line 17)',
                             solve_time=time.perf_counter() - start, **common)
