"""The distributed filter: each vehicle its own small QP over its own inputs.

For an undirected task whose constraints are all inequalities (separation between pairs and
other pairwise or one-vehicle rows), the centralized motion QP (:mod:`coord_ros.core.motion`)
couples vehicles only through pair rows

    J_i p_i' + J_j p_j' + dt  <=  b = -alpha (g + margin)        (barrier; Nagumo: b = 0).

The reciprocal split of Wang, Ames and Egerstedt (*Safety barrier certificates for
collisions-free multirobot systems*, 2017) gives each side half of the allowance,

    J_i p_i' <= (b - dt) / 2,        J_j p_j' <= (b - dt) / 2,

whose sum is the pair row: when every vehicle keeps its own halves, every pair row holds. So
vehicle ``i`` solves, from its own state and its neighbours' states alone,

    minimise 1/2 |f0_i + F_i u_i - p'_nom,i|^2 + eps/2 |u_i|^2
    subject to  J_i F_i u_i <= (b - dt)/2 - J_i f0_i   for each pair row it is in,
                its own one-vehicle rows in full, and  lb_i <= u_i <= ub_i.

It asks for more than the centralized QP (each half is a tighter condition than the sum), so
it is safe but can be more cautious. The pairs come from neighbour pruning
(:mod:`coord_ros.core.pruning`): only pairs that can bind. Every vehicle's QP is solved at once
in bulk (:func:`coord_ros.core.qp.batch.solve_batch`, exact for one or two inputs); a vehicle
whose halves cannot all hold is relaxed on its own (its inequalities softened, status
``relaxed``). An undirected equality couples two vehicles' motions exactly and cannot be
split: such a task needs the centralized coordinator, and this controller says so.

One vehicle's share of the step (:class:`VehicleController`, what its own controller node on
ROS runs) reads only the constraints that name it (:func:`local_task`): its pair rows, its own
rows, and for the deadlock resolution its pairs' time to contact, all of which the bulk step
computes for that vehicle from exactly the same numbers (a test compares both at every step).
"""
import time

import numpy as np

from coord_ros.core.active_set import ACTIVE_TOL
from coord_ros.core.centralized import check_centralized
from coord_ros.core.commands import SettableNominals
from coord_ros.core.constraints import EQUALITY
from coord_ros.core.control_step import ControlStep
from coord_ros.core.deadlock import make_handler, OwnRows, RowNames
from coord_ros.core.errors import CoordError
from coord_ros.core.layout import RowLayout
from coord_ros.core.motion import input_hessians, relax
from coord_ros.core.nominal import make_fleet_nominal, nominal_now
from coord_ros.core.pruning import reach_radius, speed_bound
from coord_ros.core.qp import QP, solve
from coord_ros.core.qp.batch import solve_batch
from coord_ros.core.row_rule import assemble, MotionOptions, SPLIT_SHARE
from coord_ros.core.task import Task, UNDIRECTED

#: Each side's share of a pair row's allowance (the row rule's, trees use it too).
SHARE = SPLIT_SHARE


def check_distributable(task):
    """Raise :class:`CoordError` unless ``task`` can run the distributed filter (undirected,
    inequalities only); the message names the equalities that need the coordinator."""
    if task.graph != UNDIRECTED:
        raise CoordError('distributed: a leader-follower tree is already decided follower by '
                         'follower (Theorem 3); distributed applies to undirected tasks')
    eqs = [c.name for c in task.constraints if c.kind == EQUALITY]
    if eqs:
        raise CoordError(
            f'distributed: {", ".join(eqs[:4])}{" ..." if len(eqs) > 4 else ""} '
            f'{"is an equality" if len(eqs) == 1 else "are equalities"} between vehicles, '
            'which cannot be split between them: this task needs the centralized '
            'coordinator (controller.distributed: false)')


