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

The candidates are taken in three rounds, each for the problems the one before left open, so
that a crowd pays for the many-row vertices only where the optimum is one (:func:`solve_batch`;
:func:`enumerate_batch` takes every candidate at once, the reference a test compares with):

1. the unconstrained minimiser ``u0``: where it keeps every row it is the optimum;
2. the minimiser on the line of each row ``u0`` breaks: its multiplier is positive, so where
   it keeps every row it satisfies the KKT conditions and is the optimum (strictly convex:
   the only one); ``K`` candidates, ``K^2`` checks;
3. the rest: the vertices (two rows) one of whose rows ``u0`` breaks, the feasible one of
   least cost (:func:`_vertices`); ``K`` per broken row.

Each round runs on problems grouped by their number of real rows (the padding rows moved to
the end and cut to the group's largest count): one vehicle pressed by twenty neighbours
does not make every other vehicle's problem twenty rows long.
"""
import numpy as np

#: feasibility tolerance, relative to ``1 + |h|``
TOL = 1e-9


def enumerate_batch(H, f, G, h):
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


def _inverse(H):
    """``H^-1`` of ``(N, m, m)`` positive definite matrices, ``m`` 1 or 2."""
    m = H.shape[1]
    if m == 1:
        return 1.0 / H
    if m != 2:
        raise ValueError(f'solve_batch takes one or two variables per problem, got {m}')
    det = H[:, 0, 0] * H[:, 1, 1] - H[:, 0, 1] * H[:, 1, 0]
    Hinv = np.empty_like(H)
    Hinv[:, 0, 0], Hinv[:, 1, 1] = H[:, 1, 1] / det, H[:, 0, 0] / det
    Hinv[:, 0, 1], Hinv[:, 1, 0] = -H[:, 0, 1] / det, -H[:, 1, 0] / det
    return Hinv


def _costs(U, H, f):
    """The cost ``1/2 u' H u + f' u`` of each candidate ``U (N, C, m)``: a batched matrix
    product, then the dot products over the short last axis by einsum (there the fast
    one; ``np.sum`` along it is half as fast)."""
    return np.einsum('ncm,ncm->nc', 0.5 * np.matmul(U, H) + f[:, None, :], U)


def _keeps(G, h, U):
    """Whether each candidate ``U (N, C, m)`` keeps every row ``G (N, K, m) u <= h``: one
    batched matrix product (numpy's einsum is ten times slower on these shapes), rows along
    the middle axis (numpy reduces a short last axis five times slower than a middle one)."""
    slack = np.matmul(G, U.transpose(0, 2, 1))                       # (N, K, C)
    slack -= h[:, :, None]
    return np.all(slack <= (TOL * (1.0 + np.abs(h)))[:, :, None], axis=1)


def _grouped(real):
    """Problems grouped by their count of real rows, as ``[(problems, K)]``: counts rounded
    up to a power of two, so that there are few groups."""
    count = real.sum(axis=1)
    width = np.where(count > 0, 2 ** np.ceil(np.log2(np.maximum(count, 1))), 0).astype(int)
    return [(np.flatnonzero(width == w), int(w)) for w in np.unique(width)]


def solve_batch(H, f, G, h):
    """Solve ``N`` problems: ``H (N, m, m)`` positive definite, ``f (N, m)``, ``G (N, K, m)``,
    ``h (N, K)``; returns ``(u (N, m), found (N,))``: the answers of
    :func:`enumerate_batch`, in rounds (module docstring)."""
    H, f, G, h = (np.asarray(a, dtype=float) for a in (H, f, G, h))
    N, K, m = G.shape
    Hinv = _inverse(H)
    u0 = -np.einsum('nij,nj->ni', Hinv, f)
    u = u0.copy()
    found = np.zeros(N, dtype=bool)
    if not K:
        return u, np.ones(N, dtype=bool)
    # real rows first in each problem; a padding row (all zero) holds anywhere if 0 <= h
    # and nowhere otherwise
    real = G[:, :, 0] != 0.0                  # (a column at a time: m is one or two)
    for q in range(1, m):
        real |= G[:, :, q] != 0.0
    possible = np.all(real | (h >= -TOL * (1.0 + np.abs(h))), axis=1)
    order = np.argsort(~real, axis=1, kind='stable')
    G = np.take_along_axis(G, order[:, :, None], axis=1)
    h = np.take_along_axis(h, order, axis=1)
    real = np.take_along_axis(real, order, axis=1) & possible[:, None]
    for idx, w in _grouped(real):
        idx = idx[possible[idx]]
        if not idx.size:
            continue
        if not w:                                  # no real row: the minimiser
            found[idx] = True
            continue
        g, hh, hi, z = G[idx, :w], h[idx, :w], Hinv[idx], u0[idx]
        # 1: the unconstrained minimiser
        ok = _keeps(g, hh, z[:, None, :])[:, 0]
        found[idx[ok]] = True
        rest = np.flatnonzero(~ok)
        if not rest.size:
            continue
        g, hh, hi, z = g[rest], hh[rest], hi[rest], z[rest]
        # 2: the minimiser on the line of each row u0 breaks
        Ha = np.matmul(g, hi.transpose(0, 2, 1))
        aHa = np.einsum('nki,nki->nk', g, Ha)
        step = (np.einsum('nki,ni->nk', g, z) - hh) / np.where(aHa > 1e-14, aHa, 1.0)
        P = z[:, None, :] - Ha * step[:, :, None]
        cand = (aHa > 1e-14) & (step > 0.0) & _keeps(g, hh, P)
        hit = cand.any(axis=1)
        if hit.any():
            rows = np.flatnonzero(hit)
            target = idx[rest[rows]]
            Pr = P[rows]
            cost = _costs(Pr, H[target], f[target])
            best = np.argmin(np.where(cand[rows], cost, np.inf), axis=1)
            u[target] = Pr[np.arange(rows.size), best]
            found[target] = True
        # 3: the vertices, for the problems still open
        left = np.flatnonzero(~hit)
        if left.size and m == 2:
            target = idx[rest[left]]
            u[target], found[target] = _vertices(H[target], f[target], g[left], hh[left],
                                                 step[left] > 0.0)
    return u, found


def _vertices(H, f, G, h, broken):
    """Round 3 (module docstring) for two variables: the feasible vertex of least cost, over
    the vertices of a row ``u0`` breaks (``broken (N, K)``) and any other row. At the optimum
    ``sum_k lambda_k (a_k u0 - h_k) = |sum_k lambda_k a_k|^2_{H^-1} > 0``, so one of its two
    rows is broken at ``u0``: the other vertices need no look. Each problem's broken rows are
    taken first, padded to the most any problem has, so that every candidate of every
    problem is formed and checked against its problem's rows in one product (ties go to the
    first broken row, then the first other row)."""
    N, K, _ = G.shape
    u = np.zeros((N, 2))
    count = broken.sum(axis=1)
    B = int(count.max()) if N else 0
    if not B:
        return u, np.zeros(N, dtype=bool)
    first = np.argsort(~broken, axis=1, kind='stable')[:, :B]        # (N, B)
    a1 = np.take_along_axis(G, first[:, :, None], axis=1)[:, :, None, :]   # (N, B, 1, 2)
    h1 = np.take_along_axis(h, first, axis=1)[:, :, None]
    a2, h2 = G[:, None, :, :], h[:, None, :]                                # (N, 1, K, 2)
    det = a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]                 # (N, B, K)
    scale = np.hypot(a1[..., 0], a1[..., 1]) * np.hypot(a2[..., 0], a2[..., 1])
    ok = ((np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)) & (scale > 0)
          & (np.arange(B)[None, :] < count[:, None])[:, :, None]
          & (first[:, :, None] != np.arange(K)[None, None, :]))
    d = np.where(ok, det, 1.0)
    v = np.stack([(h1 * a2[..., 1] - h2 * a1[..., 1]) / d,
                  (a1[..., 0] * h2 - a2[..., 0] * h1) / d], axis=-1)        # (N, B, K, 2)
    v = v.reshape(N, B * K, 2)
    ok = ok.reshape(N, B * K) & _keeps(G, h, v)
    cost = np.where(ok, _costs(v, H, f), np.inf)
    best = np.argmin(cost, axis=1)
    rows = np.arange(N)
    found = np.isfinite(cost[rows, best])
    u[found] = v[rows, best][found]
    return u, found
