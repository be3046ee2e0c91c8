"""Deciding Theorems 1-3 exactly, and saying why when the answer is no.

Given a :class:`~coord_ros.core.system.MixedSystem` ``A x = b, G x <= h`` (active rows only):

1. the equality rows are solved by :func:`~coord_ros.core.null_space.solve_equalities`:
   consistency, rank, ``Kbar`` and the null-space basis ``K`` (Algorithm 1, lines 4-9);
2. feasibility of ``G (Kbar + K w) <= h`` over **all** of ``w`` is one LP (HiGHS):
   maximise ``s`` subject to ``G K w + s 1 <= h - G Kbar``, ``s <= 1``. The system is feasible
   iff ``s* >= -FEAS_TOL``; ``s*`` is reported as ``margin`` (how strictly it holds);
3. a witness motion, the feasible ``x`` of least norm, comes from a small QP;
4. when infeasible, a deletion filter over the rows yields an irreducible conflicting subset.

The paper's Algorithm 1 (one ``K_l`` at a time) is in :mod:`coord_ros.core.algorithm1`.
"""
import time

import numpy as np

from coord_ros.core.algorithm1 import algorithm1
from coord_ros.core.null_space import CONSISTENCY_TOL, RANK_RTOL, solve_equalities
from coord_ros.core.qp.backend import BIG, daqp_stacked
from coord_ros.core.verdict import (  # noqa: F401 (the result type, here too)
    CONTROL_TOL, FeasibilityResult, structural_singularities)

#: An LP margin ``s* >= -FEAS_TOL`` counts as feasible.
FEAS_TOL = 1e-9


def inequality_margin(Gk, c):
    """Largest ``s <= 1`` with ``Gk w + s <= c`` for some ``w``; ``-inf`` if the LP fails."""
    m, kappa = Gk.shape
    if m == 0:
        return 1.0, np.zeros(kappa)
    if kappa == 0:
        return float(min(1.0, np.min(c))), np.zeros(0)
    cost = np.zeros(kappa + 1)
    cost[-1] = -1.0
    if m * kappa > SPARSE_PRODUCT:     # a fleet's limit rows: a few entries each, as sparse
        import scipy.sparse as sp
        A_ub = sp.hstack([sp.csr_matrix(Gk), np.ones((m, 1))], format='csr')
    else:
        A_ub = np.hstack([Gk, np.ones((m, 1))])
    bounds = [(None, None)] * kappa + [(None, 1.0)]
    # imported where used (0.4-0.9 s of scipy.optimize that coord sim never needs); every
    # node process imports it at load instead (coord_ros.nodes.base), since importing it
    # inside a follower's first free-running control step stalled that step
    from scipy.optimize import linprog
    res = linprog(cost, A_ub=A_ub, b_ub=c, bounds=bounds, method='highs')
    if res.status == 0:
        return float(res.x[-1]), res.x[:-1]
    if res.status == 3:        # unbounded cannot happen with s <= 1 unless w is free: feasible
        return 1.0, np.zeros(kappa)
    return -np.inf, None


#: Above this many entries ``G K`` is formed as a sparse product: a fleet's input-limit rows
#: touch one vehicle each, its null space is block by block (thousands of columns).
SPARSE_PRODUCT = 200_000


def rows_times(G, K):
    """``G @ K`` (dense), through sparse matrices when both are large and mostly zero."""
    if G.shape[0] * K.shape[1] <= SPARSE_PRODUCT or not K.size:
        return G @ K
    import scipy.sparse as sp
    return (sp.csr_matrix(G) @ sp.csc_matrix(K)).toarray()


def _least_norm_weights(Gk, c, fallback):
    """``min |w|^2  s.t. Gk w <= c`` (the least-norm feasible motion, since Kbar is ⟂ K)."""
    kappa = Gk.shape[1]
    try:
        x, _, _ = daqp_stacked(np.eye(kappa), np.zeros(kappa), Gk, c, np.full(c.shape, -BIG),
                               np.zeros(c.shape, dtype=np.int32))
    except ImportError:
        return fallback
    return fallback if x is None else x


def _rows_feasible(A, b, G, h):
    """Feasibility of a sub-system, used by the deletion filter."""
    eq = solve_equalities(A, b)
    if not eq.consistent:
        return False
    if G.shape[0] == 0:
        return True
    s, _ = inequality_margin(G @ eq.basis, h - G @ eq.particular)
    return s >= -FEAS_TOL


