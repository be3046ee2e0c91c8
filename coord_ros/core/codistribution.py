"""Kinematic codistributions: the annihilator of a vehicle's input vector fields.

A control-affine vehicle ``p' = f0(p) + F(p) u`` (paper eq. (1)) is equivalently described by
the affine codistribution ``Omega_K(p) p' = T_K(p)`` (paper eqs. (7)-(8)): the rows of
``Omega_K`` span the annihilator ``Delta^perp`` of ``span F`` (``Omega_K F = 0``) and
``T_K = Omega_K f0`` comes from the drift.
"""
import numpy as np

#: Relative tolerance on singular values when deciding the rank of ``F``.
RANK_RTOL = 1e-10


def annihilator(F, rtol=RANK_RTOL):
    """Orthonormal rows ``Omega`` with ``Omega @ F = 0`` spanning the annihilator of ``span F``.

    Args:
        F: input matrix, shape ``(n, m)``.
        rtol: singular values below ``rtol * max(1, sigma_max)`` count as zero.

    Returns:
        ``Omega`` of shape ``(n - rank F, n)``.
    """
    F = np.atleast_2d(np.asarray(F, dtype=float))
    n = F.shape[0]
    if F.shape[1] == 0:
        return np.eye(n)
    u, sigma, _ = np.linalg.svd(F, full_matrices=True)
    rank = int(np.sum(sigma > rtol * max(1.0, sigma[0] if sigma.size else 0.0)))
    return u[:, rank:].T.copy()


def affine_codistribution(f0, F, rtol=RANK_RTOL):
    """``(Omega_K, T_K)`` of ``p' = f0 + F u``: ``Omega_K F = 0`` and ``T_K = Omega_K f0``."""
    omega = annihilator(F, rtol)
    return omega, omega @ np.asarray(f0, dtype=float)