class DistributedStep:
    """What one distributed step decided (stacked in ``task`` order like a
    :class:`~coord_ros.core.motion.Motion`).

    Attributes:
        inputs, velocities: stacked ``u`` and ``p'``.
        status: per vehicle, ``'optimal'`` or ``'relaxed'``; ``reasons``: per id not optimal.
        rows: per vehicle, how many pair halves and own rows it kept.
        seconds: wall time of the whole step; ``per_vehicle``: that over the vehicles.
    """

    __slots__ = ('inputs', 'velocities', 'status', 'reasons', 'rows', 'seconds',
                 'per_vehicle', 'nominal')

    def __init__(self, inputs, velocities, status, reasons, rows, seconds, nominal):
        self.inputs, self.velocities, self.status = inputs, velocities, status
        self.reasons, self.rows, self.seconds = reasons, rows, seconds
        self.per_vehicle = seconds / max(len(status), 1)
        self.nominal = nominal


class DistributedController(SettableNominals):
    """Every vehicle's own QP, solved in bulk (module docstring); the same interface as the
    other controllers (``step``, ``control``, ``check``, ``deadlock_log``, ``reset``)."""

    def __init__(self, task, options=MotionOptions(), decide=None):
        check_distributable(task)
        self.task = task
        self.options = options
        # ``decide``: the vehicles whose QPs are solved (default all; one vehicle's own
        # controller: itself, the others known); P, the nominal and the deadlock handling
        # stay in task order, the layout works in its slot order (decided first)
        decide = tuple(task.ids if decide is None else decide)
        known = tuple(v for v in task.ids if v not in decide)
        self.layout = RowLayout(task, task.constraints, decide, known=known, options=options,
                                inputs=True)
        whole = decide == task.ids
        span = lambda slices, ids: np.concatenate(     # noqa: E731
            [np.arange(slices[v].start, slices[v].stop) for v in ids]).astype(int)
        #: task-order state indices in slot order (None: the same order), the decided
        #: vehicles' input columns and states in task order (None: every vehicle decides)
        self._perm = (None if self.layout.slots == task.ids
                      else span(task.state_slices, self.layout.slots))
        self._cols = None if whole else span(task.input_slices, decide)
        self._states = None if whole else span(task.state_slices, decide)
        self._task_columns = np.array([task.input_slices[v].start for v in decide], dtype=int)
        if self.layout.m_max > 2:
            raise CoordError('distributed: vehicles with more than two inputs are not '
                             'supported yet')
        self._nominal = make_fleet_nominal(task)
        self.deadlock = make_handler(task, options.deadlock)
        self._row_pair = None          # each layout row's vehicle pair, on first use
        self.deadlocks, self.last_nominal, self.held = (), None, None
        lay = self.layout
        n, m = len(lay.decide), lay.m_max
        # each vehicle's rows active at the last step, by layout row (-2 - j: its bound j;
        # -1: none): its QP's warm start
        self._active = np.full((n, 2), -1, dtype=np.int64)
        self._eye = options.regularization * np.eye(m)
        self._nom = np.zeros((n, lay.n_max))
        # the input bounds as rows of each vehicle's QP: u_k <= ub, -u_k <= -lb (finite only)
        lb = np.full((n, m), -np.inf)
        ub = np.full((n, m), np.inf)
        lb.reshape(-1)[lay._input_pad] = lay.lower
        ub.reshape(-1)[lay._input_pad] = lay.upper
        self._lb, self._ub = lb, ub
        eye = np.eye(m)
        self._bound_a = np.concatenate([np.broadcast_to(eye, (n, m, m)),
                                        np.broadcast_to(-eye, (n, m, m))], axis=1)
        self._bound_h = np.concatenate([ub, -lb], axis=1)
        finite = np.isfinite(self._bound_h)
        self._bound_a = np.where(finite[:, :, None], self._bound_a, 0.0)
        self._bound_h = np.where(finite, self._bound_h, 1.0)

    def reset(self):
        self.deadlock.reset()
        self.deadlocks, self.last_nominal, self.held = (), None, None
        self._active[:] = -1

    def deadlock_log(self):
        return self.deadlock.log()

    def nominal_inputs(self, P, t):
        return self._nominal(P, t)

    # the rows of every vehicle's own QP -------------------------------------------------------
    def _rows(self, X, t, f0, F):
        """Each kept half (or own) row: ``(owner slot, a (m,), rhs, layout row)``, stacked;
        assembled by the row rule with each side's share in its gain and rate."""
        lay, options = self.layout, self.options
        nd, m = len(lay.decide), lay.m_max
        owners, A, values, rate, ids, shares = [], [], [], [], [], []
        everyone = self._cols is None      # every vehicle decided here: every slot is
        for f, sel, b in lay.inequality_edges(X, t):
            rows = f.rows[sel]
            sides = [(b.jac_i, f.slot_i[sel])]
            if not f.unary:
                sides.append((b.jac_j, f.slot_j[sel]))
            share = SHARE if len(sides) == 2 else 1.0
            for J, slot in sides:
                n_s = J.shape[2]
                if everyone:                   # every side decided here: rows as they are
                    s = slot

                    def mine(a):
                        return a.reshape((-1,) + a.shape[2:])
                else:
                    dec = slot < nd
                    s = np.where(dec, slot, 0)
                    ok = np.broadcast_to(dec[:, None], rows.shape)

                    def mine(a):
                        return a[ok]
                JF = np.einsum('erk,ekm->erm', J, F[s, :n_s, :m])
                Jf0 = np.einsum('erk,ek->er', J, f0[s, :n_s])
                owners.append(mine(np.broadcast_to(s[:, None], rows.shape)))
                A.append(mine(JF))
                values.append(mine(b.value))
                rate.append(mine(share * b.dt + Jf0))
                ids.append(mine(rows))
                shares.append((share, ids[-1].size))
        if not owners:
            return (np.zeros(0, dtype=np.int64), np.zeros((0, m)), np.zeros(0),
                    np.zeros(0, dtype=np.int64))
        owners, ids = np.concatenate(owners), np.concatenate(ids)
        share = np.repeat(*zip(*shares))
        out = assemble(None, np.concatenate(A), np.concatenate(values), np.concatenate(rate),
                       share * lay.gain[ids], lay.margin[ids], 0, lay.mode,
                       options.active_tol)
        if out.keep is not None:
            owners, ids = owners[out.keep], ids[out.keep]
        return owners, out.G, out.h, ids

    def step(self, P, t, nominal=None):
        """Every vehicle's own QP at ``(P, t)``: a :class:`DistributedStep`."""
        start = time.perf_counter()
        lay = self.layout
        P = np.asarray(P, dtype=float)
        u_all, law, given = nominal_now(nominal, self._nominal, P, t)
        self.last_nominal = u_all
        ask_all = self.deadlock.nominal(P, t, u_all, law, given)
        cols = self._cols
        u_nom = u_all if cols is None else u_all[cols]
        u_ask = u_nom if ask_all is u_all else (ask_all if cols is None else ask_all[cols])
        X = P if self._perm is None else P[self._perm]
        f0, F = lay.fields(X)          # the layout's buffers: nothing below refills them
        nd, m = len(lay.decide), lay.m_max
        p_nom = lay.velocities(f0, F, u_nom)
        p_ask = p_nom if u_ask is u_nom else lay.velocities(f0, F, u_ask)
        nom = self._nom
        nom.reshape(-1)[lay._state_pad] = p_ask
        H = input_hessians(F, self._eye)
        f = np.einsum('snm,sn->sm', F, f0 - nom)
        owner, A, rhs, ids = self._rows(X, t, f0, F)
        counts = np.bincount(owner, minlength=nd)
        k = int(counts.max()) if counts.size else 0
        G = np.zeros((nd, k + 2 * m, m))
        h = np.ones((nd, k + 2 * m))
        order = np.argsort(owner, kind='stable')
        if owner.size:
            o = owner[order]
            first = np.cumsum(counts) - counts
            pos = np.arange(o.size) - first[o]
            G[o, pos] = A[order]
            h[o, pos] = rhs[order]
        G[:, k:] = self._bound_a
        h[:, k:] = self._bound_h
        # which row sits where in each vehicle's QP, by the keys of self._active
        key = np.full((nd, k + 2 * m), -1, dtype=np.int64)
        if owner.size:
            key[o, pos] = ids[order]
        key[:, k:] = -2 - np.arange(2 * m)
        same = (key[:, None, :] == self._active[:, :, None]) & (self._active != -1)[:, :, None]
        warm = np.where(same.any(axis=2), same.argmax(axis=2), -1)
        U, found, active = solve_batch(H, f, G, h, warm=warm, active=True)
        self._active = np.where(active >= 0, np.take_along_axis(key, np.maximum(active, 0),
                                                                axis=1), -1)
        status = np.where(found, 'optimal', 'relaxed').astype(object)
        reasons = {}
        for s in np.flatnonzero(~found):
            U[s] = self._relaxed(H[s], f[s], G[s, :k], h[s, :k], self._lb[s], self._ub[s])
            reasons[lay.decide[s]] = ('its halves of the pair rows cannot all hold within '
                                      'its limits; least violation')
        u = lay.unpad_inputs(U)
        self.held = u
        v = lay.velocities(f0, F, u)
        self.deadlocks = self.deadlock.observe(
            t, self._in_task(p_nom, self._states, self.task.n_states),
            self._in_task(v, self._states, self.task.n_states),
            lambda due: self._own_rows(f, G, h, counts, ids[order]),
            self._in_task(u, cols, self.task.n_inputs))
        return DistributedStep(u, v, tuple(status), reasons, counts,
                               time.perf_counter() - start, u_nom)

    @staticmethod
    def _in_task(x, where, size):
        """The decided vehicles' ``x`` in a task-order vector (zeros for the others)."""
        if where is None:
            return x
        out = np.zeros(size)
        out[where] = x
        return out

    def _relaxed(self, H, f, G, h, lb, ub):
        """One vehicle's QP with its rows ``G u <= h`` softened (its bounds stay hard):
        through DAQP."""
        m = H.shape[0]
        qp = QP(H, f, np.zeros((0, m)), np.zeros(0), G, h, lb, ub)
        sol = solve(relax(qp, False, self.options.slack_weight), 'daqp')
        return sol.x[:m] if sol.found else np.clip(np.zeros(m), lb, ub)

    def _own_rows(self, f, G, h, counts, ids):
        """Every vehicle's kept rows (owner order) as :class:`~coord_ros.core.deadlock.
        OwnRows` over the task's input columns, for deadlock detection; built only when a
        vehicle has been held for a window."""
        lay = self.layout
        n_u, cols = self.task.n_inputs, self._cols
        if self._row_pair is None:        # each layout row's pair in the handler's crowd
            rv = self.deadlock.row_vehicles
            rv = self.deadlock.row_vehicles = rv() if callable(rv) else rv
            pairs = np.array([rv.get(n, (-1, -1)) for n in lay.names], dtype=int)
            self._row_pair = pairs.reshape(-1, 2)
        names = RowNames(lay.names, ids, self._row_pair[ids, 0], self._row_pair[ids, 1])
        k = int(counts.max()) if counts.size else 0
        return OwnRows(G[:, :k], h[:, :k], counts, self._task_columns, lay.n_slot_inputs,
                       self._in_task(lay.unpad_inputs(f), cols, n_u), names)

    def control(self, P, t, nominal=None):
        """The :class:`~coord_ros.core.controller.ControlStep` at ``(P, t)``."""
        s = self.step(P, t, nominal)
        return ControlStep(s.inputs, s.velocities, s.status, s.reasons, {'distributed': s},
                           self.last_nominal, self.deadlocks)

    def check(self, P, t=0.0, method='exact', active_tol=None, limits=True):
        """Feasibility as the centralized test decides it (Theorem 2 on all rows)."""
        return {'all vehicles': check_centralized(self.task, P, t, method,
                                                  ACTIVE_TOL if active_tol is None
                                                  else active_tol, limits)}


