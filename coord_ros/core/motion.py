"""Motion generation: the admissible motion closest to a nominal one, as one QP.

The kinematics ``Omega_K p' = T_K`` are kept exactly by writing each deciding vehicle's
motion through its own null space, ``p' = f0(p) + F(p) u`` (``Omega_K F = 0``,
``Omega_K f0 = T_K``): the QP's variables are the inputs ``u``. With ``J_v`` the Jacobian of a
row in vehicle ``v``'s state, a row's rate is ``sum_v J_v p_v' + dt``; for vehicles whose
motion is given (a leader, Theorem 3) ``J_v p_v'`` is a constant. The QP is

    minimise   1/2 sum_v |f0_v + F_v u_v - p'_nom,v|^2 + eps/2 |u|^2
    subject to equality rows     rate = -k Phi               (drift correction)
               inequality rows   rate <= -alpha (g + margin)  (mode 'barrier', every row)
                          or     rate <= 0 where g >= -tol   (mode 'nagumo', Thm 1-3 on chi(P))
               input bounds      lb <= u <= ub

When it has no solution the inequalities are softened with slack (equalities and input bounds
stay hard; status ``'relaxed'``), then the equalities too (``'degraded'``): the least-violating
motion, with the slack reported per row. If every solver call fails the inputs are the safe
``clip(0, lb, ub)`` and the status says ``'failed'``. Never a silent zero or NaN.
"""
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from coord_ros.core.constraints import EQUALITY
from coord_ros.core.qp import QP, resolve, solve

BARRIER = 'barrier'
NAGUMO = 'nagumo'


