"""The compiled row layout: one description of every constraint row, read by every consumer.

Every consumer of constraint rows (the feasibility systems of Theorems 1-3, the motion QP of
one follower or of the whole group, the monitor's margins, the simulator's recording) stacks
the same rows: for row ``k`` of a constraint on ``(i, j)``, its value ``g_k`` (``Phi_k``),
its Jacobians ``J_i``, ``J_j`` and explicit time derivative ``dt_k``, so that along a motion

    d/dt g_k = J_i p_i' + J_j p_j' + dt_k                  (paper eqs. (10), (13)).

A :class:`RowLayout` is compiled once per (task, constraints, deciding vehicles, known
vehicles, options): row order and names, kinds, units, per-row gain and margin, which state
columns of which vehicle each row touches and, for a motion QP, which input columns. Each step
:meth:`RowLayout.fill` evaluates every constraint *family* over all its edges at once (one
numpy kernel per family, ``Constraint.compile_batch``) into buffers allocated at compile time,
and maps Jacobians to inputs in bulk (``J_v F_v`` per edge, no per-vehicle Python work).

Array layout. The layout's *slots* are the deciding vehicles, then the known ones (whose
velocity is given, e.g. a leader in Theorem 3). ``X`` stacks the slots' states in that order,
each in its model's state order (for a centralized layout over the whole task, ``X`` is the
task's stacked state ``P``). Rows are ordered equalities first, then inequalities, each in the
task's constraint order; ``names`` gives that order, ``report`` maps it back to the
task's constraint order (``task.row_names()``).
"""
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from coord_ros.core.constraints import EQUALITY, INEQUALITY
from coord_ros.core.constraints.base import Copies
from coord_ros.core.errors import CoordError
from coord_ros.core.integrators import rk4_batch
from coord_ros.core.pair_family import Constraints, Picked
from coord_ros.core.pruning import PairIndex, PairPruner, reach_radius, speed_bound
from coord_ros.core.row_rule import BARRIER


class _StateIndex:
    """Where one side's states of a family's edges are in ``X``: edge ``e``'s at
    ``start[e] + arange(n)``. The whole ``(E, n)`` array (:attr:`full`) is made on first
    need: a pruned family's consumers take the few edges in reach (:meth:`rows`), a check
    of a state the columns it reads (``start + k``); for half a million pairs the array is
    12 MB a side, slow to fault in here, and a run of the pair family never reads it."""

    __slots__ = ('start', 'n', '_full')

    def __init__(self, start, n):
        self.start, self.n, self._full = start, int(n), None

    @property
    def full(self):
        if self._full is None:            # two threads may both build it: the same array
            full = self.start[:, None] + np.arange(self.n)[None, :]
            full.flags.writeable = False
            self._full = full
        return self._full

    def rows(self, sel):
        """The ``(len(sel), n)`` positions of the edges ``sel``."""
        return self.start[sel][:, None] + np.arange(self.n)[None, :]


@dataclass(frozen=True)
class _Family:
    """The edges of one constraint family (one batch kernel) and where their rows go."""

    kernel: object
    constraints: Sequence       # its members: a tuple, or Copies of a pair family's
    rows: np.ndarray            # (E, r) row positions in the layout's order
    side_i: _StateIndex         # positions in X of side i's states
    side_j: object              # of side j's, or None (unary)
    slot_i: np.ndarray          # (E,) slot of side i
    slot_j: object

    @property
    def idx_i(self):
        """``(E, n_i)`` positions in X of side i's states."""
        return self.side_i.full

    @property
    def idx_j(self):
        """``(E, n_j)`` positions in X of side j's states, or None (unary)."""
        return None if self.side_j is None else self.side_j.full

    @property
    def unary(self):
        return self.side_j is None

    def states(self, X, sel=None):
        """The states ``(X_i, X_j)`` (``X_j`` None when unary) of every edge, or of the
        edges ``sel``, gathered from ``X``: a kernel's arguments."""
        if sel is None:
            return X[self.idx_i], None if self.side_j is None else X[self.idx_j]
        return (X[self.side_i.rows(sel)],
                None if self.side_j is None else X[self.side_j.rows(sel)])


@dataclass(frozen=True)
class _ModelGroup:
    """Deciding vehicles that share one model (one ``vector_fields_batch`` call)."""

    model: object
    slots: np.ndarray           # (N_g,) slots
    idx: np.ndarray             # (N_g, n) positions in X


class RowFill:
    """What one :meth:`RowLayout.fill` produced (views of the layout's buffers).

    Attributes:
        values: ``g`` / ``Phi`` of every row, layout order [row units].
        const: ``dt + J V`` per row, with ``V`` the known slots' velocities and, where the
            layout maps to inputs, the deciding slots' drift ``f0`` [row units / s].
        jac: the Jacobian in the deciding slots' states, ``(R, n_X_decided)`` (dense or
            sparse), when asked for.
        A, G: the rows mapped to the deciding slots' inputs, ``J F``: equality rows
            ``(R_eq, n_u)`` and inequality rows ``(R_in, n_u)``, when asked for; with
            pruning, ``G`` holds the rows of the families that are not pruned
            (``RowLayout.fixed_in``), and ``pair_rows`` / ``pair_G`` the pruned ones in
            reach.
        f0, F: the deciding slots' drift ``(N_d, n_max)`` and input matrices
            ``(N_d, n_max, m_max)``, zero-padded, when asked for.
    """

    __slots__ = ('values', 'const', 'jac', 'A', 'G', 'f0', 'F', 'pair_rows', 'pair_G')

    def __init__(self, values, const, jac=None, A=None, G=None, f0=None, F=None):
        self.values, self.const, self.jac = values, const, jac
        self.A, self.G, self.f0, self.F = A, G, f0, F
        #: with pruning: the layout rows of the pruned families' edges in reach (in order)
        #: and their input rows ``(rows, cols, data)`` (row: position in ``pair_rows``)
        self.pair_rows, self.pair_G = None, None


class _Pattern:
    """A fixed sparsity pattern ``(rows, cols)`` filled each step: dense buffer or CSC."""

    def __init__(self, shape, rows, cols, sparse):
        self.shape, self.sparse = shape, sparse
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        if sparse:
            order = np.lexsort((rows, cols))
            self.indices = rows[order].astype(np.int32)
            self.indptr = np.zeros(shape[1] + 1, dtype=np.int32)
            np.cumsum(np.bincount(cols, minlength=shape[1]), out=self.indptr[1:])
            self.pos = np.empty_like(order)
            self.pos[order] = np.arange(order.size)
            self.data = np.zeros(order.size)
        else:
            self.pos = rows * shape[1] + cols
            self.data = np.zeros(shape)
        self.flat = self.data.reshape(-1)

    def matrix(self):
        if self.sparse:
            return sp.csc_matrix((self.data.copy(), self.indices, self.indptr), self.shape)
        return self.data


