"""Neighbour pruning: the rows of a pairwise inequality family that can matter before the next
look.

A separation row ``g = r^2/2 - |a|^2/2 <= 0`` (the lower side of the band I1, eq. (21)) of two
vehicles far apart can neither be violated nor bind the motion QP. With ``S`` a bound on the
pair's closing speed (the sum of both vehicles' planar speed bounds over their input limits,
:meth:`~coord_ros.core.models.base.VehicleModel.planar_speed_bound`), ``|dg/dt| <= |a| S``, and
the QP's row (:mod:`coord_ros.core.motion`) is

* barrier mode: ``dg/dt <= -alpha (g + margin) = alpha (|a|^2 - r^2)/2 - alpha margin``, which
  no admissible input can reach while ``alpha |a|^2/2 - S |a| - alpha (r^2/2 + margin) > 0``,
  i.e. beyond the *bind radius*

      d_bind = (S + sqrt(S^2 + alpha^2 (r^2 + 2 margin))) / alpha;

* Nagumo mode: imposed only where ``g >= -active_tol``: ``d_bind = sqrt(r^2 + 2 active_tol)``.

A pair's distance shrinks at most at ``S``, so a pair farther apart than the *reach radius*

    R = d_bind + S T

when the set is refreshed stays beyond ``d_bind`` (and so beyond ``r``) for the ``T`` seconds
until the next refresh: leaving its row out of every QP in between changes no solution, and
its row holds. ``T = 0`` (the default) refreshes at every step. A vehicle without a finite
speed bound (unbounded inputs, a user's model) keeps every row of its pairs.

The pairs in reach come from one k-d tree (``scipy.spatial.cKDTree``) over the planar
positions, queried at the largest reach of the layout; each candidate is then checked against
its own edge's reach.
"""
import math
import weakref

import numpy as np


def speed_bound(vehicle):
    """The planar speed bound [m/s] of a task vehicle within its input limits (``inf`` when
    unknown)."""
    return float(vehicle.model.planar_speed_bound(np.asarray(vehicle.input_lower, float),
                                                  np.asarray(vehicle.input_upper, float)))


def bind_radius(distance, closing_speed, options):
    """Beyond this distance [m] a separation row of ``distance`` cannot bind the QP of
    ``options`` (:class:`~coord_ros.core.motion.MotionOptions`) at closing speed bound
    ``closing_speed`` [m/s] (module docstring). Numbers, or arrays of them (a family's pairs
    at once): a number in, a number out."""
    d = np.asarray(distance, dtype=float)
    S = np.asarray(closing_speed, dtype=float)
    with np.errstate(invalid='ignore', over='ignore'):
        if options.nagumo:
            out = np.sqrt(d * d + 2.0 * options.active_tol) + 0.0 * S
        elif options.alpha <= 0.0:
            out = np.full(np.broadcast(d, S).shape, math.inf)
        else:
            alpha = options.alpha
            out = (S + np.sqrt(S * S + alpha * alpha * (d * d + 2.0 * options.margin))) / alpha
        out = np.where(np.isfinite(S), out, math.inf)
    return float(out) if out.ndim == 0 else out


def reach_radius(d_bind, closing_speed, refresh=0.0):
    """``R = d_bind + S T`` [m]: pairs farther apart at a refresh can be left out until the
    next one, ``refresh`` [s] later (module docstring)."""
    return d_bind + (closing_speed * refresh if refresh > 0.0 else 0.0)


#: Up to this many slot pairs (N^2) the k-d tree's pairs are mapped to edges by a table.
TABLE_MAX = 4_000_000
#: Up to this many edges every edge's distance is computed at once (one vectorised pass
#: costs less than building a k-d tree: 1,225 edges ~15 us against ~150 us); above, the tree.
BRUTE_MAX = 40000


#: the pair indices in use, by their slots' number, their edges' number and a few edges
_INDICES = weakref.WeakValueDictionary()


