"""Distances to cones of the plane, many at once: ``min_{lambda >= 0} |A' lambda - p|`` for
``N`` problems whose ``A`` has one or two columns, in bulk numpy. It is the NNLS fit of the
deadlock test's balance (:func:`~coord_ros.core.deadlock.kkt_residual`,
``min_{lambda >= 0} |G_act' lambda + f|``) for a block of one vehicle's inputs, which in the
distributed filter is every block.

``A' lambda`` over ``lambda >= 0`` is the cone ``C`` its rows ``a_k`` generate. Where ``p``
lies in ``C`` it is, by Caratheodory's theorem, a non-negative combination of one row or of
two independent rows: distance 0, found as the pair (or ray) that reproduces it. Otherwise its
projection onto ``C`` lies on a face of ``C``; in the plane a face is ``{0}`` or is generated
by the rows that lie in it, so the projection is that onto one row's ray,
``max(0, a.p) / |a|^2 a``. The distance is therefore the least over three kinds of candidate:
``|p|`` (``lambda = 0``), the distance to each row's ray, and 0 for each pair of rows with
non-negative coefficients solving ``lambda_1 a_1 + lambda_2 a_2 = p`` exactly. A problem of
one column is one of two whose second coordinates are zero.
"""
import numpy as np


def cone_distances(A, p):
    """``A (N, K, c)``, ``p (N, c)`` with ``c`` 1 or 2 (rows that are all zero pad the
    problems to one ``K``): ``min_{lambda >= 0} |A[n]' lambda - p[n]|`` for each ``n``,
    shape ``(N,)``."""
    A, p = np.asarray(A, dtype=float), np.asarray(p, dtype=float)
    N, K, c = A.shape
    if c == 1:
        A = np.concatenate([A, np.zeros((N, K, 1))], axis=2)
        p = np.concatenate([p, np.zeros((N, 1))], axis=1)
    elif c != 2:
        raise ValueError(f'cone_distances takes one or two columns, got {c}')
    best = np.einsum('nk,nk->n', p, p)                             # lambda = 0
    if not K:
        return np.sqrt(best)
    aa = np.einsum('nkc,nkc->nk', A, A)
    ap = np.einsum('nkc,nc->nk', A, p)
    t = np.where(aa > 0.0, np.maximum(ap, 0.0) / np.where(aa > 0.0, aa, 1.0), 0.0)
    off = p[:, None, :] - t[:, :, None] * A                        # to each row's ray
    best = np.minimum(best, np.einsum('nkc,nkc->nk', off, off).min(axis=1))
    if K > 1:
        k1, k2 = np.triu_indices(K, 1)
        a1, a2 = A[:, k1], A[:, k2]                                 # (N, P, 2)
        det = a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]
        ok = np.abs(det) > 1e-12 * np.sqrt(aa[:, k1] * aa[:, k2])
        d = np.where(ok, det, 1.0)
        px, py = p[:, None, 0], p[:, None, 1]
        l1 = (px * a2[..., 1] - py * a2[..., 0]) / d
        l2 = (a1[..., 0] * py - a1[..., 1] * px) / d
        inside = (ok & (l1 >= 0.0) & (l2 >= 0.0)).any(axis=1)
        best = np.where(inside, 0.0, best)
    return np.sqrt(np.maximum(best, 0.0))