class RowLayout:
    """Compiled rows of ``constraints`` for ``decide`` (deciding) and ``known`` vehicles.

    Args:
        task: the :class:`~coord_ros.core.task.Task`.
        constraints: the constraints whose rows to lay out (default: all of the task's).
        decide: ids of the deciding vehicles (their inputs or velocities are the unknowns).
        known: ids of the vehicles whose velocity is given (e.g. a leader, Theorem 3).
        options: :class:`~coord_ros.core.motion.MotionOptions` for per-row gains and margins
            (``None``: zero).
        inputs: also map rows to the deciding vehicles' inputs (a motion QP).
        sparse: build sparse matrices (``None``: when more than ``SPARSE_MIN`` input columns).

    With ``inputs`` and ``options.prune``, the rows of prunable families (separation) whose
    vehicles have finite speed bounds are *pruned*: each step maps to inputs only the edges
    that :class:`~coord_ros.core.pruning.PairPruner` finds in reach (their kernel evaluated
    on those edges alone, through index arrays); :meth:`record` still covers every row, and
    the state Jacobian (``fill(jac=True)``, read by the sampled equalities) leaves the pruned
    families out.
    """

    #: Above this many unknowns the matrices are scipy.sparse.
    SPARSE_MIN = 150

    def __init__(self, task, constraints=None, decide=None, known=(), options=None,
                 inputs=True, sparse=None, shares=None):
        self.task = task
        constraints = task.constraints if constraints is None else constraints
        if not isinstance(constraints, (tuple, Constraints)):
            constraints = tuple(constraints)
        decide = tuple(task.ids if decide is None else decide)
        known = tuple(known)
        self.decide, self.known = decide, known
        self.slots = decide + known
        vehicles = [task.by_id[v] for v in self.slots]
        n_states = [v.model.n_states for v in vehicles]
        n_inputs = [v.model.n_inputs for v in vehicles[:len(decide)]]
        self.state_offset = np.concatenate([[0], np.cumsum(n_states)]).astype(int)
        self.n_x = int(self.state_offset[-1])
        self.n_x_decided = int(self.state_offset[len(decide)])
        self.input_offset = np.concatenate([[0], np.cumsum(n_inputs)]).astype(int)
        self.n_u = int(self.input_offset[-1])
        self.columns = {vid: slice(int(self.input_offset[k]), int(self.input_offset[k + 1]))
                        for k, vid in enumerate(decide)}
        self.state_slices = {vid: slice(int(self.state_offset[k]), int(self.state_offset[k + 1]))
                             for k, vid in enumerate(self.slots)}
        self.n_max = max(n_states, default=0)
        self.m_max = max(n_inputs, default=0)
        self.n_slot_inputs = np.array(n_inputs, dtype=int)
        self.n_slot_states = np.array(n_states, dtype=int)
        plan = self._plan = _row_plan(task, constraints, self.slots, self.state_offset)
        #: the constraints in layout order, as given, and each one's index in those given
        self.constraints, self.given = plan.constraints, constraints
        self.given_index = plan.given_index
        r = self.n_rows = int(plan.counts.sum())
        self.n_eq = plan.n_eq
        self.order = plan.order
        self.is_eq = np.arange(r) < self.n_eq
        #: per row, the index in :attr:`constraints` of the constraint it belongs to
        self.row_owner = plan.row_owner
        self.kinds = plan.kinds
        #: layout positions of the rows in the given constraint order
        self.report = plan.report
        # the row names in the given order, and in the layout's (the same, moved)
        self.report_names, self.names = plan.report_names, plan.names
        self.eq_names, self.ineq_names = self.names[:self.n_eq], self.names[self.n_eq:]

        barrier = options is not None and options.mode == BARRIER
        gain, margin = np.zeros(r), np.zeros(r)
        if options is not None:
            gain[:self.n_eq] = np.where(self.order[:self.n_eq] == 0, options.drift_gain, 0.0)
            if barrier:
                gain[self.n_eq:] = options.alpha
                margin[self.n_eq:] = options.margin
        #: per row, the share of its allowance ``-(dt + gain (g + margin))`` the row imposes:
        #: 1 whole, 1/2 one side of a split pair row (``shares``: constraint name -> share;
        #: the partner's velocity then enters as zero); None when every row is whole
        self.share = None
        if shares:
            share = np.ones(r)
            first, counts = plan.first, plan.counts
            for k, c in enumerate(self.constraints):
                if c.name in shares:
                    share[first[k]:first[k] + counts[k]] = float(shares[c.name])
            self.share = share
            gain = gain * share
        self.gain, self.margin = gain, margin
        self.mode = None if options is None else options.mode
        self.active_tol = 0.0 if options is None else options.active_tol

        # families: one batch kernel over all edges with equal batch keys (the kernel holds
        # its own buffers: one per layout, the index arrays shared)
        self.families = tuple(
            _Family(type(members[0]).compile_batch(members), members, rows, ii, ij, si, sj)
            for members, rows, ii, ij, si, sj in plan.families)
        self._compile_pruning(task, options, inputs)
        # the float loop of record(): constraints in the given order, their slots' slices
        # (only where record() takes it: a handful of rows)
        self._float_items = ([(c, tuple(self.state_slices[v] for v in c.vehicles))
                              for c in constraints] if self.n_rows <= self.FLOAT_ROWS else None)

        # models of the deciding vehicles, grouped
        mgroups = {}
        for k, v in enumerate(vehicles[:len(decide)]):
            mgroups.setdefault(v.model.batch_key(), (v.model, []))[1].append(k)
        self.model_groups = tuple(
            _ModelGroup(model, np.array(slots, dtype=int),
                        self.state_offset[np.array(slots)][:, None]
                        + np.arange(model.n_states)[None, :])
            for model, slots in mgroups.values())
        self.lower = np.array([b for v in vehicles[:len(decide)] for b in v.input_lower], float)
        self.upper = np.array([b for v in vehicles[:len(decide)] for b in v.input_upper], float)

        # buffers
        self.sparse = (self.n_u > self.SPARSE_MIN) if sparse is None else bool(sparse)
        self._values = np.zeros(r)
        self._const = np.zeros(r)
        self._V = np.zeros(self.n_x)
        nd = len(decide)
        self._f0 = np.zeros((nd, self.n_max))
        self._F = np.zeros((nd, self.n_max, self.m_max))
        self._inequality_families = None       # (index, family) of each inequality family
        self._compile_patterns(inputs)

    # neighbour pruning -------------------------------------------------------------------
    def _compile_pruning(self, task, options, inputs):
        """Which families are pruned, each edge's reach radius, the pruner over them."""
        self.pruned = np.zeros(len(self.families), dtype=bool)
        self.pruner = None
        self._pair_edges = ()
        self._anchor_xy = None
        self._near, self._near_radius = None, 0.0
        if not (inputs and options is not None and options.prune):
            return
        plan = self._plan_pruning(task, options, options.prune_refresh)
        if plan is None:
            return
        self.pruned, self._pair_edges, self._anchor_xy, self.pruner = plan
        #: every deciding vehicle has m_max inputs (the pair rows' input columns need no mask)
        self._uniform_inputs = bool(np.all(self.n_slot_inputs == self.m_max))

    def _plan_pruning(self, task, options, refresh):
        """``(pruned families, (family, first edge, count) of each, anchors' positions,
        PairPruner)`` over the prunable families' edges with reach radii for ``refresh``
        (0: the bind radius alone), or None when no family has a finite reach."""
        pruned = np.zeros(len(self.families), dtype=bool)
        speed, pos = self._slot_motion(task)
        # what depends on the rows and the options' bind radii alone is kept on the row
        # plan: a task's motion layout and its state layout's recording prune the same pairs
        cache = self._plan.cache
        bind_key = (options.nagumo, options.alpha, options.margin, options.active_tol)
        slot_i, slot_j, reach, edges = [], [], [], []
        # a prunable one-vehicle family (an obstacle's rows) is pruned by its distance to a
        # point of the world, its anchor: the pruner sees each anchor as one more slot whose
        # position follows the states in the stacked vector it is given (_in_reach)
        anchors = []
        for q, f in enumerate(self.families):
            if not getattr(type(f.constraints[0]), 'prunable', False):
                continue
            if f.unary:
                anchor = f.constraints[0].obstacle
                if anchor not in anchors:
                    anchors.append(anchor)
                other = np.full(f.slot_i.shape, len(self.slots) + anchors.index(anchor))
                closing = speed[f.slot_i]
            else:
                other = f.slot_j
            hit = cache.get(('bind', q, bind_key))
            if hit is None:
                closing = (speed[f.slot_i] if f.unary
                           else speed[f.slot_i] + speed[f.slot_j])
                d_bind = np.asarray(type(f.constraints[0]).bind_radii(
                    f.constraints, closing, options), dtype=float)
                closing.flags.writeable = d_bind.flags.writeable = False
                hit = cache[('bind', q, bind_key)] = (closing, d_bind)
            closing, d_bind = hit
            r = reach_radius(d_bind, closing, refresh)
            if not np.any(np.isfinite(r)):
                continue                    # no speed bound: every row stays
            pruned[q] = True
            edges.append((q, sum(e.size for e in slot_i), len(f.constraints)))
            slot_i.append(f.slot_i)
            slot_j.append(other)
            reach.append(r)
        if not edges:
            return None
        anchor_xy = np.concatenate([a.anchor(0.0) for a in anchors]) if anchors else None
        if anchors:
            at = self.n_x + 2 * np.arange(len(anchors))
            pos = np.vstack([pos, np.column_stack([at, at + 1])])
        index_key = ('pairs', tuple(e[0] for e in edges), len(anchors))
        index = cache.get(index_key)
        if index is None:
            index = cache[index_key] = PairIndex.shared(np.concatenate(slot_i),
                                                        np.concatenate(slot_j), len(pos))
        pruner = PairPruner(index.slot_i, index.slot_j,
                            reach[0] if len(reach) == 1 else np.concatenate(reach), pos,
                            refresh, index=index)
        return pruned, tuple(edges), anchor_xy, pruner

    def _slot_motion(self, task):
        """Each slot's planar speed bound [m/s] and the positions in ``X`` of its ``x`` and
        ``y`` (-1: none), ``((n_slots,), (n_slots, 2))``, read once per row plan."""
        hit = self._plan.cache.get('motion')
        if hit is None:
            speed = np.empty(len(self.slots))
            pos = -np.ones((len(self.slots), 2), dtype=np.int64)
            kinds = {}               # a fleet's vehicles share a few models and limits
            for k, v in enumerate(self.slots):
                vehicle = task.by_id[v]
                model = vehicle.model
                key = (model.batch_key(), tuple(vehicle.input_lower),
                       tuple(vehicle.input_upper))
                kind = kinds.get(key)
                if kind is None:
                    kind = kinds[key] = (speed_bound(vehicle), (
                        (model.index('x'), model.index('y')) if model.has_states('x', 'y')
                        else None))
                speed[k] = kind[0]
                if kind[1] is not None:
                    pos[k] = self.state_offset[k] + np.array(kind[1])
            speed.flags.writeable = pos.flags.writeable = False
            hit = self._plan.cache['motion'] = (speed, pos)
        return hit

    def _in_reach(self, X, t, plan=None):
        """``{family index: its edges in reach}`` at ``(X, t)`` (the pruned families', or
        those of ``plan``, a :meth:`_plan_pruning`)."""
        _, pair_edges, anchor_xy, pruner = plan or (None, self._pair_edges, self._anchor_xy,
                                                    self.pruner)
        if anchor_xy is not None:
            X = np.concatenate([X, anchor_xy])
        present = pruner.present(X, t)
        out = {}
        for q, first, count in pair_edges:
            lo, hi = np.searchsorted(present, [first, first + count])
            out[q] = present[lo:hi] - first
        return out

    def near(self, X, t, options):
        """The rows of the prunable families worth recording at ``(X, t)`` under
        ``options``: ``(prunable, rows, values, inside)``. ``prunable``: the families (a
        mask) looked at by distance; ``rows`` (layout positions) and ``values``: every row
        of theirs whose vehicles are at most ``R`` apart, ``R`` at least the largest bind
        radius (one k-d tree query; the radius the last call needed, shrinking back), and,
        for a family with none that close, every row within the smallest doubling of ``R``
        that finds one; ``inside``: which of the rows are of pairs within the largest bind
        radius itself (every call finds those). A row left out is farther apart than its
        bind radius: below its active tolerance and not violated. A family whose rows fall
        with distance (a separation line: one ``r``) has its largest row among those found.
        What a long run records of a pair family, instead of half a million rows a step."""
        if self._near is None:
            self._near = self._plan_pruning(self.task, options, 0.0) or ()
        if not self._near:
            return (np.zeros(len(self.families), dtype=bool), np.zeros(0, dtype=int),
                    np.zeros(0), np.zeros(0, dtype=bool))
        X = np.asarray(X, dtype=float)
        mask, pair_edges, anchor_xy, pruner = self._near
        Xa = X if anchor_xy is None else np.concatenate([X, anchor_xy])
        # the radius the last step needed, shrinking back towards R: one query a step
        radius = max(pruner.max_reach, self._near_radius / 1.25)
        found = pruner.within(Xa, radius, radius)
        if pruner._always.size:
            found = np.union1d(found, pruner._always)
        xy = Xa[pruner.pos[pruner._every]]
        span = float(np.hypot(*(xy.max(axis=0) - xy.min(axis=0)))) if xy.size else 0.0
        rows, vals, inside = [], [], []
        needed = radius
        R = np.broadcast_to(pruner.max_reach, pruner.slot_i.shape)
        for q, first, count in pair_edges:
            lo, hi = np.searchsorted(found, [first, first + count])
            sel = found[lo:hi] - first
            wide = radius
            while not sel.size and 0.0 < wide <= span:
                wide *= 2.0
                more = pruner.within(Xa, wide, wide, tree=True)
                lo, hi = np.searchsorted(more, [first, first + count])
                sel = more[lo:hi] - first
            needed = max(needed, wide)
            if not sel.size:
                continue
            f = self.families[q]
            b = f.kernel(*f.states(X, sel), t, sel)
            rows.append(f.rows[sel].reshape(-1))
            vals.append(np.asarray(b.value, dtype=float).reshape(-1))
            close = pruner._close_enough(Xa, R, first + sel)[2]
            inside.append(np.repeat(close, f.rows.shape[1]))
        self._near_radius = needed
        cat = (lambda parts, dt: np.concatenate(parts) if parts else np.zeros(0, dtype=dt))
        return mask, cat(rows, np.int64), cat(vals, float), cat(inside, bool)

    def _rate(self, dt, rows):
        """The explicit time derivative ``dt`` of ``rows``, times each row's share."""
        return dt if self.share is None else dt * self.share[rows]

    def _pair_fill(self, X, t, V, F, values, const):
        """The pruned families' edges in reach: their values and constants into the row
        buffers, their input rows as COO triplets (see :class:`RowFill`)."""
        nd = len(self.decide)
        rows_out, r_parts, c_parts, d_parts = [], [], [], []
        base = 0
        for q, sel in self._in_reach(X, t).items():
            f = self.families[q]
            if not sel.size:
                continue
            unary = f.unary
            b = f.kernel(*f.states(X, sel), t, sel)
            Vi, Vj = f.states(V, sel)
            rows = f.rows[sel]                                   # (E', r)
            values[rows] = b.value
            c = self._rate(b.dt, rows) + np.einsum('erk,ek->er', b.jac_i, Vi)
            const[rows] = c if unary else c + np.einsum('erk,ek->er', b.jac_j, Vj)
            E, r = rows.shape
            local = base + np.arange(E * r).reshape(E, r)
            m = self.m_max
            sides = ((b.jac_i, f.slot_i[sel]),) + (() if unary else ((b.jac_j, f.slot_j[sel]),))
            for J, slot in sides:
                dec = slot < nd
                if dec.all() and self._uniform_inputs:      # every edge's side decides, m wide
                    JF = np.einsum('erk,ekm->erm', J, F[slot, :J.shape[2], :])
                    cols = self.input_offset[slot][:, None] + np.arange(m)
                    r_parts.append(np.repeat(local.reshape(-1), m))
                    c_parts.append(np.broadcast_to(cols[:, None, :], JF.shape).reshape(-1))
                    d_parts.append(JF.reshape(-1))
                    continue
                if not dec.any():
                    continue
                s = slot[dec]
                JF = np.einsum('erk,ekm->erm', J[dec], F[s, :J.shape[2], :])
                width = self.n_slot_inputs[s]
                keep = np.broadcast_to((np.arange(m)[None, :] < width[:, None])[:, None, :],
                                       JF.shape)
                r_parts.append(np.broadcast_to(local[dec][:, :, None], JF.shape)[keep])
                c_parts.append(np.broadcast_to(
                    (self.input_offset[s][:, None] + np.arange(m))[:, None, :], JF.shape)[keep])
                d_parts.append(JF[keep])
            rows_out.append(rows.reshape(-1))
            base += E * r
        cat = (lambda parts, dt: np.concatenate(parts) if parts else np.zeros(0, dtype=dt))
        return (cat(rows_out, np.int64),
                (cat(r_parts, np.int64), cat(c_parts, np.int64), cat(d_parts, float)))

    def inequality_edges(self, X, t):
        """The inequality rows edge by edge, for a consumer that splits each between its
        vehicles (:mod:`coord_ros.core.distributed`): yields ``(family, sel, batch)`` per
        inequality family, ``sel`` its edges (a pruned family's in reach at ``(X, t)``, else
        all) and ``batch`` the family kernel's :class:`~coord_ros.core.constraints.base.Batch`
        on them (valid until the next call)."""
        X = np.asarray(X, dtype=float)
        reach = self._in_reach(X, t) if self.pruner is not None else {}
        if self._inequality_families is None:     # a family's first member, read once
            self._inequality_families = tuple(
                (q, f) for q, f in enumerate(self.families)
                if f.constraints[0].kind != EQUALITY)
        for q, f in self._inequality_families:
            if self.pruned[q]:
                sel = reach[q]
                if sel.size:
                    yield f, sel, f.kernel(*f.states(X, sel), t, sel)
                continue
            sel = np.arange(len(f.constraints))
            yield f, sel, f.kernel(*f.states(X), t)

    # compile-time scatter tables ----------------------------------------------------------
    def _compile_patterns(self, inputs):
        """Where each Jacobian entry of each family lands: in the state-space Jacobian
        (deciding slots' states) and, with ``inputs``, in ``A``/``G`` (their inputs)."""
        nd = len(self.decide)
        # padded per-slot arrays <-> stacked vectors
        state_pad = [k * self.n_max + q for k in range(nd) for q in range(self.n_slot_states[k])]
        self._state_pad = np.array(state_pad, dtype=int)     # (n_x_decided,) into (nd*n_max)
        input_pad = [k * self.m_max + q for k in range(nd) for q in range(self.n_slot_inputs[k])]
        self._input_pad = np.array(input_pad, dtype=int)     # (n_u,) into (nd*m_max)
        self._U = np.zeros(nd * self.m_max)
        #: the state Jacobian's pattern, compiled when first filled (:meth:`_compile_jac`):
        #: a recording's layout never is (3 million entries for half a million pairs)
        self._jac, self._jac_scatter = None, None
        in_src, in_rows, in_cols = [], [], []
        for q, f in enumerate(self.families):
            E, r = f.rows.shape
            sides = [f.slot_i] + ([] if f.unary else [f.slot_j])
            ins = []
            if self.pruned[q] or not inputs:
                # a pruned family (order-0 inequalities, a motion QP's layout): its input rows
                # come from _pair_fill
                in_src.append(ins)
                continue
            for slot in sides:
                m = self.m_max
                dec = slot < nd
                dslot = np.where(dec, slot, 0)
                width = np.where(dec, self.n_slot_inputs[dslot] if nd else 0, 0)
                keep = np.broadcast_to((np.arange(m)[None, :] < width[:, None])[:, None, :],
                                       (E, r, m))
                base = self.input_offset[dslot] if nd else np.zeros(E, dtype=int)
                ins.append(np.arange(E * r * m).reshape(E, r, m)[keep])
                in_rows.append(np.broadcast_to(f.rows[:, :, None], (E, r, m))[keep])
                in_cols.append(np.broadcast_to((base[:, None] + np.arange(m))[:, None, :],
                                               (E, r, m))[keep])
            in_src.append(ins)
        self._inputs = inputs
        self._in_scatter = [[] for _ in self.families]
        if not inputs:
            return
        ir, ic = _cat(in_rows), _cat(in_cols)
        eq = ir < self.n_eq
        self._A = _Pattern((self.n_eq, self.n_u), ir[eq], ic[eq], self.sparse)
        # the inequality rows of G: every one, or with pruning those of the other families
        in_pruned = np.zeros(self.n_rows, dtype=bool)
        for q, f in enumerate(self.families):
            if self.pruned[q]:
                in_pruned[f.rows.reshape(-1)] = True
        #: layout positions of the rows in ``fill().G``, in order
        self.fixed_in = np.flatnonzero(~self.is_eq & ~in_pruned)
        g_row = -np.ones(self.n_rows, dtype=np.int64)
        g_row[self.fixed_in] = np.arange(self.fixed_in.size)
        self.fixed_in_names = (self.ineq_names if not in_pruned.any()
                               else tuple(self.names[k] for k in self.fixed_in))
        self._G = _Pattern((self.fixed_in.size, self.n_u), g_row[ir[~eq]], ic[~eq],
                           self.sparse)
        pos = np.empty(ir.size, dtype=np.int64)
        pos[eq], pos[~eq] = self._A.pos, self._G.pos
        start = 0
        for q, ins in enumerate(in_src):
            for src in ins:
                sel = slice(start, start + src.size)
                e = eq[sel]
                self._in_scatter[q].append((src[e], pos[sel][e], src[~e], pos[sel][~e]))
                start += src.size

    # each step ------------------------------------------------------------------------------
    def stack(self, states):
        """``X`` from ``{id: p}``: the slots' states, concatenated in slot order."""
        return np.concatenate([np.asarray(states[v], dtype=float) for v in self.slots])

    def fields(self, X):
        """The deciding slots' ``(f0, F)`` (zero-padded ``(N_d, n_max)``,
        ``(N_d, n_max, m_max)``), one ``vector_fields_batch`` call per model."""
        for g in self.model_groups:
            f0, F = g.model.vector_fields_batch(X[g.idx])
            n, m = g.model.n_states, g.model.n_inputs
            self._f0[g.slots, :n] = f0
            self._F[g.slots, :n, :m] = F
        return self._f0, self._F

    def _compile_jac(self):
        """Where each state-Jacobian entry of each family lands (:meth:`fill` with ``jac``):
        per family and side, ``(source index in the kernel's Jacobian, position in the
        data)``. A pruned family is left out: only the sampled equalities read it."""
        nd = len(self.decide)
        jac_src, jac_rows, jac_cols = [], [], []
        for q, f in enumerate(self.families):
            E, r = f.rows.shape
            js = []
            jac_src.append(js)
            if self.pruned[q]:
                continue
            for slot, idx in [(f.slot_i, f.idx_i)] + ([] if f.unary else
                                                      [(f.slot_j, f.idx_j)]):
                n = idx.shape[1]
                keep = np.broadcast_to((slot < nd)[:, None, None], (E, r, n))
                js.append(np.arange(E * r * n).reshape(E, r, n)[keep])
                jac_rows.append(np.broadcast_to(f.rows[:, :, None], (E, r, n))[keep])
                jac_cols.append(np.broadcast_to(idx[:, None, :], (E, r, n))[keep])
        self._jac = _Pattern((self.n_rows, self.n_x_decided), _cat(jac_rows), _cat(jac_cols),
                             self.sparse)
        start = 0
        self._jac_scatter = []
        for js in jac_src:
            fam = []
            for src in js:
                fam.append((src, self._jac.pos[start:start + src.size]))
                start += src.size
            self._jac_scatter.append(fam)

    def fill(self, X, t, known_velocity=None, jac=False, inputs=None, skip=None):
        """Evaluate every row at ``X`` (see :class:`RowFill`).

        Args:
            X: stacked slot states.
            t: time [s].
            known_velocity: stacked velocities of the known slots (in slot order), or None.
            jac: also fill the Jacobian in the deciding slots' states.
            inputs: also map the rows to the deciding slots' inputs (default: if compiled so).
            skip: a mask over :attr:`families` not to evaluate (their rows keep what the
                buffers held; without inputs only).
        """
        inputs = self._inputs if inputs is None else inputs
        X = np.asarray(X, dtype=float)
        V = self._V
        V[:] = 0.0
        if known_velocity is not None and self.known:
            V[self.n_x_decided:] = known_velocity
        f0 = F = None
        if inputs:
            f0, F = self.fields(X)
            V[:self.n_x_decided] = f0.reshape(-1)[self._state_pad]
        values, const = self._values, self._const
        if jac and self._jac is None:
            self._compile_jac()
        jflat = self._jac.flat if jac else None
        pruning = inputs and self.pruner is not None
        scatters = zip(self.families, self._jac_scatter if jac else [()] * len(self.families),
                       self._in_scatter)
        for q, (f, jsc, isc) in enumerate(scatters):
            if pruning and self.pruned[q]:
                continue                     # in reach only: _pair_fill below
            if skip is not None and skip[q]:
                continue
            b = f.kernel(*f.states(X), t)
            values[f.rows] = b.value
            c = self._rate(b.dt, f.rows) + np.einsum('erk,ek->er', b.jac_i, V[f.idx_i])
            if not f.unary:
                c = c + np.einsum('erk,ek->er', b.jac_j, V[f.idx_j])
            const[f.rows] = c
            sides = [(b.jac_i, f.slot_i)] + ([] if f.unary else [(b.jac_j, f.slot_j)])
            if jac:
                for (J, _), (src, pos) in zip(sides, jsc):
                    jflat[pos] = J.reshape(-1)[src]
            if inputs:
                for (J, slot), (src_a, pos_a, src_g, pos_g) in zip(sides, isc):
                    if not (src_a.size or src_g.size):
                        continue
                    dslot = np.where(slot < len(self.decide), slot, 0)
                    JF = np.einsum('erk,ekm->erm', J, F[dslot, :J.shape[2], :]).reshape(-1)
                    self._A.flat[pos_a] = JF[src_a]
                    self._G.flat[pos_g] = JF[src_g]
        out = RowFill(values, const, f0=f0, F=F)
        if pruning:
            out.pair_rows, out.pair_G = self._pair_fill(X, t, V, F, values, const)
        if jac:
            out.jac = self._jac.matrix()
        if inputs:
            out.A, out.G = self._A.matrix(), self._G.matrix()
        return out

    def evaluate(self, X, t):
        """Every state row's value at ``X`` in the given constraint order (``report_names``);
        NaN for velocity-level rows (see :meth:`record`)."""
        return self.record(X, None, t)

    #: Up to this many rows, :meth:`record` runs on Python floats (measured faster than the
    #: per-family numpy kernels for a handful of rows; ``test/test_layout.py`` compares them).
    FLOAT_ROWS = 16

    def record(self, X, V, t, bulk=None, rows=None, skip=None):
        """What the simulator and the monitor record, in the given constraint order: each
        state row's value and each velocity-level row's tracking residual ``J V + dt``
        (``V``: stacked velocities of the deciding slots, ``None``: NaN for those rows).

        ``bulk``: force the numpy kernels (True) or the float loop (False); default by size.
        ``rows``: layout positions to return instead (in that order), ``skip``: families
        not to evaluate (:meth:`fill`), none of whose rows is in ``rows``.
        """
        if rows is None and skip is None and not (self.n_rows > self.FLOAT_ROWS
                                                  if bulk is None else bulk):
            if self._float_items is None:
                self._float_items = [(c, tuple(self.state_slices[v] for v in c.vehicles))
                                     for c in self.given]
            return self._record_floats(X, V, t)
        rows = self.report if rows is None else rows
        has_rate = bool(np.any(self.order[rows]))
        if not has_rate:
            return self._state_values(np.asarray(X, dtype=float), t, skip)[rows]
        fill = self.fill(X, t, jac=has_rate and V is not None, inputs=False, skip=skip)
        out = fill.values[rows]
        if has_rate:
            rate = (fill.const[rows] + fill.jac[rows] @ np.asarray(V, dtype=float)
                    if V is not None else np.nan)
            out = np.where(self.order[rows] == 0, out, rate)
        return out

    def _state_values(self, X, t, skip=None):
        """Every row's value at ``(X, t)`` into the value buffer (layout order), the families
        of ``skip`` left out: a kernel's ``values`` where it has them (the value alone, from
        ``X`` and the edges' state positions), else its whole batch's."""
        values = self._values
        for q, f in enumerate(self.families):
            if skip is not None and skip[q]:
                continue
            alone = getattr(f.kernel, 'values', None)
            if alone is not None:
                values[f.rows] = alone(X, f.side_i.start,
                                       None if f.unary else f.side_j.start, t)
            else:
                values[f.rows] = f.kernel(*f.states(X), t).value
        return values

    def _record_floats(self, X, V, t):
        """:meth:`record` on Python floats, one constraint's scalar ``evaluate`` at a time."""
        Xl = np.asarray(X, dtype=float).tolist()
        Vl = None if V is None else np.asarray(V, dtype=float).tolist()
        t = float(t)
        out = np.empty(self.n_rows)
        r = 0
        for c, sides in self._float_items:
            ev = c.evaluate(*(Xl[sl] for sl in sides), t) if len(sides) == 2 else \
                c.evaluate(Xl[sides[0]], None, t)
            if c.order == 0:
                out[r:r + c.n_rows] = ev.value
            elif Vl is None:
                out[r:r + c.n_rows] = np.nan
            else:
                for k in range(c.n_rows):
                    rate = ev.dt[k]
                    for jac, sl in zip((ev.jac_i, ev.jac_j), sides):
                        rate += sum(a * b for a, b in zip(jac[k], Vl[sl]))
                    out[r + k] = rate
            r += c.n_rows
        return out

    def predict(self, X, held, known_velocity, dt):
        """The slots' states after ``dt`` [s]: each vehicle's own step map (RK4) under held
        inputs; the deciding vehicles' ``held`` (stacked), the known vehicles' from their
        velocity (``u = W (p' - f0)``, exact for a vehicle that holds its input)."""
        X = np.asarray(X, dtype=float)
        out = X.copy()
        U = self.pad_inputs(np.asarray(held, dtype=float))
        for g in self.model_groups:                   # deciding vehicles, one call per model
            out[g.idx] = rk4_batch(g.model, X[g.idx], U[g.slots, :g.model.n_inputs], dt)
        if known_velocity is None:
            return out                                 # no motion given: assumed at rest
        V = np.asarray(known_velocity, dtype=float)
        for vid in self.known:
            model = self.task.by_id[vid].model
            sl = self.state_slices[vid]
            v = V[sl.start - self.n_x_decided:sl.stop - self.n_x_decided]
            f0, _ = model.vector_fields(X[sl])
            u = model.input_map(X[sl]) @ (v - f0)
            out[sl] = rk4_batch(model, X[sl][None, :], u[None, :], dt)[0]
        return out

    def step_sensitivity(self, X, held, dt, eps=1e-6):
        """``dp+/du``: the sensitivity of each deciding vehicle's RK4 step map to its held
        inputs (forward differences, every vehicle of a model at once), block diagonal
        ``(n_x_decided, n_u)``: dense, or CSR when the layout is sparse."""
        X = np.asarray(X, dtype=float)
        U = self.pad_inputs(np.asarray(held, dtype=float)).copy()
        rows, cols, vals = [], [], []
        for g in self.model_groups:
            m = g.model.n_inputs
            Ug = U[g.slots, :m]
            base = rk4_batch(g.model, X[g.idx], Ug, dt)
            for q in range(m):
                step = eps * np.maximum(1.0, np.abs(Ug[:, q]))
                Up = Ug.copy()
                Up[:, q] += step
                col = (rk4_batch(g.model, X[g.idx], Up, dt) - base) / step[:, None]
                rows.append(g.idx.ravel())
                cols.append(np.repeat(self.input_offset[g.slots] + q, g.idx.shape[1]))
                vals.append(col.ravel())
        rows, cols, vals = (np.concatenate(a) if a else np.zeros(0) for a in (rows, cols, vals))
        shape = (self.n_x_decided, self.n_u)
        if self.sparse:
            return sp.csr_matrix((vals, (rows.astype(int), cols.astype(int))), shape=shape)
        S = np.zeros(shape)
        S[rows.astype(int), cols.astype(int)] = vals
        return S

    def pad_inputs(self, u):
        """Stacked inputs ``u`` as a zero-padded ``(N_d, m_max)`` array."""
        U = self._U
        U[self._input_pad] = u
        return U.reshape(len(self.decide), self.m_max)

    def unpad_states(self, Y):
        """A padded ``(N_d, n_max)`` array back to the stacked deciding states' layout."""
        return Y.reshape(-1)[self._state_pad]

    def unpad_inputs(self, Y):
        """A padded ``(N_d, m_max)`` array back to the stacked inputs' layout."""
        return Y.reshape(-1)[self._input_pad]

    def velocities(self, f0, F, u):
        """Stacked ``p' = f0 + F u`` of the deciding slots (in slot order)."""
        return self.unpad_states(f0 + np.einsum('snm,sm->sn', F, self.pad_inputs(u)))


