"""Exact decomposition of the motion QP into independent blocks.

The motion QP of :mod:`coord_ros.core.motion` is separable by vehicle except through its rows:
the cost is ``1/2 u' H u + f' u`` with ``H = blkdiag(F_v' F_v) + eps I`` (one block per
vehicle), the bounds are per input, and each row of ``A`` or ``G`` touches only the inputs of
the vehicles it names. Join two input columns when a row or ``H`` couples them: each connected
component (a *block*: the vehicles coupled, directly or through others, by the rows present)
has KKT conditions of its own, so solving every block alone gives the whole QP's solution.
With neighbour pruning (:mod:`coord_ros.core.pruning`) a crowd spread over a plane falls into
many small blocks, and solving them costs about their number instead of the cube of the whole.

How blocks are solved:

* columns on no row whose ``H`` row is diagonal (a vehicle with nobody in reach): the closed
  form ``u = clip(-f / H_kk, lb, ub)``, all of them in one numpy expression;
* every other block: a small QP of its own (the backend ``solver`` picks for its size), hard
  first, then with its inequalities softened, then its equalities too (each block on its own:
  a block that has no admissible motion does not relax the others);
* a row that touches no column (``0 <= h`` or ``0 = b``) is checked on its own.

:func:`split` finds the blocks; :func:`solve_blocks` solves them.
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from coord_ros.core.qp import QP, resolve, solve
from coord_ros.core.qp.backend import BIG, DAQP_EQUALITY, daqp_stacked, finite
from coord_ros.core.qp.solvers import backend

#: Below this many variables the QP is solved whole (the split costs more than it saves).
DECOMPOSE_MIN = 8
#: The order of statuses, best first (the whole motion takes its worst block's).
STATUS_ORDER = ('optimal', 'relaxed', 'degraded', 'failed')
_EMPTY = np.zeros(0, dtype=np.int64)
_EMPTY_F = np.zeros(0)
_NONE = (_EMPTY, _EMPTY, _EMPTY_F)


@dataclass(frozen=True)
class Blocks:
    """The blocks of one QP.

    Attributes:
        n_blocks: number of blocks (every column belongs to one).
        labels: the block of each column, ``(n,)``.
        a_block, g_block: the block of each row of ``A`` / ``G`` (-1: the row touches no
            column).
        free: columns solved in closed form (no row, diagonal ``H``).
    """

    n_blocks: int
    labels: np.ndarray
    a_block: np.ndarray
    g_block: np.ndarray
    free: np.ndarray


def _coo(M):
    """``(rows, cols, values)`` of the nonzero entries (a compiled pattern's stored zeros, e.g.
    the off-diagonal of a diagonal ``F' F``, couple nothing)."""
    if sp.issparse(M):
        C = M.tocoo()
        nz = C.data != 0.0
        return C.row[nz].astype(np.int64), C.col[nz].astype(np.int64), C.data[nz]
    M = np.asarray(M)
    r, c = np.nonzero(M)
    return r.astype(np.int64), c.astype(np.int64), M[r, c]


def split(qp):
    """The :class:`Blocks` of ``qp`` (a :class:`~coord_ros.core.qp.QP`)."""
    return _split(qp)[0]


def _split(qp):
    """:func:`split`, and the COO triplets of ``H``, ``A``, ``G`` it read."""
    n = qp.n
    links_r, links_c = [], []
    coo = [_coo(qp.H)]
    hr, hc, _ = coo[0]
    off = hr != hc
    links_r.append(hr[off])
    links_c.append(hc[off])
    rows_of = []
    for M, m in ((qp.A, qp.b.size), (qp.G, qp.h.size)):
        coo.append(_coo(M) if m else _NONE)
        r, c, _ = coo[-1]
        order = np.lexsort((c, r))
        r, c = r[order], c[order]
        same = r[1:] == r[:-1]               # chain the columns of each row
        links_r.append(c[:-1][same])
        links_c.append(c[1:][same])
        first = np.full(m, -1, dtype=np.int64)
        if r.size:
            starts = np.flatnonzero(np.r_[True, ~same])
            first[r[starts]] = c[starts]
        rows_of.append(first)
    i, j = np.concatenate(links_r), np.concatenate(links_c)
    graph = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    n_blocks, labels = connected_components(graph, directed=False)
    a_first, g_first = rows_of
    a_block = np.where(a_first >= 0, labels[np.maximum(a_first, 0)], -1)
    g_block = np.where(g_first >= 0, labels[np.maximum(g_first, 0)], -1)
    on_row = np.zeros(n_blocks, dtype=bool)
    on_row[a_block[a_block >= 0]] = True
    on_row[g_block[g_block >= 0]] = True
    coupled = np.zeros(n, dtype=bool)
    coupled[hr[off]] = True
    free = np.flatnonzero(~on_row[labels] & ~coupled)
    return Blocks(int(n_blocks), labels, a_block, g_block, free), coo


def worth_splitting(solver, n):
    """Whether :func:`solve_blocks` is used for a QP of ``n`` variables and ``solver``: when
    the whole QP would go to a sparse backend. A dense backend (DAQP, ``'auto'`` up to 600
    variables) solves the whole pruned QP faster than the split and the per-block calls cost
    (measured: BENCHMARKS.md)."""
    return n >= DECOMPOSE_MIN and not backend(solver, n).dense


def _diag(H):
    return np.asarray(H.diagonal()) if sp.issparse(H) else np.diag(np.asarray(H)).copy()


def solve_blocks(qp, solver, relax, settings=None):
    """Solve ``qp`` block by block. ``relax(qp, soften_equalities)`` makes a block's relaxed QP
    (:func:`coord_ros.core.motion.relax`). Returns ``(x, status, solver, solve_time)``:
    ``status`` the worst block's, ``solver`` the backend of the largest block.

    A block that DAQP solves (``'auto'`` on a small block, or ``'daqp'``) is handed to
    ``daqp.solve`` straight from the grouped entries, its rows scaled to unit norm as the
    DAQP backend does (all rows at once); a block it does not solve, and every block of
    another solver, goes through :func:`coord_ros.core.qp.solve` and the relaxations."""
    settings = settings or {}
    b, ((hr, hc, hv), (ar, ac, av), (gr, gc, gv)) = _split(qp)
    n = qp.n
    x = np.zeros(n)
    status = 0
    total = 0.0
    used = 'closed form'
    free = b.free
    if free.size:
        d = _diag(qp.H)[free]
        x[free] = np.clip(-qp.f[free] / d, qp.lb[free], qp.ub[free])
    # rows on no column: 0 <= h, 0 = b
    if np.any(qp.h[b.g_block < 0] < -1e-9):
        status = max(status, 1)
    if np.any(np.abs(qp.b[b.a_block < 0]) > 1e-9):
        status = max(status, 2)
    rest = np.ones(b.n_blocks, dtype=bool)
    rest[b.labels[free]] = False
    blocks = np.flatnonzero(rest)
    if not blocks.size:
        return x, STATUS_ORDER[status], used, total
    # columns, A rows and G rows of each remaining block, and their local positions
    cols = _members(b.labels, blocks, b.n_blocks)
    arows = _members(b.a_block, blocks, b.n_blocks)
    grows = _members(b.g_block, blocks, b.n_blocks)
    local = np.empty(n, dtype=np.int64)
    for c in cols.values():
        local[c] = np.arange(c.size)
    a_local, g_local = _local_rows(b.a_block), _local_rows(b.g_block)
    # unit-norm rows (DAQP's tolerances are absolute), all rows at once
    a_scale = 1.0 / np.maximum(np.sqrt(np.bincount(ar, av * av, qp.b.size)), 1e-12)
    g_scale = 1.0 / np.maximum(np.sqrt(np.bincount(gr, gv * gv, qp.h.size)), 1e-12)
    groups = {'H': _grouped(hr, hc, hv, b.labels[hr], local[hr], local),
              'A': _grouped(ar, ac, av * a_scale[ar], b.a_block[ar], a_local[ar], local),
              'G': _grouped(gr, gc, gv * g_scale[gr], b.g_block[gr], g_local[gr], local)}
    lb, ub = finite(qp.lb), finite(qp.ub)
    bs, hs = qp.b * a_scale, qp.h * g_scale
    largest = 0
    for k in blocks:
        c, ra, rg = cols[k], arows.get(k, _EMPTY), grows.get(k, _EMPTY)
        nb = c.size
        got = None
        if backend(solver, nb).name == 'daqp':
            got, t = _daqp_block(k, c, ra, rg, groups, qp.f, lb, ub, bs, hs, settings)
            total += t
            name, level = 'daqp', 0
        if got is None:
            sub = _block_qp(k, c, ra, rg, groups, qp, a_scale, g_scale, solver)
            got, level, t, name = solve_relaxing(sub, solver, relax, settings)
            total += t
        if nb > largest:
            largest, used = nb, name
        status = max(status, level)
        x[c] = got
    return x, STATUS_ORDER[status], used, total


def _daqp_block(k, c, ra, rg, groups, f, lb, ub, bs, hs, settings):
    """One block through DAQP (:func:`~coord_ros.core.qp.backend.daqp_stacked`):
    ``(x or None, seconds)``."""
    nb, na, ng = c.size, ra.size, rg.size
    H = np.zeros((nb, nb))
    r, cc, v = groups['H'].get(k, _NONE)
    H[r, cc] = v
    M = np.zeros((na + ng, nb))
    r, cc, v = groups['A'].get(k, _NONE)
    M[r, cc] = v
    r, cc, v = groups['G'].get(k, _NONE)
    M[na + r, cc] = v
    bupper = np.concatenate([ub[c], bs[ra], hs[rg]])
    blower = np.concatenate([lb[c], bs[ra], np.full(ng, -BIG)])
    sense = np.zeros(nb + na + ng, dtype=np.int32)
    sense[nb:nb + na] = DAQP_EQUALITY
    xk, elapsed, _ = daqp_stacked(H, f[c], M, bupper, blower, sense, settings)
    return xk, elapsed


def _block_qp(k, c, ra, rg, groups, qp, a_scale, g_scale, solver):
    """Block ``k`` as a :class:`~coord_ros.core.qp.QP` (dense or sparse as ``solver`` takes
    it; rows unscaled again)."""
    nb = c.size
    dense = backend(solver, nb).dense
    mats = {}
    for key, m, scale, rows in (('H', nb, None, None), ('A', ra.size, a_scale, ra),
                                ('G', rg.size, g_scale, rg)):
        r, cc, v = groups[key].get(k, _NONE)
        if scale is not None and v.size:
            v = v / scale[rows][r]
        if dense:
            M = np.zeros((m, nb))
            M[r, cc] = v
        else:
            M = sp.csc_matrix((v, (r, cc)), shape=(m, nb))
        mats[key] = M
    return QP(mats['H'], qp.f[c], mats['A'], qp.b[ra], mats['G'], qp.h[rg], qp.lb[c],
              qp.ub[c])


def _members(labels, blocks, n_blocks):
    """``{block: its indices}`` for the indices whose label is one of ``blocks``."""
    want = np.zeros(n_blocks + 1, dtype=bool)
    want[blocks] = True
    idx = np.flatnonzero(want[labels] & (labels >= 0))
    lab = labels[idx]
    order = np.argsort(lab, kind='stable')
    idx, lab = idx[order], lab[order]
    if not idx.size:
        return {}
    cut = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    return {int(lab[s]): idx[s:e] for s, e in zip(cut, np.r_[cut[1:], idx.size])}


def _local_rows(row_block):
    """Each row's position among the rows of its block."""
    out = np.zeros(row_block.size, dtype=np.int64)
    order = np.argsort(row_block, kind='stable')
    lab = row_block[order]
    if lab.size:
        start = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
        first = np.repeat(start, np.diff(np.r_[start, lab.size]))
        out[order] = np.arange(lab.size) - first
    return out


def _grouped(r, c, v, blk, rlocal, local):
    """Entries ``(r, c, v)`` by block ``blk`` (-1: none): ``{block: (local rows, local cols,
    values)}``."""
    keep = blk >= 0
    c, v, blk, rlocal = c[keep], v[keep], blk[keep], rlocal[keep]
    if not blk.size:
        return {}
    order = np.argsort(blk, kind='stable')
    c, v, blk, rlocal = c[order], v[order], blk[order], rlocal[order]
    cut = np.flatnonzero(np.r_[True, blk[1:] != blk[:-1]])
    ends = np.r_[cut[1:], blk.size]
    lc = local[c]
    return {int(blk[s]): (rlocal[s:e], lc[s:e], v[s:e]) for s, e in zip(cut, ends)}


def solve_relaxing(qp, solver, relax, settings):
    """``qp`` hard, then with its inequalities softened, then its equalities too (``relax(qp,
    soften_equalities)``), the first that ``solver`` solves; if none, the safe
    ``clip(0, lb, ub)``. Returns ``(x, level, seconds, backend)``, ``level`` an index into
    :data:`STATUS_ORDER` (the whole motion QP's path and each block's)."""
    n = qp.n
    total = 0.0
    for level, soften in ((0, None), (1, False), (2, True)):
        candidate = qp if soften is None else relax(qp, soften)
        sol = solve(candidate, solver, **settings)
        total += sol.solve_time
        if sol.found:
            return sol.x[:n], level, total, sol.solver
    return np.clip(np.zeros(n), qp.lb, qp.ub), 3, total, resolve(solver, n)