def local_task(task, vid):
    """The part of ``task`` that vehicle ``vid``'s own QP reads: the constraints that name it,
    and the vehicles they name (``vid`` and its *partners*, in task order)."""
    if vid not in task.by_id:
        raise CoordError(f'vehicle {vid!r} is not in the task (vehicles: '
                         f'{", ".join(task.ids)})')
    constraints = tuple(c for c in task.constraints if vid in c.vehicles)
    named = {v for c in constraints for v in c.vehicles} | {vid}
    return Task([v for v in task.vehicles if v.id in named], constraints, task.graph)


def listen_floor(task, vid, options=MotionOptions()):
    """The smallest distance [m] within which vehicle ``vid`` must hear a partner for its own
    QP to be what the bulk step gives it: the largest reach radius of its pair rows
    (:func:`~coord_ros.core.pruning.reach_radius`: the bind radius, plus the refresh
    interval's travel), ``inf`` where a speed bound is unknown. A partner farther than this
    (counting how far it can have moved since last heard) has no row that binds."""
    return listen_floors(task, options, (vid,))[vid]


def listen_floors(task, options=MotionOptions(), vehicles=None):
    """:func:`listen_floor` of every vehicle (or of ``vehicles``), in one pass over the pair
    rows: each family's reach radii at once, as the layout's pruning computes them."""
    ids = task.ids if vehicles is None else tuple(vehicles)
    wanted = set(ids)
    index = {v: k for k, v in enumerate(task.ids)}
    floor = np.zeros(len(task.ids))
    families = {}
    for c in task.constraints:
        if len(c.vehicles) != 2 or wanted.isdisjoint(c.vehicles):
            continue
        if getattr(type(c), 'prunable', False):
            families.setdefault(type(c), []).append(c)
        else:                            # a pair row without a bind radius: always heard
            floor[[index[v] for v in c.vehicles]] = np.inf
    speed = np.array([speed_bound(v) for v in task.vehicles])
    for kind, members in families.items():
        ends = np.array([[index[v] for v in c.vehicles] for c in members], dtype=int)
        closing = speed[ends[:, 0]] + speed[ends[:, 1]]
        reach = reach_radius(np.asarray(kind.bind_radii(members, closing, options), float),
                             closing, options.prune_refresh)
        np.maximum.at(floor, ends[:, 0], reach)
        np.maximum.at(floor, ends[:, 1], reach)
    return {v: float(floor[index[v]]) for v in ids}