def _cat(parts):
    """``parts`` concatenated (integer indices; none: an empty array)."""
    return np.concatenate(parts) if parts else np.zeros(0, dtype=int)


@dataclass(frozen=True)
class _RowPlan:
    """What the rows of a layout are, apart from its options, kernels and buffers: their
    order, owners and names, and each family's members, rows and state indices. It depends
    on the task, the constraints and the slots alone, so the layouts of one task over the
    same vehicles (the state layout and a centralized controller's) share one; its arrays
    are read-only."""

    constraints: object         # in layout order (equalities first, stably)
    given_index: np.ndarray     # each one's index in the constraints as given
    counts: np.ndarray          # per constraint (layout order) its rows, and its first row
    first: np.ndarray
    n_eq: int
    order: np.ndarray           # per row, its constraint's order (0: a state row)
    row_owner: np.ndarray       # per row, its constraint's index in ``constraints``
    kinds: tuple
    report: np.ndarray          # layout positions of the rows in the given order
    report_names: tuple
    names: tuple
    families: tuple             # (members, rows, side_i, side_j, slot_i, slot_j) each
    #: what the layouts' pruning derives from it alone (speed bounds, bind radii, the
    #: pairs' index), filled on first need
    cache: dict = field(default_factory=dict, compare=False, repr=False)


