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


def solve_equalities(A, b, rtol=RANK_RTOL, consistency_tol=CONSISTENCY_TOL):
    """Decompose ``A x = b`` with one SVD (shapes: ``A (m, n)``, ``b (m,)``)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2:
        raise ValueError(f'A must be a matrix, got shape {A.shape}')
    b = np.asarray(b, dtype=float).reshape(-1)
    m, n = A.shape
    if m == 0:
        return EqualitySolution(0, True, 0.0, np.zeros(n), np.eye(n))
    u, sigma, vt = np.linalg.svd(A, full_matrices=True)
    tol = rtol * max(1.0, sigma[0] if sigma.size else 0.0)
    r = int(np.sum(sigma > tol))
    x = vt[:r].T @ ((u[:, :r].T @ b) / sigma[:r])
    residual = float(np.linalg.norm(A @ x - b))
    consistent = residual <= consistency_tol * (1.0 + float(np.linalg.norm(b)))
    return EqualitySolution(r, consistent, residual, x, vt[r:].T.copy())


def null_space(A, rtol=RANK_RTOL):
    """Orthonormal basis of ``Null(A)``, shape ``(n, kappa)``."""
    A = np.asarray(A, dtype=float)
    return solve_equalities(A, np.zeros(A.shape[0]), rtol).basis