class VehicleController:
    """One vehicle's share of the distributed step: a :class:`DistributedController` over its
    :func:`local_task` that decides this vehicle alone (the partners are known states), with
    the same rows, kernels and deadlock resolution as the bulk step; its cost grows with the
    pairs in reach, not with the fleet. ``P`` is the local task's stacked state
    (:attr:`task`'s order)."""

    def __init__(self, task, vid, options=MotionOptions()):
        check_distributable(task)
        self.vid = vid
        self.task = local_task(task, vid)
        # its QP alone: the partners are known states, not decided
        self.controller = DistributedController(self.task, options, decide=(vid,))
        self.partners = tuple(v for v in self.task.ids if v != vid)

    def reset(self):
        self.controller.reset()

    def set_goal(self, vid, goal, tolerance):
        """Drive ``vid`` (this vehicle or a partner) to ``goal`` from now on
        (:func:`coord_ros.core.commands.with_goal`, whose :class:`CoordError` it raises)."""
        from coord_ros.core.commands import with_goal
        self.task = with_goal(self.task, vid, goal, tolerance)
        self.controller.set_nominals(self.task)

    def step(self, P, t, nominal=None):
        """``(u, status, reason, step)``: this vehicle's inputs at the local state ``(P, t)``,
        its status (``optimal``/``relaxed``), the reason when not optimal, and the whole
        :class:`DistributedStep`. ``nominal``: the local task's nominal inputs (default: the
        scenario's; with commands from outside, :func:`coord_ros.core.commands.overlay`)."""
        s = self.controller.step(P, t, nominal)
        return s.inputs, s.status[0], s.reasons.get(self.vid, 'admissible motion found'), s
