"""The equality part of Theorems 1-2: ``[Omega_K; Omega_E] P' = [T_K; T_E]``.

Gives the minimum-norm particular solution ``Kbar`` and an orthonormal basis
``K_1 .. K_kappa`` of ``Null([Omega_K; Omega_E])`` so that every solution is
``P' = Kbar + sum_l w_l K_l`` (Algorithm 1, lines 4-9).
"""
from dataclasses import dataclass

import numpy as np

#: Singular values below ``RANK_RTOL * max(1, sigma_max)`` count as zero.
RANK_RTOL = 1e-9
#: The system counts as consistent when ``|A Kbar - b| <= CONSISTENCY_TOL * (1 + |b|)``.
CONSISTENCY_TOL = 1e-8


@dataclass(frozen=True)
class EqualitySolution:
    """Solution set of ``A x = b``.

    Attributes:
        rank: numerical rank of ``A`` (tolerance ``RANK_RTOL`` relative to ``sigma_max``).
        consistent: whether ``b`` lies in the range of ``A`` (within ``CONSISTENCY_TOL``).
        residual: ``|A Kbar - b|``.
        particular: ``Kbar``, the minimum-norm least-squares solution, shape ``(n,)``.
        basis: orthonormal null-space basis, shape ``(n, kappa)``.
    """

    rank: int
    consistent: bool
    residual: float
    particular: np.ndarray
    basis: np.ndarray

    @property
    def kappa(self):
        return self.basis.shape[1]


#: Up to this many variables the rows are decomposed with one SVD; above, block by block
#: (:func:`_blocks`): a fleet's kinematic rows are one small block per vehicle, and one SVD
#: of thousands of columns costs tens of seconds where the blocks take milliseconds.
ONE_SVD_MAX = 48


def solve_equalities(A, b, rtol=RANK_RTOL, consistency_tol=CONSISTENCY_TOL, blocks=None):
    """Decompose ``A x = b`` by SVD (shapes: ``A (m, n)``, ``b (m,)``). ``blocks``: split
    ``A`` into the blocks of variables its rows couple (True), one SVD (False), or by size
    (None, :data:`ONE_SVD_MAX`); both give the same rank, ``Kbar`` and null space (its
    basis up to a rotation)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2:
        raise ValueError(f'A must be a matrix, got shape {A.shape}')
    b = np.asarray(b, dtype=float).reshape(-1)
    m, n = A.shape
    if m == 0:
        return EqualitySolution(0, True, 0.0, np.zeros(n), np.eye(n))
    if blocks or (blocks is None and n > ONE_SVD_MAX):
        r, x, basis = _by_blocks(A, b, rtol)
    else:
        u, sigma, vt = np.linalg.svd(A, full_matrices=True)
        tol = rtol * max(1.0, sigma[0] if sigma.size else 0.0)
        r = int(np.sum(sigma > tol))
        x = vt[:r].T @ ((u[:, :r].T @ b) / sigma[:r])
        basis = vt[r:].T.copy()
    residual = float(np.linalg.norm(A @ x - b))
    consistent = residual <= consistency_tol * (1.0 + float(np.linalg.norm(b)))
    return EqualitySolution(r, consistent, residual, x, basis)


def block_labels(A):
    """Each row's and each column's block of ``A`` (dense), as two label arrays: the
    connected components of the bipartite graph of its rows and columns, an entry joining
    its row and column (a row or column with no entry is a block of its own)."""
    i, j = np.nonzero(A)
    return entry_labels(A.shape, i, j)


def entry_labels(shape, i, j):
    """:func:`block_labels` of an ``(m, n)`` matrix whose entries are at rows ``i``,
    columns ``j`` (a sparse matrix's, no dense pass)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    m, n = shape
    graph = coo_matrix((np.ones(i.size), (i, m + j)), shape=(m + n, m + n))
    _, label = connected_components(graph, directed=False)
    return label[:m], label[m:]


def _blocks(A):
    """The blocks of ``A``: connected components of the bipartite graph of its rows and
    columns (an entry joins its row and column), as ``[(rows, cols)]`` in order of their
    first column (a column no row touches is a block of its own, with no rows)."""
    m, n = A.shape
    row_label, col_label = block_labels(A)
    order = np.argsort(col_label, kind='stable')
    starts = np.flatnonzero(np.r_[True, np.diff(col_label[order]) != 0])
    col_groups = np.split(order, starts[1:])
    by_row = np.argsort(row_label, kind='stable')
    cut = np.flatnonzero(np.r_[True, np.diff(row_label[by_row]) != 0])
    rows_of = dict(zip(row_label[by_row][cut].tolist(), np.split(by_row, cut[1:])))
    empty = np.zeros(0, dtype=int)
    out = [(rows_of.pop(int(col_label[c[0]]), empty), c) for c in col_groups]
    # a row with no entry (0 = b_k) is a block with no columns
    out += [(r, empty) for r in rows_of.values()]
    return sorted(out, key=lambda rc: rc[1][0] if rc[1].size else n)


def _by_blocks(A, b, rtol):
    """Rank, minimum-norm ``Kbar`` and null-space basis of ``A`` from one SVD per block
    (blocks of one shape in one stacked call). The singular values of ``A`` are those of its
    blocks, so the rank tolerance is the same as one SVD's."""
    m, n = A.shape
    shapes = {}
    for rows, cols in _blocks(A):
        shapes.setdefault((rows.size, cols.size), []).append((rows, cols))
    stacks = []
    sigma_max = 0.0
    for (r, c), members in shapes.items():
        R = np.array([rc[0] for rc in members], dtype=int).reshape(len(members), r)
        C = np.array([rc[1] for rc in members], dtype=int).reshape(len(members), c)
        if r and c:
            u, s, vt = np.linalg.svd(A[R[:, :, None], C[:, None, :]], full_matrices=True)
            sigma_max = max(sigma_max, float(s.max()) if s.size else 0.0)
        else:
            u = s = vt = None
        stacks.append((R, C, u, s, vt))
    tol = rtol * max(1.0, sigma_max)
    x = np.zeros(n)
    rank = 0
    columns = []                                   # (first column, C row, vt rows)
    for R, C, u, s, vt in stacks:
        k, c = C.shape
        if vt is None:                             # free columns, or rows with no entry
            if c:
                eye = np.eye(c)
                columns.extend((C[q, 0], C[q], eye) for q in range(k))
            continue
        keep = s > tol                             # (k, min(r, c))
        rank += int(keep.sum())
        coef = np.where(keep, np.einsum('kri,kr->ki', u[:, :, :s.shape[1]], b[R])
                        / np.where(keep, s, 1.0), 0.0)
        x[C] = np.einsum('kic,ki->kc', vt[:, :s.shape[1], :], coef)
        null = np.ones((k, c), dtype=bool)
        null[:, :s.shape[1]] = ~keep
        for q in range(k):
            columns.append((C[q, 0], C[q], vt[q][null[q]].T))
    columns.sort(key=lambda item: item[0])
    kappa = sum(v.shape[1] for _, _, v in columns)
    basis = np.zeros((n, kappa))
    at = 0
    for _, cols, v in columns:
        basis[cols, at:at + v.shape[1]] = v
        at += v.shape[1]
    return rank, x, basis


def null_space(A, rtol=RANK_RTOL):
    """Orthonormal basis of ``Null(A)``, shape ``(n, kappa)``."""
    A = np.asarray(A, dtype=float)
    return solve_equalities(A, np.zeros(A.shape[0]), rtol).basis