@dataclass(frozen=True)
class MotionOptions:
    """Settings of the motion QP.

    Attributes:
        mode: ``'barrier'`` (``dg/dt <= -alpha (g + margin)`` on every row) or ``'nagumo'``
            (the paper: ``dg/dt <= 0`` on rows with ``g >= -active_tol``).
        alpha: barrier gain [1/s].
        margin: barrier back-off: rows are driven to ``g <= -margin`` [row units], which absorbs
            the sampling error of a zero-order hold.
        active_tol: Nagumo mode's active-set width [row units].
        drift_gain: ``k`` in ``dPhi/dt = -k Phi`` [1/s].
        slack_weight: weight of the squared slack in the relaxed QP.
        regularization: ``eps``, keeps the Hessian positive definite.
        solver: QP solver name (see :mod:`coord_ros.core.qp.solvers`).
        solver_settings: forwarded to the solver.
    """

    mode: str = BARRIER
    alpha: float = 5.0
    margin: float = 1e-3
    active_tol: float = 1e-3
    drift_gain: float = 5.0
    slack_weight: float = 1e4
    regularization: float = 1e-6
    solver: str = 'auto'
    solver_settings: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.mode not in (BARRIER, NAGUMO):
            raise ValueError(f"mode must be '{BARRIER}' or '{NAGUMO}', got {self.mode!r}")
        for name in ('alpha', 'margin', 'active_tol', 'drift_gain', 'slack_weight',
                     'regularization'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')


@dataclass(frozen=True)
class MotionProblem:
    """The motion QP of one step, before solving (dumpable, testable).

    Attributes:
        qp: the hard QP over the stacked inputs of ``vehicles``.
        vehicles: ids of the deciding vehicles, in column order.
        columns: id -> slice of its inputs in ``x``.
        fields: id -> ``(f0, F)`` at the current state.
        eq_names / ineq_names: names of the QP's equality / inequality rows.
        ineq_values: ``g`` of each inequality row at the current state.
    """

    qp: QP
    vehicles: tuple
    columns: dict
    fields: dict
    eq_names: tuple
    ineq_names: tuple
    ineq_values: np.ndarray

    def velocities(self, u):
        """Stacked ``p' = f0 + F u`` of the deciding vehicles."""
        return np.concatenate([self.fields[v][0] + self.fields[v][1] @ u[self.columns[v]]
                               for v in self.vehicles])


class Motion(NamedTuple):
    """The generated motion of one step (a named tuple: cheap to make on the hot path).

    Attributes:
        vehicles: ids of the deciding vehicles; ``columns``: id -> slice of its inputs.
        inputs: stacked inputs of ``vehicles``; ``velocities``: stacked ``p'``.
        status: ``'optimal'`` (the hard QP), ``'relaxed'`` (inequalities softened),
            ``'degraded'`` (equalities softened too), or ``'failed'`` (safe inputs).
        slack: row name -> amount by which that row's condition is violated (> 0 only).
        equality_residual: ``max |A u - b|`` of the equality rows.
        imposed: names of the inequality rows in the QP.
        solver: the backend that produced ``inputs``; ``solve_time`` its seconds.
        reason: one line for logs and diagnostics.
    """

    vehicles: tuple
    columns: dict
    inputs: np.ndarray
    velocities: np.ndarray
    status: str
    slack: dict
    equality_residual: float
    imposed: tuple
    solver: str
    solve_time: float
    reason: str

    @property
    def found(self):
        return self.status == 'optimal'

    def input_of(self, vid):
        return self.inputs[self.columns[vid]]


def build_motion_problem(task, states, t, decide, constraints, nominal, options,
                         known=None, sparse=None):
    """Assemble the motion QP (see the module docstring).

    All rows are first collected as one Jacobian in the deciding vehicles' stacked state
    (and one in the known vehicles' state), then mapped to inputs by one product with the
    block-diagonal input matrix ``blkdiag(F_v)``: no per-constraint matrix arithmetic.

    Args:
        task: the :class:`~coord_ros.core.task.Task`.
        states: ``{id: p}`` for every vehicle the constraints touch.
        t: time [s].
        decide: ids whose inputs are the QP's variables.
        constraints: the constraints to keep.
        nominal: ``{id: p'_nom}`` for the deciding vehicles.
        options: :class:`MotionOptions`.
        known: ``{id: p'}`` of vehicles whose motion is given (leaders).
        sparse: build scipy.sparse matrices (default: when the solver would be sparse).
    """
    known = known or {}
    columns, fields, offset = {}, {}, {}
    n = ns = 0
    f_ri, f_ci, f_val, f0s, noms, lb, ub = [], [], [], [], [], [], []
    for vid in decide:
        vehicle = task.by_id[vid]
        model = vehicle.model
        f0, F = model.vector_fields(states[vid])
        fields[vid] = (f0, F)
        columns[vid] = slice(n, n + model.n_inputs)
        offset[vid] = ns
        rr, cc = np.nonzero(F)
        f_ri.append(rr + ns)
        f_ci.append(cc + n)
        f_val.append(F[rr, cc])
        f0s.append(f0)
        noms.append(np.asarray(nominal[vid], dtype=float))
        lb.extend(vehicle.input_lower)
        ub.extend(vehicle.input_upper)
        n += model.n_inputs
        ns += model.n_states
    k_off, nk, v_known = {}, 0, []
    for vid, vel in known.items():
        k_off[vid] = nk
        nk += task.by_id[vid].model.n_states
        v_known.append(np.asarray(vel, dtype=float))
    if sparse is None:
        sparse = resolve(options.solver, n) not in ('daqp', 'proxsuite', 'qpsolvers:quadprog',
                                                    'quadprog')
    # one table of rows: Jacobian entries (decided / known), dt, value, kind
    d_ri, d_ci, d_val, k_ri, k_ci, k_val = [], [], [], [], [], []
    dts, values, names, is_eq, gain, margin = [], [], [], [], [], []
    barrier = options.mode == BARRIER
    r = 0
    for c in constraints:
        ev = task.evaluate_states(c, states, t)
        rows = c.n_rows
        for vid, jac in zip(c.vehicles, (ev.jac_i, ev.jac_j)):
            if vid in offset:
                ri, ci, vi, base = d_ri, d_ci, d_val, offset[vid]
            else:
                ri, ci, vi, base = k_ri, k_ci, k_val, k_off[vid]
            width = len(jac[0])
            for k in range(rows):
                ri.extend([r + k] * width)
                ci.extend(range(base, base + width))
                vi.extend(jac[k])
        dts.extend(ev.dt)
        values.extend(ev.value)
        names.extend(c.row_names)
        if c.kind == EQUALITY:
            is_eq.extend([True] * rows)
            gain.extend([options.drift_gain if c.order == 0 else 0.0] * rows)
            margin.extend([0.0] * rows)
        else:
            is_eq.extend([False] * rows)
            gain.extend([options.alpha if barrier else 0.0] * rows)
            margin.extend([options.margin if barrier else 0.0] * rows)
        r += rows
    values = np.asarray(values, dtype=float)
    is_eq = np.asarray(is_eq, dtype=bool)
    cat = (lambda parts, dtype=float: np.concatenate(parts) if parts else np.zeros(0, dtype))
    Fblk = _matrix(cat(f_val), cat(f_ri, int), cat(f_ci, int), (ns, n), sparse)
    f0 = cat(f0s)
    J = _matrix(d_val, d_ri, d_ci, (r, ns), sparse)
    const = np.asarray(dts, dtype=float) + J @ f0
    if nk:
        const = const + _matrix(k_val, k_ri, k_ci, (r, nk), sparse) @ np.concatenate(v_known)
    rhs = -const - np.asarray(gain) * (values + np.asarray(margin))
    keep_in = ~is_eq if barrier else (~is_eq) & (values >= -options.active_tol)
    JF = J @ Fblk
    H = Fblk.T @ Fblk
    f = Fblk.T @ (f0 - cat(noms))
    if sparse:
        JF = JF.tocsr()
        A, G = JF[is_eq].tocsc(), JF[keep_in].tocsc()
        H = (H + options.regularization * sp.identity(n)).tocsc()
    else:
        A, G = JF[is_eq], JF[keep_in]
        H = H + options.regularization * np.eye(n)
    names = np.array(names, dtype=object)
    qp = QP(H, np.asarray(f, dtype=float), A, rhs[is_eq], G, rhs[keep_in],
            np.asarray(lb, dtype=float), np.asarray(ub, dtype=float))
    return MotionProblem(qp, tuple(decide), columns, fields, tuple(names[is_eq]),
                         tuple(names[keep_in]), values[keep_in])


def _matrix(vals, rows, cols, shape, sparse):
    """A matrix from (value, row, column) triplets without duplicates."""
    if sparse:
        return sp.csr_matrix((vals, (rows, cols)), shape=shape)
    out = np.zeros(shape)
    if len(vals):
        out[np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)] = vals
    return out