class PairIndex:
    """The edges of a :class:`PairPruner` and how a pair of slots finds its edge: what
    depends on the edges alone, shared by pruners over the same edges with other reach
    radii (a controller's and a recording's). Its arrays are read-only.

    Args:
        slot_i, slot_j: the slots of each edge's two vehicles, ``(E,)``.
        n: the number of slots.
    """

    @classmethod
    def shared(cls, slot_i, slot_j, n):
        """The index of these edges over ``n`` slots: one already made for the same edges
        while it is still in use (a controller's, the deadlock handler's and a recording's
        pruners over one crowd's pairs), else a new one."""
        slot_i, slot_j = np.asarray(slot_i), np.asarray(slot_j)
        key = (int(n), slot_i.size, slot_i[:4].tobytes(), slot_j[-4:].tobytes())
        kept = _INDICES.get(key)
        if (kept is not None and np.array_equal(kept.slot_i, slot_i)
                and np.array_equal(kept.slot_j, slot_j)):
            return kept
        made = cls(slot_i, slot_j, n)
        _INDICES[key] = made
        return made

    def __init__(self, slot_i, slot_j, n):
        # int32 (a fleet has far fewer than 2^31 vehicles): half the memory of the O(pairs)
        # arrays, which at N = 1000 hold half a million edges
        self.slot_i = np.asarray(slot_i, dtype=np.int32)
        self.slot_j = np.asarray(slot_j, dtype=np.int32)
        self.n = int(n)
        lo = np.minimum(self.slot_i, self.slot_j).astype(np.int64)
        keys = lo * n + np.maximum(self.slot_i, self.slot_j)
        del lo
        order = np.argsort(keys, kind='stable')
        sorted_keys = keys[order]
        # one edge per pair and at most TABLE_MAX pairs of slots: a table from pair to edge
        # (a lookup instead of two binary searches through every edge's key); the sorted
        # keys are kept only without one
        self.table = self.keys = self.order = None
        if n * n <= TABLE_MAX and (keys.size < 2 or np.all(np.diff(sorted_keys) > 0)):
            self.table = np.full(n * n, -1, dtype=np.int32)
            self.table[keys] = np.arange(keys.size, dtype=np.int32)
        else:
            self.keys, self.order = sorted_keys, order
        del keys, order, sorted_keys
        # every slot on an edge: the k-d tree's points
        every = np.zeros(n, dtype=bool)
        every[self.slot_i] = every[self.slot_j] = True
        self.every = np.flatnonzero(every)
        for a in (self.slot_i, self.slot_j, self.table, self.keys, self.order, self.every):
            if a is not None:
                a.flags.writeable = False


