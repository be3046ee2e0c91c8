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
does not make every other vehicle's problem twenty rows long. Before the rounds, a problem
given the rows that were active at its last step (``warm``) is checked there first, by the
KKT conditions (:func:`_warm`): in a crowd most answers keep their rows from one step to the
next, and those problems skip the rounds.
"""
import numpy as np

#: feasibility tolerance, relative to ``1 + |h|``
TOL = 1e-9


def enumerate_batch(H, f, G, h):
    """Solve ``N`` problems: ``H (N, m, m)`` positive definite, ``f (N, m)``, ``G (N, K, m)``,
    ``h (N, K)``; returns ``(u (N, m), found (N,))``."""
    H, f, G, h = (np.asarray(a, dtype=float) for a in (H, f, G, h))
    N, K, m = G.shape
    Hinv = _inverse(H)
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
            vertex, ok, _ = _vertex(G[:, k1], h[:, k1], G[:, k2], h[:, k2])   # (N, P, 2)
            parts.append(vertex)
            valid.append(ok)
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


def _vertex(a1, h1, a2, h2):
    """Where the rows ``a1 u = h1`` and ``a2 u = h2`` of two variables meet, over any
    leading axes: ``(v (..., 2), ok, det)``, ``ok`` where they do (neither row zero, not
    parallel), ``det`` their determinant (1 where not ``ok``). Every round that forms a
    vertex forms it here, so the same two rows give the same point in each."""
    det = a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]
    scale = np.hypot(a1[..., 0], a1[..., 1]) * np.hypot(a2[..., 0], a2[..., 1])
    ok = (np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)) & (scale > 0)
    d = np.where(ok, det, 1.0)
    v = np.stack([(h1 * a2[..., 1] - h2 * a1[..., 1]) / d,
                  (a1[..., 0] * h2 - a2[..., 0] * h1) / d], axis=-1)
    return v, ok, d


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


def solve_batch(H, f, G, h, warm=None, active=False):
    """Solve ``N`` problems: ``H (N, m, m)`` positive definite, ``f (N, m)``, ``G (N, K, m)``,
    ``h (N, K)``; returns ``(u (N, m), found (N,))``: the answers of
    :func:`enumerate_batch`, in rounds (module docstring). ``warm (N, 2)``: the rows (indices
    into ``G``, -1 for none) a problem's answer had active at the last step, tried first
    (:func:`_warm`): where they still give the optimum the rounds are skipped. ``active``:
    also return ``(N, 2)`` the rows that define each answer (for the next step's ``warm``;
    the first the vertex round's broken row)."""
    H, f, G, h = (np.asarray(a, dtype=float) for a in (H, f, G, h))
    N, K, m = G.shape
    Hinv = _inverse(H)
    u0 = -np.einsum('nij,nj->ni', Hinv, f)
    u = u0.copy()
    found = np.zeros(N, dtype=bool)
    act = np.full((N, 2), -1, dtype=np.int64)
    if not K:
        return (u, np.ones(N, dtype=bool)) + ((act,) if active else ())
    # real rows first in each problem; a padding row (all zero) holds anywhere if 0 <= h
    # and nowhere otherwise
    real = G[:, :, 0] != 0.0                  # (a column at a time: m is one or two)
    for q in range(1, m):
        real |= G[:, :, q] != 0.0
    possible = np.all(real | (h >= -TOL * (1.0 + np.abs(h))), axis=1)
    if warm is not None:
        warm = np.asarray(warm, dtype=np.int64)
        done = _warm(H, f, G, h, Hinv, u0, warm, possible, u)
        found |= done
        act[done] = warm[done]
        possible &= ~done
    # the rounds, on the problems still open (in index space ``todo``)
    todo = np.flatnonzero(possible)
    G, h, real = G[todo], h[todo], real[todo]
    order = np.argsort(~real, axis=1, kind='stable')
    G = np.take_along_axis(G, order[:, :, None], axis=1)
    h = np.take_along_axis(h, order, axis=1)
    real = np.take_along_axis(real, order, axis=1)
    for idx, w in _grouped(real):
        if not w:                                  # no real row: the minimiser
            found[todo[idx]] = True
            continue
        g, hh, hi, z = G[idx, :w], h[idx, :w], Hinv[todo[idx]], u0[todo[idx]]
        # 1: the unconstrained minimiser
        ok = _keeps(g, hh, z[:, None, :])[:, 0]
        found[todo[idx[ok]]] = True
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
            local = idx[rest[rows]]
            target = todo[local]
            Pr = P[rows]
            cost = _costs(Pr, H[target], f[target])
            best = np.argmin(np.where(cand[rows], cost, np.inf), axis=1)
            u[target] = Pr[np.arange(rows.size), best]
            found[target] = True
            act[target, 0] = order[local, best]
        # 3: the vertices, for the problems still open
        left = np.flatnonzero(~hit)
        if left.size and m == 2:
            local = idx[rest[left]]
            target = todo[local]
            u[target], found[target], pair = _vertices(H[target], f[target], g[left],
                                                       hh[left], step[left] > 0.0)
            act[target] = np.where(pair >= 0, np.take_along_axis(
                order[local], np.maximum(pair, 0), axis=1), -1)
    return (u, found) + ((act,) if active else ())


def _warm(H, f, G, h, Hinv, u0, warm, possible, u):
    """Which problems the rows ``warm (N, 2)`` solve (filling ``u`` for those): the point
    where the two rows meet, with both multipliers ``lambda = -A^-T (H v + f)`` at least 0,
    or the minimiser on one row's line with a positive step (its multiplier), keeping every
    row: the KKT conditions, so the optimum (strictly convex: the only one). The point is
    formed as the rounds form it from the same rows (:func:`_vertex`), so a warm answer is
    the one the rounds give."""
    N, K, m = G.shape
    out = np.zeros(N, dtype=bool)
    one = possible & (warm[:, 0] >= 0) & (warm[:, 1] < 0)
    two = possible & (warm[:, 0] >= 0) & (warm[:, 1] >= 0) & (m == 2)
    for sel, pick in ((one, 1), (two, 2)):
        s = np.flatnonzero(sel)
        if not s.size:
            continue
        a1, h1 = G[s, warm[s, 0]], h[s, warm[s, 0]]
        if pick == 1:
            Ha = np.einsum('nij,nj->ni', Hinv[s], a1)
            aHa = np.einsum('ni,ni->n', a1, Ha)
            step = (np.einsum('ni,ni->n', a1, u0[s]) - h1) / np.where(aHa > 1e-14, aHa, 1.0)
            v = u0[s] - Ha * step[:, None]
            ok = (aHa > 1e-14) & (step > 0.0)
        else:
            a2 = G[s, warm[s, 1]]
            v, ok, d = _vertex(a1, h1, a2, h[s, warm[s, 1]])
            r = -(np.einsum('nij,nj->ni', H[s], v) + f[s])
            lam1 = (a2[:, 1] * r[:, 0] - a2[:, 0] * r[:, 1]) / d
            lam2 = (a1[:, 0] * r[:, 1] - a1[:, 1] * r[:, 0]) / d
            ok &= (lam1 >= 0.0) & (lam2 >= 0.0)
        ok &= _keeps(G[s], h[s], v[:, None, :])[:, 0]
        u[s[ok]] = v[ok]
        out[s[ok]] = True
    return out


def _vertices(H, f, G, h, broken):
    """Round 3 (module docstring) for two variables: the feasible vertex of least cost, over
    the vertices of a row ``u0`` breaks (``broken (N, K)``) and any other row. At the optimum
    ``sum_k lambda_k (a_k u0 - h_k) = |sum_k lambda_k a_k|^2_{H^-1} > 0``, so one of its two
    rows is broken at ``u0``: the other vertices need no look. Each problem's broken rows are
    taken first, padded to the most any problem has, so that every candidate of every
    problem is formed and checked against its problem's rows in one product (ties go to the
    first broken row, then the first other row). Returns ``(u, found, pair)``, ``pair
    (N, 2)`` the answer's broken row and its other row (-1 where none was found)."""
    N, K, _ = G.shape
    u = np.zeros((N, 2))
    pair = np.full((N, 2), -1, dtype=np.int64)
    count = broken.sum(axis=1)
    B = int(count.max()) if N else 0
    if not B:
        return u, np.zeros(N, dtype=bool), pair
    first = np.argsort(~broken, axis=1, kind='stable')[:, :B]        # (N, B)
    a1 = np.take_along_axis(G, first[:, :, None], axis=1)[:, :, None, :]   # (N, B, 1, 2)
    h1 = np.take_along_axis(h, first, axis=1)[:, :, None]
    a2, h2 = G[:, None, :, :], h[:, None, :]                                # (N, 1, K, 2)
    v, ok, _ = _vertex(a1, h1, a2, h2)                                     # (N, B, K, 2)
    ok &= ((np.arange(B)[None, :] < count[:, None])[:, :, None]
           & (first[:, :, None] != np.arange(K)[None, None, :]))
    v = v.reshape(N, B * K, 2)
    ok = ok.reshape(N, B * K) & _keeps(G, h, v)
    cost = np.where(ok, _costs(v, H, f), np.inf)
    best = np.argmin(cost, axis=1)
    rows = np.arange(N)
    found = np.isfinite(cost[rows, best])
    u[found] = v[rows, best][found]
    pair[found, 0] = first[rows, best // K][found]
    pair[found, 1] = (best % K)[found]
    return u, found, pair