def _kept(task, table, constraints, slots, make):
    """``make()``, kept on ``task`` (in its ``table``) per (constraints, slots): what the
    layouts of one task over the same vehicles share is made once."""
    memo = task.__dict__.setdefault(table, {})
    key = (id(constraints), slots)
    hit = memo.get(key)
    if hit is not None and hit[0] is constraints:
        return hit[1]
    made = make()
    memo[key] = (constraints, made)
    return made


def _row_plan(task, constraints, slots, state_offset):
    """The :class:`_RowPlan` of ``constraints`` over ``slots`` (whose states start at
    ``state_offset``), kept on the task like :func:`_grouping`'s pass: half a million pairs'
    rows laid out once, not once per layout."""
    return _kept(task, '_row_plans', constraints, slots,
                 lambda: _lay_out(task, constraints, slots, state_offset))


def _lay_out(task, constraints, slots, state_offset):
    """:func:`_row_plan`'s work."""
    slot_of = {vid: k for k, vid in enumerate(slots)}
    # one pass over the constraints: each one's family (equal batch keys) and slots; the
    # rest is per family (its members share kind, order and rows), in bulk, since a pair
    # family has half a million members
    n_c = len(constraints)
    key_ids, reps, slot_pairs, names_of, (copy_of, copied) = _grouping(
        task, constraints, slots)
    rep_eq = np.array([c.kind == EQUALITY for c in reps], dtype=bool)
    rep_rows = np.array([c.n_rows for c in reps], dtype=np.int64)
    rep_order = np.array([c.order for c in reps], dtype=np.int64)
    if (slot_pairs == -1).any():
        c = constraints[int(np.flatnonzero((slot_pairs == -1).any(axis=1))[0])]
        missing = [v for v in c.vehicles if v not in slot_of]
        raise CoordError(f'{c.name}: vehicle {missing[0]} is neither deciding nor known')

    # rows: equalities first, then inequalities, each in constraint order. Below, each
    # gather through that order or through a family's members is skipped where it is the
    # identity or a slice (the usual case): every copy of a half-million array costs its
    # page faults here
    given_eq = rep_eq[key_ids] if key_ids.size else np.zeros(0, dtype=bool)
    in_order = not np.any(given_eq[1:] & ~given_eq[:-1])
    place_order = (np.arange(n_c) if in_order else
                   np.concatenate([np.flatnonzero(given_eq), np.flatnonzero(~given_eq)]))
    laid = constraints if in_order else Picked(constraints, place_order)
    lay_keys = key_ids if in_order else key_ids[place_order]
    # per constraint (layout order) its row count and first row: arrays, not a dict by
    # name (half a million pairs made two such dicts of ~40 MB each)
    counts = rep_rows[lay_keys] if lay_keys.size else np.zeros(0, dtype=np.int64)
    first = np.zeros(n_c, dtype=np.int64)
    np.cumsum(counts[:-1], out=first[1:])
    r = int(counts.sum())
    single = r == n_c                       # one row each: rows are constraints
    n_eq = int(counts[:int(given_eq.sum())].sum())
    order = (rep_order[lay_keys] if single else np.repeat(rep_order[lay_keys], counts)) \
        if r else np.zeros(0, dtype=np.int64)
    row_owner = np.arange(r) if single else np.repeat(np.arange(len(laid)), counts)
    kinds = (EQUALITY,) * n_eq + (INEQUALITY,) * (r - n_eq)
    if in_order:
        report = np.arange(r)
    else:
        # each given constraint's place in the layout order (equalities first, stably)
        place = np.empty(n_c, dtype=np.int64)
        place[place_order] = np.arange(n_c)
        given_counts = counts[place]
        report = (np.repeat(first[place] - np.concatenate(
            [[0], np.cumsum(given_counts)[:-1]]), given_counts)
            + np.arange(int(given_counts.sum()))).astype(np.int64)
    report_names = names_of(constraints)
    if in_order:
        names = report_names
    else:
        moved = np.empty(r, dtype=object)
        moved[report] = report_names
        names = tuple(moved.tolist())

    # families: the edges with equal batch keys, in the order each first appears
    families = []
    layout_slots = slot_pairs if in_order else slot_pairs[place_order]
    layout_copy = copy_of if in_order else copy_of[place_order]
    seen = None
    if len(reps) <= 16:                     # a few families: a pass each, not a sort
        seen = np.array([np.argmax(lay_keys == k) for k in range(len(reps))], dtype=np.int64)
        if not np.array_equal(lay_keys[seen], np.arange(len(reps))):
            seen = None                     # a key no constraint has
    if seen is None:
        seen = np.unique(lay_keys, return_index=True)[1]
    rank = np.empty(len(reps), dtype=np.int64)
    rank[lay_keys[np.sort(seen)]] = np.arange(seen.size)
    ranked = rank[lay_keys]
    if not lay_keys.size or np.all(ranked[1:] >= ranked[:-1]):
        order_in = None                     # the families lie in runs already
        bounds = np.flatnonzero(np.r_[True, ranked[1:] != ranked[:-1], True]) \
            if lay_keys.size else np.zeros(1, dtype=int)
    else:
        order_in = np.argsort(ranked, kind='stable')
        bounds = np.flatnonzero(np.r_[True, np.diff(ranked[order_in]) != 0, True])
    del ranked
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        ks = np.arange(lo, hi) if order_in is None else order_in[lo:hi]
        run = (slice(int(ks[0]), int(ks[-1]) + 1) if ks[-1] - ks[0] + 1 == ks.size
               else ks)                     # the members' positions: a slice where they run
        copy_k = layout_copy[run]
        if copy_k[0] >= 0 and np.all(copy_k >= 0):
            # a pair family's members: read through its representatives, made only if
            # something asks for one
            members = Copies(laid, ks, copied, copy_k)
        elif isinstance(run, slice):
            members = laid[run]
        else:
            members = tuple(laid[k] for k in ks)
        # every member of a family has the same rows (one batch key)
        n_rows = members[0].n_rows
        rows = (first[run][:, None] if n_rows == 1 else
                first[run][:, None] + np.arange(n_rows)[None, :])
        slots_k = layout_slots[run]
        sides = []
        for side in range(len(members[0].vehicles)):
            slot = np.ascontiguousarray(slots_k[:, side])
            start = state_offset[slot]
            start.flags.writeable = slot.flags.writeable = False
            sides.append((slot, _StateIndex(start, members[0].models[side].n_states)))
        (si, ii), rest = sides[0], sides[1:]
        sj, ij = rest[0] if rest else (None, None)
        rows.flags.writeable = False
        families.append((members, rows, ii, ij, si, sj))
    for a in (place_order, counts, first, order, row_owner, report):
        a.flags.writeable = False
    return _RowPlan(laid, place_order, counts, first, n_eq, order, row_owner, kinds,
                    report, report_names, names, tuple(families))