def find_conflict(system):
    """An irreducible set of rows (names) that cannot hold together (deletion filter).

    Removes rows one at a time and keeps a removal whenever what is left is still
    infeasible. What remains is infeasible, and dropping any one of its rows makes it feasible.
    """
    A, b, G, h = system.A, system.b, system.G, system.h
    keep_eq = list(range(A.shape[0]))
    keep_in = list(range(G.shape[0]))
    if _rows_feasible(A, b, G, h):
        return ()
    for k in list(keep_in):
        trial = [r for r in keep_in if r != k]
        if not _rows_feasible(A[keep_eq], b[keep_eq], G[trial], h[trial]):
            keep_in = trial
    for k in list(keep_eq):
        trial = [r for r in keep_eq if r != k]
        if not _rows_feasible(A[trial], b[trial], G[keep_in], h[keep_in]):
            keep_eq = trial
    return (tuple(system.eq_names[r] for r in keep_eq)
            + tuple(system.ineq_names[r] for r in keep_in))


def check_with_limits(limited, plain, method='exact'):
    """Decide the system with the input limits (``limited``); when it has no motion, decide
    the paper's system (``plain``, no limits) too and say whether only the limits forbid it.
    """
    import dataclasses
    result = dataclasses.replace(check(limited, method), limits=True)
    if result.feasible:
        return result
    free = check(plain, method)
    reason = result.reason
    if free.feasible:
        limits = [c for c in result.conflict if c in limited.limit_names]
        reason = (f'infeasible only because of the input limits (without them: feasible); '
                  f'conflicting: {", ".join(result.conflict)}'
                  + (f'; limits involved: {", ".join(limits)}' if limits else ''))
    return dataclasses.replace(result, feasible_without_limits=bool(free.feasible),
                               reason=reason)


def check(system, method='exact'):
    """Decide feasibility of a :class:`~coord_ros.core.system.MixedSystem`.

    Args:
        system: the stacked system at one state.
        method: ``'exact'`` (LP over all of ``w``) or ``'algorithm1'`` (the paper's heuristic).

    Returns:
        A :class:`FeasibilityResult`.
    """
    if method == 'algorithm1':
        return algorithm1(system)
    if method != 'exact':
        raise ValueError(f"method must be 'exact' or 'algorithm1', got {method!r}")
    start = time.perf_counter()
    eq = solve_equalities(system.A, system.b)
    sing = structural_singularities(system, eq)
    common = dict(method='exact', variables=system.variables, rank=eq.rank,
                  n_equations=system.A.shape[0], equalities_consistent=eq.consistent,
                  particular_solution=eq.particular, null_space=eq.basis,
                  active=system.ineq_names[:len(system.ineq_names) - len(system.limit_names)],
                  singularities=sing)
    if not eq.consistent:
        conflict = find_conflict(system)
        return FeasibilityResult(
            feasible=False, margin=-np.inf, witness=None, weights=None, conflict=conflict,
            reason=(f'the equality rows are inconsistent (residual {eq.residual:.3g}, '
                    f'rank {eq.rank}); conflicting: {", ".join(conflict)}'),
            solve_time=time.perf_counter() - start, **common)
    gk = rows_times(system.G, eq.basis)
    c = system.h - system.G @ eq.particular
    margin, w_lp = inequality_margin(gk, c)
    if margin >= -FEAS_TOL:
        w = _least_norm_weights(gk, c, w_lp) if system.G.shape[0] else np.zeros(eq.kappa)
        witness = eq.particular + eq.basis @ w
        n_active = len(system.ineq_names) - len(system.limit_names)
        what = ('no active inequality' if not n_active else
                f'{n_active} active inequalities hold (margin {margin:.3g})')
        if system.limit_names:
            what += f', within {len(system.limit_names)} input limits'
        return FeasibilityResult(
            feasible=True, margin=margin, witness=witness, weights=w, conflict=(),
            reason=f'feasible: rank {eq.rank}, null space of dimension {eq.kappa}, {what}',
            solve_time=time.perf_counter() - start, **common)
    conflict = find_conflict(system)
    return FeasibilityResult(
        feasible=False, margin=margin, witness=None, weights=None, conflict=conflict,
        reason=f'no motion satisfies the active inequalities; conflicting: {", ".join(conflict)}',
        solve_time=time.perf_counter() - start, **common)


__all__ = ['FeasibilityResult', 'check', 'check_with_limits', 'find_conflict', 'FEAS_TOL',
           'RANK_RTOL', 'CONSISTENCY_TOL']
