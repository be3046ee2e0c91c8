"""The verdict on a mixed system (Theorems 1-3) and the structural facts that explain it: the
result type both deciders return (:func:`coord_ros.core.feasibility.check`, exact, and the
paper's :func:`coord_ros.core.algorithm1.algorithm1`)."""
from dataclasses import dataclass, field

import numpy as np

#: Active rows whose gradient along every admissible direction is below this are uncontrollable.
CONTROL_TOL = 1e-9


@dataclass(frozen=True)
class FeasibilityResult:
    """The verdict on a mixed system, with everything that explains it.

    Attributes:
        feasible: whether an admissible motion exists.
        method: ``'exact'`` or ``'algorithm1'``.
        variables: names of the entries of the motion ``x``.
        rank: rank of the equality rows; ``n_equations`` their number.
        equalities_consistent: whether the equality rows alone have a solution.
        particular_solution: ``Kbar`` (minimum norm).
        null_space: orthonormal basis, shape ``(n, kappa)``.
        active: names of the active inequality rows.
        margin: LP margin ``s*`` (``> 0``: strictly feasible; ``nan`` when not computed).
        witness: a feasible motion (least norm) or ``None``.
        weights: ``w`` of the witness in the null-space basis, or ``None``.
        conflict: names of an irreducible conflicting set of rows (empty when feasible).
        singularities: sentences naming singular configurations hit (rank drop, zero distance,
            an active row no admissible motion can change).
        reason: one-line explanation.
        solve_time: seconds spent.
        limits: whether the vehicles' input limits were part of the system (``coord check``'s
            default) or not (the paper's test, ``--no-limits``).
        feasible_without_limits: when infeasible within the limits, whether the paper's test
            (no limits) finds a motion; ``None`` when not asked.
    """

    feasible: bool
    method: str
    variables: tuple
    rank: int
    n_equations: int
    equalities_consistent: bool
    particular_solution: np.ndarray
    null_space: np.ndarray
    active: tuple
    margin: float
    witness: object
    weights: object
    conflict: tuple
    singularities: tuple
    reason: str
    solve_time: float = 0.0
    details: dict = field(default_factory=dict)
    limits: bool = False
    feasible_without_limits: object = None

    def to_dict(self, null_space=True):
        """JSON-ready dict (lists, not arrays); without ``null_space`` the basis is left out
        (``null_space_dimension`` is always there)."""
        basis = np.asarray(self.null_space)
        return {
            'feasible': bool(self.feasible),
            'method': self.method,
            'variables': list(self.variables),
            'rank': int(self.rank),
            'n_equations': int(self.n_equations),
            'equalities_consistent': bool(self.equalities_consistent),
            'particular_solution': _list(self.particular_solution),
            'null_space': ([_list(col) for col in basis.T] if null_space else None),
            'null_space_dimension': int(basis.shape[1]) if basis.ndim == 2 else 0,
            'active': list(self.active),
            'margin': None if not np.isfinite(self.margin) else float(self.margin),
            'witness': None if self.witness is None else _list(self.witness),
            'conflict': list(self.conflict),
            'singularities': list(self.singularities),
            'reason': self.reason,
            'limits': bool(self.limits),
            'feasible_without_limits': self.feasible_without_limits,
        }


def _list(a):
    return [float(v) for v in np.asarray(a, dtype=float).ravel()]


def _dependent_rows(A, names, rank):
    """Names of the rows whose removal keeps the rank (the rows in a linear dependency)."""
    out = []
    for k in range(A.shape[0]):
        if np.linalg.matrix_rank(np.delete(A, k, axis=0), tol=None) == rank:
            out.append(names[k])
    return out


def structural_singularities(system, eq):
    """Rank drops and active rows that no admissible motion can change. Input-limit rows
    are not active-set rows (they are in the system whether or not they bind) and have no
    constraint geometry: they are left out here (a limit that forbids the motion is named in
    the conflict instead)."""
    out = list(system.singularities)
    limits = set(system.limit_names)
    if eq.rank < system.A.shape[0]:
        dep = _dependent_rows(system.A, system.eq_names, eq.rank)
        out.append(f'rank drop: the {system.A.shape[0]} equality rows have rank {eq.rank} '
                   f'(dependent: {", ".join(dep)})')
    rows = [k for k, name in enumerate(system.ineq_names) if name not in limits]
    if rows and eq.consistent:
        gk = system.G[rows] @ eq.basis
        for q, k in enumerate(rows):
            name = system.ineq_names[k]
            if np.linalg.norm(gk[q]) <= CONTROL_TOL * max(1.0, np.linalg.norm(system.G[k])):
                out.append(f'{name}: no admissible motion changes this row '
                           f'(its gradient is orthogonal to every kinematically feasible '
                           f'direction, e.g. <a_ij, b_j> = 0)')
    return tuple(out)