def _stack(blocks, sparse):
    return sp.vstack(blocks, format='csc') if sparse else np.vstack(blocks)


def _hstack(blocks, sparse):
    return sp.hstack(blocks, format='csc') if sparse else np.hstack(blocks)


def _eye(n, sparse):
    return sp.identity(n, format='csc') if sparse else np.eye(n)


def _zeros(r, c, sparse):
    return sp.csc_matrix((r, c)) if sparse else np.zeros((r, c))


def relax(qp, soften_equalities, weight):
    """The slack-relaxed QP: variables ``[u, s, e]`` with ``G u - s <= h``, ``s >= 0`` and,
    if ``soften_equalities``, ``A u - e = b`` with ``e`` free; cost ``+ weight/2 (|s|^2+|e|^2)``.
    """
    sparse = qp.sparse
    n, mi, me = qp.n, qp.h.size, qp.b.size if soften_equalities else 0
    H = _stack([
        _hstack([qp.H, _zeros(n, mi + me, sparse)], sparse),
        _hstack([_zeros(mi + me, n, sparse), weight * _eye(mi + me, sparse)], sparse),
    ], sparse)
    f = np.concatenate([qp.f, np.zeros(mi + me)])
    G = _hstack([qp.G, -_eye(mi, sparse), _zeros(mi, me, sparse)], sparse)
    A = _hstack([qp.A, _zeros(qp.b.size, mi, sparse),
                 -_eye(me, sparse) if me else _zeros(qp.b.size, 0, sparse)], sparse)
    lb = np.concatenate([qp.lb, np.zeros(mi), np.full(me, -np.inf)])
    ub = np.concatenate([qp.ub, np.full(mi + me, np.inf)])
    return QP(H, f, A, qp.b, G, qp.h, lb, ub)


def solve_motion(problem, options):
    """Solve a :class:`MotionProblem` into a :class:`Motion` (hard, then relaxed QPs)."""
    qp = problem.qp
    n, mi = qp.n, qp.h.size
    total_time = 0.0
    attempts = [('optimal', qp, None), ('relaxed', None, False), ('degraded', None, True)]
    for status, candidate, soften in attempts:
        if candidate is None:
            candidate = relax(qp, soften, options.slack_weight)
        sol = solve(candidate, options.solver, **options.solver_settings)
        total_time += sol.solve_time
        if not sol.found:
            continue
        u = sol.x[:n]
        eq_res = float(np.max(np.abs(qp.A @ u - qp.b))) if qp.b.size else 0.0
        viol = (qp.G @ u - qp.h) if mi else np.zeros(0)
        slack = {name: float(v) for name, v in zip(problem.ineq_names, viol) if v > 1e-9}
        if status == 'optimal':
            reason = 'admissible motion found'
        elif status == 'relaxed':
            reason = ('no motion keeps every inequality; least violation on '
                      + ', '.join(sorted(slack, key=slack.get, reverse=True)[:4]))
        else:
            reason = (f'the equality rows cannot all hold (residual {eq_res:.3g}); '
                      f'least-squares motion')
        return Motion(problem.vehicles, problem.columns, u, problem.velocities(u), status,
                      slack, eq_res, problem.ineq_names, sol.solver, total_time, reason)
    u = np.clip(np.zeros(n), qp.lb, qp.ub)
    return Motion(problem.vehicles, problem.columns, u, problem.velocities(u), 'failed', {},
                  float(np.max(np.abs(qp.A @ u - qp.b))) if qp.b.size else 0.0,
                  problem.ineq_names, resolve(options.solver, n), total_time,
                  'every QP solve failed; holding the safe inputs clip(0, lb, ub)')