class PairPruner:
    """Which edges of the pruned families are in reach, refreshed every ``refresh`` seconds.

    Args:
        slot_i, slot_j: the slots of each pruned edge's two vehicles, ``(E,)``.
        reach: each edge's reach radius [m], ``(E,)`` (``inf``: always kept).
        pos: ``(n_slots, 2)`` positions in ``X`` of each slot's ``x`` and ``y`` (-1: none).
        refresh: seconds between refreshes (0: every call).
        index: the :class:`PairIndex` of these edges and slots, when one is at hand.
    """

    def __init__(self, slot_i, slot_j, reach, pos, refresh=0.0, index=None):
        self.pos = np.asarray(pos, dtype=np.int64)
        if index is None:
            index = PairIndex.shared(slot_i, slot_j, len(self.pos))
        elif index.n != len(self.pos) or len(slot_i) != index.slot_i.size:
            raise ValueError('a pair index of other edges or slots')
        self.index = index
        self.slot_i, self.slot_j = index.slot_i, index.slot_j
        self._table, self._keys, self._order = index.table, index.keys, index.order
        self._every = index.every
        self.reach = np.asarray(reach, dtype=float)
        self.refresh = float(refresh)
        # scipy.spatial (a few tenths of a second to import) with the first pruner, when a
        # controller is built: a process without one does not pay it, no step does
        from scipy.spatial import cKDTree
        self._tree = cKDTree
        self._always = np.flatnonzero(~np.isfinite(self.reach))
        finite = self.reach[np.isfinite(self.reach)]
        self.max_reach = float(finite.max()) if finite.size else 0.0
        self._t = None
        self._present = np.arange(self.slot_i.size)
        #: refreshes so far (a test and the benchmark read it)
        self.refreshes = 0
        self._scratch = None              # the test over every edge's buffers (_close_enough)

    @property
    def n_edges(self):
        return self.slot_i.size

    def present(self, X, t):
        """Indices of the edges in reach at ``(X, t)`` (sorted), refreshed when ``refresh``
        seconds have passed since the last refresh (or time went back)."""
        if (self._t is None or self.refresh <= 0.0 or t < self._t
                or t - self._t >= self.refresh - 1e-12):
            self._present = self._query(np.asarray(X, dtype=float))
            self._t = t
            self.refreshes += 1
        return self._present

    def _query(self, X):
        if self.max_reach <= 0.0:                  # no edge with a finite reach
            return self._always
        edges = self.within(X, self.reach, self.max_reach)
        return np.union1d(edges, self._always) if self._always.size else edges

    def within(self, X, reach, radius=None, tree=None, offsets=False):
        """Indices (sorted) of the edges whose two vehicles are at most ``reach`` apart at
        ``X`` (one number, or one per edge, at most ``radius``): up to :data:`BRUTE_MAX`
        edges from every edge's distance, above through one k-d tree over the vehicles'
        positions (``tree``: force one way; a test compares both). With ``offsets``:
        ``(edges, dx, dy)``, each edge's ``X[i] - X[j]`` in x and y as the test computed
        them, for a caller that needs the found pairs' distances too."""
        X = np.asarray(X, dtype=float)
        given = np.asarray(reach, dtype=float)
        reach = np.broadcast_to(given, self.slot_i.shape)
        if not (self.n_edges > BRUTE_MAX if tree is None else tree):
            dx, dy, close = self._close_enough(X, reach)
            edges = np.flatnonzero(close)
            return (edges, dx[edges], dy[edges]) if offsets else edges
        if radius is None:              # of the reach as given: one number stays one
            radius = float(given.max()) if reach.size else 0.0
        pts = self._every
        none = np.zeros(0, dtype=np.int64)
        if pts.size < 2:
            return (none, np.zeros(0), np.zeros(0)) if offsets else none
        xy = X[self.pos[pts]]
        pairs = self._tree(xy).query_pairs(radius, output_type='ndarray')
        n = len(self.pos)
        a, b = pts[pairs[:, 0]], pts[pairs[:, 1]]
        q = np.minimum(a, b) * n + np.maximum(a, b)
        if self._table is not None:
            edges = self._table[q]
            edges = edges[edges >= 0]
        else:
            lo = np.searchsorted(self._keys, q, side='left')
            hi = np.searchsorted(self._keys, q, side='right')
            count = hi - lo
            if count.size and count.max() > 1:         # several edges on one pair: expand
                start = np.repeat(lo, count)
                offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
                edges = self._order[start + offset]
            else:
                edges = self._order[lo[count > 0]]
        edges = np.sort(edges)
        dx, dy, close = self._close_enough(X, reach, edges)
        edges = edges[close]
        return (edges, dx[close], dy[close]) if offsets else edges

    def _close_enough(self, X, reach, edges=None):
        """``(dx, dy, close)``: each of ``edges``' (indices; None: every edge) ``X[i] - X[j]``
        and whether it is at most its ``reach`` long at ``X``: the one distance test of both
        ways of :meth:`within`. Every edge's is written into buffers made at the first such
        call and reused (valid until the next): that test runs at every step, and fresh
        arrays of tens of thousands of edges (above glibc's 128 KB) can cost more in page
        faults, when the allocator hands their pages back and maps them again, than the
        arithmetic (measured alone on 19,900 edges: 0.34 ms against 0.09 ms)."""
        if edges is None:
            if self._scratch is None:
                E = self.n_edges
                self._scratch = (self.slot_i.astype(np.intp), self.slot_j.astype(np.intp),
                                 np.empty(E), np.empty(E), np.empty(E), np.empty(E),
                                 np.empty(E, dtype=bool))
            i, j, dx, dy, a, b, close = self._scratch
            r = reach
        else:
            E = len(edges)
            i, j = self.slot_i[edges], self.slot_j[edges]
            dx, dy, a, b = np.empty(E), np.empty(E), np.empty(E), np.empty(E)
            close = np.empty(E, dtype=bool)
            r = reach[edges]
        # each slot's x and y first, then the edges' ends from those few: a gather from a
        # short array, a third cheaper than from X at every end
        x, y = X[self.pos[:, 0]], X[self.pos[:, 1]]
        np.take(x, i, out=a)
        np.take(x, j, out=dx)
        np.subtract(a, dx, out=dx)
        np.take(y, i, out=a)
        np.take(y, j, out=dy)
        np.subtract(a, dy, out=dy)
        np.multiply(dx, dx, out=a)
        np.multiply(dy, dy, out=b)
        np.add(a, b, out=a)
        np.multiply(r, r, out=b)
        np.less_equal(a, b, out=close)
        return dx, dy, close
