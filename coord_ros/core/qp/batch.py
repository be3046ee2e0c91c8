"""Many tiny QPs at once, exactly: ``min 1/2 u' H u + f' u  s.t.  G u <= h`` for ``N``
problems of one or two variables each (a vehicle's own inputs in the distributed filter,
:mod:`coord_ros.core.distributed`), in bulk numpy.

With ``m <= 2`` variables the optimum is the minimiser on the affine set of at most ``m``
active rows: the unconstrained minimiser, the minimiser on one row's line, or the point two
rows meet. Every such candidate is formed for every problem at once; the answer is the feasible
candidate of least cost (the optimum is one of them, and any feasible point costs at least as
much). ``K`` rows give ``1 + K + K(K-1)/2`` candidates, each checked against all ``K`` rows:
with ``K = 12`` and ``N = 1000``, about a million multiply-adds, a few microseconds a problem.
Rows that are all zero pad problems to one ``K``; a problem with no feasible candidate is
reported (``found`` False) for the caller to relax.
"""
import numpy as np

#: feasibility tolerance, relative to ``1 + |h|``
TOL = 1e-9


def solve_batch(H, f, G, h):
    """Solve ``N`` problems: ``H (N, m, m)`` positive definite, ``f (N, m)``, ``G (N, K, m)``,
    ``h (N, K)``; returns ``(u (N, m), found (N,))``."""
    H, f, G, h = (np.asarray(a, dtype=float) for a in (H, f, G, h))
    N, K, m = G.shape
    if m == 1:
        hinv = 1.0 / H[:, 0, 0]
        Hinv = hinv[:, None, None]
    elif m == 2:
        det = H[:, 0, 0] * H[:, 1, 1] - H[:, 0, 1] * H[:, 1, 0]
        Hinv = np.empty_like(H)
        Hinv[:, 0, 0], Hinv[:, 1, 1] = H[:, 1, 1] / det, H[:, 0, 0] / det
        Hinv[:, 0, 1], Hinv[:, 1, 0] = -H[:, 0, 1] / det, -H[:, 1, 0] / det
    else:
        raise ValueError(f'solve_batch takes one or two variables per problem, got {m}')
    u0 = -np.einsum('nij,nj->ni', Hinv, f)
    parts, valid = [u0[:, None, :]], [np.ones((N, 1), dtype=bool)]
    if K:
        Ha = np.einsum('nij,nkj->nki', Hinv, G)                  # H^-1 a_k
        aHa = np.einsum('nki,nki->nk', G, Ha)
        ok = aHa > 1e-14
        step = (np.einsum('nki,ni->nk', G, u0) - h) / np.where(ok, aHa, 1.0)
        parts.append(u0[:, None, :] - Ha * step[:, :, None])
        valid.append(ok)
        if m == 2 and K > 1:
            k1, k2 = np.triu_indices(K, 1)
            a1, a2 = G[:, k1], G[:, k2]                              # (N, P, 2)
            det = a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]
            scale = np.hypot(a1[..., 0], a1[..., 1]) * np.hypot(a2[..., 0], a2[..., 1])
            ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)
            d = np.where(ok, det, 1.0)
            h1, h2 = h[:, k1], h[:, k2]
            vertex = np.stack([(h1 * a2[..., 1] - h2 * a1[..., 1]) / d,
                               (a1[..., 0] * h2 - a2[..., 0] * h1) / d], axis=-1)
            parts.append(vertex)
            valid.append(ok & (scale > 0))
    U = np.concatenate(parts, axis=1)                                 # (N, C, m)
    ok = np.concatenate(valid, axis=1)
    if K:
        slack = np.einsum('nkm,ncm->nck', G, U) - h[:, None, :]
        ok &= np.all(slack <= TOL * (1.0 + np.abs(h))[:, None, :], axis=2)
    cost = 0.5 * np.einsum('ncm,nmj,ncj->nc', U, H, U) + np.einsum('ncm,nm->nc', U, f)
    cost = np.where(ok, cost, np.inf)
    best = np.argmin(cost, axis=1)
    found = np.isfinite(cost[np.arange(N), best])
    return U[np.arange(N), best], found
