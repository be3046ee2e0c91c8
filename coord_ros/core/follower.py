"""One follower's per-period problem (Theorem 3) on the hot path.

The same QP as :func:`coord_ros.core.motion.build_motion_problem` for one deciding vehicle
whose leader's motion is given, but with every array preallocated once and DAQP called
directly (``../shared/notes/measured-here.md``: the generic ``qpsolvers`` wrapper alone costs
more than the whole step budget). Rows keep a fixed layout, so no per-step allocation of
names: in Nagumo mode inactive rows get an infinite bound instead of being removed.

When DAQP finds no solution (an infeasible or singular step) the step falls back to the
generic path, which relaxes the problem and reports slack (:func:`~.motion.solve_motion`).
"""
import math
from operator import mul
import time

import numpy as np

from coord_ros.core.constraints import EQUALITY
from coord_ros.core.motion import BARRIER, build_motion_problem, Motion, solve_motion

_BIG = 1e30


class FollowerProgram:
    """``step(states, leader_velocity, t) -> Motion`` for vehicle ``vid`` of a task.

    Args:
        task: the :class:`~coord_ros.core.task.Task`.
        vid: the deciding vehicle (a follower, or a root with no leader).
        options: :class:`~coord_ros.core.motion.MotionOptions`.
        nominal: ``nominal(p, p_leader, v_leader, t) -> p'_nom`` (a list or array).
    """

    def __init__(self, task, vid, options, nominal):
        self.task, self.vid, self.options, self.nominal = task, vid, options, nominal
        vehicle = task.by_id[vid]
        self.model = vehicle.model
        self.leader = vehicle.leader
        self.constraints = task.responsible(vid)
        self._direct = options.solver in ('auto', 'daqp')
        self._items = []          # (constraint, own is first)
        kgain, marg, is_eq, names = [], [], [], []
        for c in self.constraints:
            self._items.append((c, c.vehicles[0] == vid))
            for name in c.row_names:
                names.append(name)
                if c.kind == EQUALITY:
                    is_eq.append(True)
                    kgain.append(options.drift_gain if c.order == 0 else 0.0)
                    marg.append(0.0)
                else:
                    is_eq.append(False)
                    barrier = options.mode == BARRIER
                    kgain.append(options.alpha if barrier else 0.0)
                    marg.append(options.margin if barrier else 0.0)
        m = self.model.n_inputs
        self.row_names = tuple(names)
        self.ineq_names = tuple(n for n, e in zip(names, is_eq) if not e)
        self._eq = np.array(is_eq, dtype=bool)
        rows = len(names)
        self._lower = np.concatenate([np.clip(vehicle.input_lower, -_BIG, _BIG),
                                      np.full(rows, -_BIG)])
        self._upper = np.concatenate([np.clip(vehicle.input_upper, -_BIG, _BIG),
                                      np.zeros(rows)])
        self._sense = np.zeros(m + rows, dtype=np.int32)
        self._sense[m:][self._eq] = 5
        self._reg = options.regularization * np.eye(m)
        self._columns = {vid: slice(0, m)}
        self._nagumo_tol = options.active_tol
        self._nagumo = options.mode != BARRIER
        self._has_eq = bool(np.any(self._eq))
        self._rows = rows
        self._drift_free = getattr(self.model, 'drift_free', False)
        gram = getattr(self.model, 'constant_gram', None)
        self._gram = None if gram is None else np.asarray(gram) + self._reg
        self._kgain, self._margin, self._is_eq = kgain, marg, is_eq   # per row, as floats
        self._upper_rows = self._upper[m:]
        self._lower_rows = self._lower[m:]
        if self._direct:
            import daqp
            self._solve = daqp.solve

    def __call__(self, states, leader_velocity, t):
        p = states[self.vid]
        leader = self.leader
        p_leader = states[leader] if leader is not None else None
        f0, F = self.model.vector_fields(p)
        nom = self.nominal(p, p_leader, leader_velocity, t)
        if not self._direct or self._rows == 0:
            return self.generic(states, leader_velocity, t, nom)
        # Rows are built on Python floats: for a handful of rows this beats numpy's per-call
        # overhead. Row k:  G_k = J_own,k F / s_k,  rhs_k = (-(dt_k + J_own,k f0
        # + J_leader,k p_leader') - gain_k (g_k + margin_k)) / s_k  with s_k = |J_own,k F|
        # (unit rows: DAQP's tolerances are absolute, see qp.solvers.row_scale).
        Ft = F.T.tolist()
        f0l = None if self._drift_free else f0.tolist()
        lvl = leader_velocity.tolist() if leader is not None else None
        G_rows, upper, lower = [], self._upper_rows, self._lower_rows
        gains, margins, is_eq = self._kgain, self._margin, self._is_eq
        nagumo, tol = self._nagumo, -self._nagumo_tol
        r = 0
        for c, first in self._items:
            if len(c.vehicles) == 1:
                ev = c.evaluate(p, None, t)
                own, other = ev.jac_i, None
            elif first:
                ev = c.evaluate(p, p_leader, t)
                own, other = ev.jac_i, ev.jac_j
            else:
                ev = c.evaluate(p_leader, p, t)
                own, other = ev.jac_j, ev.jac_i
            for k, value in enumerate(ev.value):
                jo = own[k]
                g = [sum(map(mul, jo, col)) for col in Ft]
                const = ev.dt[k]
                if f0l is not None:
                    const += sum(map(mul, jo, f0l))
                if other is not None:
                    const += sum(map(mul, other[k], lvl))
                inv = 1.0 / max(math.hypot(*g), 1e-12)
                G_rows.append([v * inv for v in g])
                rhs = (-const - gains[r] * (value + margins[r])) * inv
                if is_eq[r]:
                    lower[r] = rhs
                elif nagumo and value < tol:
                    rhs = _BIG
                upper[r] = rhs
                r += 1
        G = np.array(G_rows)
        H = self._gram if self._gram is not None else F.T @ F + self._reg
        f = F.T @ (f0 - np.asarray(nom)) if not self._drift_free else -(F.T @ np.asarray(nom))
        start = time.perf_counter()
        x, _, flag, _ = self._solve(H, f, G, self._upper, self._lower, self._sense)
        elapsed = time.perf_counter() - start
        if flag < 1 or not (math.isfinite(x[0]) and math.isfinite(x[-1])):
            return self.generic(states, leader_velocity, t, nom)
        res = (float(np.max(np.abs(G[self._eq] @ x - self._lower_rows[self._eq])))
               if self._has_eq else 0.0)
        imposed = self.ineq_names
        velocity = F @ x if self._drift_free else f0 + F @ x
        return Motion((self.vid,), self._columns, x, velocity, 'optimal', {}, res, imposed,
                      'daqp', elapsed, 'admissible motion found')

    def generic(self, states, leader_velocity, t, nom):
        """The general path: build the named QP and solve it (with relaxation if needed)."""
        known = {self.leader: np.asarray(leader_velocity, dtype=float)} if self.leader else None
        problem = build_motion_problem(self.task, states, t, (self.vid,), self.constraints,
                                       {self.vid: np.asarray(nom, dtype=float)}, self.options,
                                       known)
        return solve_motion(problem, self.options)