def _grouping(task, constraints, slots):
    """The pass over every constraint a layout starts with: each one's family (equal batch
    keys: ``(key ids, one member per family)``), its vehicles' slots ``(n, 2)`` (-1 not a
    slot, -2 no second vehicle), a function giving the row names of the constraints in
    an order, and ``(copy of, representatives)``: of which representative each is a renamed
    copy (a pair family's members; -1 for the others). Kept on the task per (constraints,
    slots): the state layout and a controller's layout read the same half a million pairs
    once."""
    return _kept(task, '_groupings', constraints, slots,
                 lambda: _group(task, constraints, slots))


def _group(task, constraints, slots):
    """:func:`_grouping`'s work."""
    slot_of = {vid: k for k, vid in enumerate(slots)}
    get = slot_of.get
    n_c = len(constraints)
    group_of, reps = {}, []
    key_ids = np.empty(n_c, dtype=np.int64)
    slot_pairs = np.empty((n_c, 2), dtype=np.int64)
    copy_of, copied = np.full(n_c, -1, dtype=np.int64), []

    def group(c):
        k = c.batch_key()
        g = group_of.get(k)
        if g is None:
            g = group_of[k] = len(reps)
            reps.append(c)
        return g
    # a pair family of the task's own constraints is read from its arrays, the rest member
    # by member (test_pair_family compares the two)
    spans = task.spans() if constraints is task.constraints else [(0, n_c, None)]
    for lo, hi, family in spans:
        if family is not None:
            shape_group = np.empty(len(family.reps), dtype=np.int64)
            for k in np.argsort(family.first_of_shape()):     # in order of appearance
                shape_group[k] = group(family.reps[k])
            key_ids[lo:hi] = shape_group[family.shape]
            slot = np.array([get(vid, -1) for vid in family.ids], dtype=np.int64)
            slot_pairs[lo:hi, 0] = slot[family.i]
            slot_pairs[lo:hi, 1] = slot[family.j]
            copy_of[lo:hi] = len(copied) + family.shape
            copied.extend(family.reps)
            continue
        part = constraints[lo:hi]
        key_ids[lo:hi] = np.fromiter((group(c) for c in part), np.int64, hi - lo)
        slot_pairs[lo:hi, 0] = np.fromiter((get(c.vehicles[0], -1) for c in part), np.int64,
                                           hi - lo)
        slot_pairs[lo:hi, 1] = np.fromiter((get(c.vehicles[1], -1) if len(c.vehicles) == 2
                                            else -2 for c in part), np.int64, hi - lo)
    names = {}

    def names_of(ordered):
        """Every row name of ``ordered`` (these constraints in some order), in order."""
        k = id(ordered)
        if k not in names or names[k][0] is not ordered:
            out = []
            for lo, hi, family in (spans if ordered is constraints else
                                   [(0, len(ordered), None)]):
                if family is not None:
                    out.extend(family.row_names())
                    continue
                for c in ordered[lo:hi]:
                    if c.row_labels == ('',):
                        out.append(c.name)
                    else:
                        out.extend(c.row_names)
            names[k] = (ordered, tuple(out))
        return names[k][1]
    return key_ids, reps, slot_pairs, names_of, (copy_of, tuple(copied))


def state_layout(task):
    """The rows of every constraint of ``task`` over all its vehicles' states (no inputs,
    sparse), compiled once per task and shared by what reads the task's rows at a state:
    the scenario's check of the initial state, ``coord check``, the simulator's recording.
    Its fill buffers are reused: read a fill before the next one, in one thread."""
    layout = getattr(task, '_state_layout', None)
    if layout is None:
        layout = RowLayout(task, task.constraints, task.ids, inputs=False, sparse=True)
        task._state_layout = layout
    return layout
