"""One follower's per-period problem (Theorem 3) on the hot path.

The motion QP of :class:`~coord_ros.core.motion.MotionProgram` for one deciding vehicle whose
leader's motion is given, on the same compiled :class:`~coord_ros.core.layout.RowLayout`
(same rows, order, names, gains and margins). For its handful of rows the layout is filled on
Python floats (each constraint's scalar ``evaluate``), which beats numpy's per-call overhead,
and DAQP is called directly on preallocated arrays (``BENCHMARKS.md``: the generic wrapper
alone would cost more than the step). ``test/test_layout.py`` compares this path with the bulk
path on every constraint family and model.

When DAQP finds no solution (an infeasible or singular step) the step falls back to the bulk
path, which relaxes the problem and reports slack (:func:`~.motion.solve_motion`).
"""
import math
from operator import mul
import time

import numpy as np

from coord_ros.core.motion import assemble_motion, BARRIER, MotionProgram

_BIG = 1e30


class FollowerProgram:
    """``step(states, leader_velocity, t, nominal=None) -> Motion`` for vehicle ``vid``.

    It remembers the inputs it returned last (``held``, the predictor of sampled equalities,
    see :mod:`coord_ros.core.motion`); :meth:`reset` forgets them.

    Args:
        task: the :class:`~coord_ros.core.task.Task`.
        vid: the deciding vehicle (a follower, or a root with no leader).
        options: :class:`~coord_ros.core.motion.MotionOptions`.
        nominal: ``nominal(p, p_leader, v_leader, t) -> p'_nom`` (a list or array), used when
            a step is given no nominal input of its own.
    """

    def __init__(self, task, vid, options, nominal):
        self.task, self.vid, self.options, self.nominal = task, vid, options, nominal
        vehicle = task.by_id[vid]
        self.model = vehicle.model
        self.leader = vehicle.leader
        self.constraints = task.responsible(vid)
        known = (self.leader,) if self.leader is not None else ()
        self.program = MotionProgram(task, (vid,), self.constraints, options, known,
                                     sparse=False)
        lay = self.layout = self.program.layout
        self.row_names = lay.names
        self.ineq_names = lay.ineq_names
        from coord_ros.core.qp.solvers import BACKENDS
        self._direct = options.solver in ('auto', 'daqp') and 'daqp' in BACKENDS
        self._items = []          # (constraint, own is first, unary), layout order
        for c in lay.constraints:
            self._items.append((c, c.vehicles[0] == vid, len(c.vehicles) == 1))
        m = self.model.n_inputs
        rows = lay.n_rows
        self._m = m
        self._lower = np.concatenate([np.clip(vehicle.input_lower, -_BIG, _BIG),
                                      np.full(rows, -_BIG)])
        self._upper = np.concatenate([np.clip(vehicle.input_upper, -_BIG, _BIG),
                                      np.zeros(rows)])
        self._sense = np.zeros(m + rows, dtype=np.int32)
        self._sense[m:m + lay.n_eq] = 5
        self._reg = options.regularization * np.eye(m)
        self._columns = {vid: slice(0, m)}
        self._vehicles = (vid,)
        self._nagumo_tol = -options.active_tol
        self._nagumo = options.mode != BARRIER
        self._n_eq = lay.n_eq
        self._rows = rows
        self._drift_free = getattr(self.model, 'drift_free', False)
        gram = getattr(self.model, 'constant_gram', None)
        self._gram = None if gram is None else np.asarray(gram) + self._reg
        self._hinv = None if gram is None else np.linalg.inv(self._gram).tolist()
        self._lb, self._ub = list(vehicle.input_lower), list(vehicle.input_upper)
        self._square = lay.n_eq == rows == m and m <= 4
        self._gain = lay.gain.tolist()
        self._gm = (lay.gain * lay.margin).tolist()
        self._upper_rows = self._upper[m:]
        self._lower_rows = self._lower[m:]
        self._n = self.model.n_states
        #: the inputs this vehicle held over the last period (the sampled-equality predictor)
        self.held = None
        # with state equalities and a sample time the step takes the bulk path, where the
        # zero-order-hold correction lives (motion.MotionProgram.build)
        self._discrete = self.program.discrete
        self._array = np.array
        self._f_of = np.array
        if self._direct:
            import daqp
            self._solve = daqp.solve

    def __call__(self, states, leader_velocity, t, nominal=None):
        """The motion of this step; ``nominal`` (the vehicle's nominal inputs ``u_nom``, in
        its model's input order) overrides the program's nominal for this step."""
        # Python floats throughout: arithmetic on numpy scalars costs several times more
        p = states[self.vid].tolist()
        leader = self.leader
        p_leader = states[leader].tolist() if leader is not None else None
        f0l, Ft = self.model.vector_fields_floats(p)
        lvl = leader_velocity.tolist() if leader is not None else None
        if nominal is not None:
            u = [float(v) for v in nominal]
            nom = [sum(map(mul, row, u)) for row in zip(*Ft)]
            if f0l is not None:
                nom = [a + b for a, b in zip(nom, f0l)]
        else:
            nom = self.nominal(p, p_leader, lvl, t)
        if not self._direct or self._rows == 0 or self._discrete:
            return self.bulk(states, leader_velocity, t, nom)
        t = float(t)
        # Row k on Python floats:  G_k = J_own,k F,  rhs_k = -(dt_k + J_own,k f0
        # + J_leader,k p_leader') - gain_k (g_k + margin_k); for DAQP both are divided by
        # s_k = |G_k| (unit rows: its tolerances are absolute, see qp.backend.row_scale).
        G_rows, upper, lower = [], self._upper_rows, self._lower_rows
        gains, gm = self._gain, self._gm
        nagumo, tol, n_eq = self._nagumo, self._nagumo_tol, self._n_eq
        active = []
        r = 0
        for c, first, unary in self._items:
            if unary:
                ev = c.evaluate(p, None, t)
                own, other = ev.jac_i, None
            elif first:
                ev = c.evaluate(p, p_leader, t)
                own, other = ev.jac_i, ev.jac_j
            else:
                ev = c.evaluate(p_leader, p, t)
                own, other = ev.jac_j, ev.jac_i
            dts = ev.dt
            for k, value in enumerate(ev.value):
                jo = own[k]
                g = [sum(map(mul, jo, col)) for col in Ft]
                const = dts[k]
                if f0l is not None:
                    const += sum(map(mul, jo, f0l))
                if other is not None:
                    const += sum(map(mul, other[k], lvl))
                G_rows.append(g)
                rhs = -const - gains[r] * value - gm[r]
                if r < n_eq:
                    lower[r] = rhs
                elif nagumo:
                    if value < tol:
                        rhs = _BIG
                    else:
                        active.append(r - n_eq)
                upper[r] = rhs
                r += 1
        # f = F' (f0 - p'_nom)
        if f0l is None:
            fl = [-sum(map(mul, col, nom)) for col in Ft]
        else:
            d = [a - b for a, b in zip(f0l, nom)]
            fl = [sum(map(mul, col, d)) for col in Ft]
        start = time.perf_counter()
        if self._square:
            # as many equality rows as inputs and nothing else: one point is admissible
            xs, solver = _solve_square(G_rows, lower[:n_eq]), 'unique'
            if xs is not None and not all(lo <= v <= hi for lo, v, hi in
                                          zip(self._lb, xs, self._ub)):
                xs = None
        elif self._hinv is not None and not n_eq:
            # the unconstrained minimiser -H^-1 f, when it keeps every row and bound, is the
            # QP's solution (a convex QP): no solver call needed
            xs, solver = self._unconstrained(fl, G_rows), 'unconstrained'
        else:
            xs = None
        if xs is not None:
            x = self._array(xs)
        else:
            # unit rows for DAQP (the raw rows stay in G_rows for the residual below)
            scaled = []
            for k, g in enumerate(G_rows):
                inv = 1.0 / max(math.hypot(*g), 1e-12)
                scaled.append([v * inv for v in g])
                if k < n_eq:
                    lower[k] *= inv
                if upper[k] < _BIG:
                    upper[k] *= inv
            H = self._gram if self._gram is not None else self._hessian(Ft)
            x, _, flag, _ = self._solve(H, self._f_of(fl), self._array(scaled), self._upper,
                                        self._lower, self._sense)
            for k, g in enumerate(G_rows):        # back to raw units for the residual
                s = math.hypot(*g)
                if k < n_eq:
                    lower[k] = lower[k] * max(s, 1e-12)
            xs, solver = x.tolist(), 'daqp'
            if flag < 1 or not all(map(math.isfinite, xs)):
                return self.bulk(states, leader_velocity, t, nom)
        elapsed = time.perf_counter() - start
        res = 0.0
        if n_eq:
            res = max(abs(sum(map(mul, G_rows[k], xs)) - lower[k]) for k in range(n_eq))
        imposed = (self.ineq_names if not nagumo
                   else tuple(self.ineq_names[k] for k in active))
        vel = [sum(map(mul, row, xs)) for row in zip(*Ft)]
        if f0l is not None:
            vel = [a + b for a, b in zip(vel, f0l)]
        self.held = x
        return assemble_motion(self._vehicles, self._columns, x, self._array(vel), 'optimal',
                               {}, res, imposed, solver, elapsed)

    def _unconstrained(self, fl, G_rows):
        """``u = -H^-1 f`` (constant ``H``) when it keeps the input bounds and every row,
        else ``None``."""
        u = [-sum(map(mul, row, fl)) for row in self._hinv]
        if not all(lo <= v <= hi for lo, v, hi in zip(self._lb, u, self._ub)):
            return None
        upper = self._upper_rows
        for k, g in enumerate(G_rows):
            if sum(map(mul, g, u)) > upper[k]:
                return None
        return u if all(map(math.isfinite, u)) else None

    def _hessian(self, Ft):
        return np.array([[sum(map(mul, a, b)) for b in Ft] for a in Ft]) + self._reg

    def bulk(self, states, leader_velocity, t, nom):
        """The general path on the same layout: numpy fill, solver by name, relaxation."""
        lay = self.layout
        X = lay.stack(states)
        kv = None if self.leader is None else np.asarray(leader_velocity, dtype=float)
        motion = self.program.step(X, t, np.asarray(nom, dtype=float), kv, self.held)
        self.held = motion.inputs
        return motion

    def reset(self):
        """Forget the inputs held over the last period (a new run)."""
        self.held = None

    generic = bulk


def _solve_square(rows, rhs):
    """``x`` with ``rows x = rhs`` for a small square system on floats (Gaussian elimination
    with partial pivoting), or ``None`` when it is (nearly) singular."""
    n = len(rows)
    a = [list(r) + [b] for r, b in zip(rows, rhs)]
    scale = max(max(abs(v) for v in r[:n]) for r in a) or 1.0
    for k in range(n):
        piv = max(range(k, n), key=lambda i: abs(a[i][k]))
        if abs(a[piv][k]) <= 1e-10 * scale:
            return None
        a[k], a[piv] = a[piv], a[k]
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            if f:
                a[i] = [x - f * y for x, y in zip(a[i], a[k])]
    x = [0.0] * n
    for k in range(n - 1, -1, -1):
        x[k] = (a[k][n] - sum(a[k][j] * x[j] for j in range(k + 1, n))) / a[k][k]
    return x if all(map(math.isfinite, x)) else None
