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

Sampled equalities (``sample_time = dt > 0``). Inputs are held over a period, so the rate
condition holds only at the sample and a state equality drifts by about ``dt Phi'' / (2 k)``.
With a sample time the state equality rows are instead imposed on the *end* of the held step,
``Phi(p(t + dt)) = exp(-k dt) Phi(p(t))``, linearised around a predictor: the step map of
each vehicle's own model (RK4) under the inputs it held over the last period (``held``; a
known vehicle's from its velocity), ``p+``, and the step map's own sensitivity
``S = dp+/du`` (forward differences of the same RK4 step, which keeps the ``dt^2`` terms that
carry the control near a singular configuration, where ``J F`` vanishes):

    A_d u = A_d u_held + (exp(-k dt) Phi(p, t) - Phi(p+, t + dt)) / dt,   A_d = J(p+) S / dt

one Newton step, repeated ``sample_iterations`` times from the new solution (measured in
``README.md``: ``|Phi| <= 1e-7 m^2`` on the shipped scenarios at ``dt = 0.01``). A trust
region bounds each correction to ``TRUST`` input units along its row.

When it has no solution the inequalities are softened with slack (equalities and input bounds
stay hard; status ``'relaxed'``), then the equalities too (``'degraded'``): the least-violating
motion, with the slack reported per row. If every solver call fails the inputs are the safe
``clip(0, lb, ub)`` and the status says ``'failed'``. Never a silent zero or NaN.
"""
from dataclasses import dataclass
import math
import time
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from coord_ros.core.decomposition import (solve_blocks, solve_relaxing, STATUS_ORDER,
                                          worth_splitting)
from coord_ros.core.layout import _Pattern, RowLayout
from coord_ros.core.qp import QP, resolve
from coord_ros.core.qp.solvers import backend
from coord_ros.core.row_rule import assemble, MotionOptions  # noqa: F401 (API)
from coord_ros.core.system import limit_name

#: Trust region of the sampled-equality correction [input units along each row].
TRUST = 0.5
#: An input change [input units] from the held inputs above which the correction is refined.
REFINE_JUMP = 0.0


@dataclass(frozen=True)
class MotionProblem:
    """The motion QP of one step, before solving (dumpable, testable).

    Its matrices are the compiled layout's buffers: valid until that program's next build.

    Attributes:
        qp: the hard QP over the stacked inputs of ``vehicles``.
        vehicles: ids of the deciding vehicles, in column order.
        columns: id -> slice of its inputs in ``x``.
        eq_names / ineq_names: names of the QP's equality / imposed inequality rows.
        ineq_values: ``g`` of each imposed inequality row at the current state.
        layout: the :class:`~coord_ros.core.layout.RowLayout` it was filled from.
        f0, F: the deciding vehicles' drift and input matrices (zero-padded, slot order).
        build_time: seconds spent building it.
    """

    qp: QP
    vehicles: tuple
    columns: dict
    eq_names: tuple
    ineq_names: tuple
    ineq_values: np.ndarray
    layout: object
    f0: np.ndarray
    F: np.ndarray
    build_time: float = 0.0

    def velocities(self, u):
        """Stacked ``p' = f0 + F u`` of the deciding vehicles."""
        return self.layout.velocities(self.f0, self.F, u)


class Motion(NamedTuple):
    """The generated motion of one step (a named tuple: cheap to make on the hot path).

    Attributes:
        vehicles: ids of the deciding vehicles; ``columns``: id -> slice of its inputs.
        inputs: stacked inputs of ``vehicles``; ``velocities``: stacked ``p'``.
        status: ``'optimal'`` (the hard QP), ``'relaxed'`` (inequalities softened),
            ``'degraded'`` (equalities softened too), or ``'failed'`` (safe inputs).
        slack: row name -> amount by which that row's condition is violated (> 0 only)
            [row units / s].
        equality_residual: ``max_k |rate_k + k Phi_k|`` over the equality rows: how far the
            motion is from the drift-corrected equality condition, in each row's own units
            per second (0 up to round-off when ``status`` is optimal or relaxed).
        imposed: names of the inequality rows in the QP (every row in barrier mode, the active
            ones in Nagumo mode).
        solver: the backend that produced ``inputs`` (``unconstrained`` / ``unique``: the
            follower's closed forms, no solver call); ``solve_time`` its seconds.
        reason: one line for logs and diagnostics.
        nominal: the nominal velocity ``p'_nom`` the step stayed closest to, stacked like
            ``velocities`` (what deadlock detection weighs the motion against).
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
    nominal: object = None

    @property
    def found(self):
        return self.status == 'optimal'

    def input_of(self, vid):
        return self.inputs[self.columns[vid]]


class MotionProgram:
    """The motion QP of ``decide`` (given ``known`` vehicles' motion), compiled once.

    Every step fills the same :class:`~coord_ros.core.layout.RowLayout` and assembles, in
    bulk, the QP of the module docstring in the deciding vehicles' inputs.

    Args:
        task: the :class:`~coord_ros.core.task.Task`.
        decide: ids whose inputs are the QP's variables.
        constraints: the constraints to keep (default: the task's).
        options: :class:`MotionOptions`.
        known: ids of the vehicles whose motion is given (leaders, Theorem 3).
        sparse: build scipy.sparse matrices (default: when the solver would be sparse).
        shares: constraint name -> the share of its allowance it imposes (the reciprocal
            split of a pair row off a tree's edges: 1/2, the partner's velocity given as
            zero); default every row whole.
    """

    def __init__(self, task, decide, constraints=None, options=MotionOptions(), known=(),
                 sparse=None, shares=None):
        n_u = sum(task.by_id[v].model.n_inputs for v in decide)
        self.options = options
        self.solver = resolve(options.solver, n_u)
        if sparse is None:
            sparse = not is_dense(self.solver, n_u)
        self.layout = RowLayout(task, constraints, decide, known, options, inputs=True,
                                sparse=sparse, shares=shares)
        lay = self.layout
        nd, m = len(lay.decide), lay.m_max
        # Hessian blkdiag(F_v' F_v) + eps I: entries (slot, a, b) with a, b < m_slot
        width = lay.n_slot_inputs
        keep = (np.arange(m)[None, :, None] < width[:, None, None]) & (
            np.arange(m)[None, None, :] < width[:, None, None])
        rows = lay.input_offset[:nd, None, None] + np.arange(m)[None, :, None]
        cols = lay.input_offset[:nd, None, None] + np.arange(m)[None, None, :]
        keep = np.broadcast_to(keep, (nd, m, m))
        self._h_src = np.arange(nd * m * m).reshape(nd, m, m)[keep]
        self._H = _Pattern((lay.n_u, lay.n_u), np.broadcast_to(rows, keep.shape)[keep],
                           np.broadcast_to(cols, keep.shape)[keep], sparse)
        self._nom = np.zeros((nd, lay.n_max))
        self._eye = np.eye(m)
        # state equality rows corrected for the zero-order hold (sample_time > 0)
        self._discrete = (np.flatnonzero(lay.order[:lay.n_eq] == 0) if options.sample_time > 0
                          else np.zeros(0, dtype=int))
        self._decay = math.exp(-options.drift_gain * options.sample_time)

    @property
    def columns(self):
        return self.layout.columns

    def build(self, X, t, nominal, known_velocity=None, held=None):
        """The :class:`MotionProblem` at stacked slot states ``X``.

        Args:
            X: the slots' states stacked (``layout.stack(states)``).
            t: time [s].
            nominal: the deciding vehicles' nominal velocity ``p'_nom``, stacked.
            known_velocity: the known vehicles' velocities, stacked.
            held: the deciding vehicles' inputs held over the last period (stacked); with
                ``options.sample_time > 0`` the state equalities are imposed at the end of
                the step (module docstring). ``None``: zero inputs.
        """
        start = time.perf_counter()
        lay, options = self.layout, self.options
        ne = lay.n_eq
        discrete = self._discrete.size > 0
        if discrete:
            dt = options.sample_time
            held = np.zeros(lay.n_u) if held is None else np.asarray(held, dtype=float)
            X_next = lay.predict(X, held, known_velocity, dt)
            nxt = lay.fill(X_next, t + dt, inputs=False, jac=True)
            phi_next = nxt.values[self._discrete].copy()
            A_d = nxt.jac[self._discrete] @ lay.step_sensitivity(X, held, dt) / dt
            A_d = A_d.toarray() if sp.issparse(A_d) else np.asarray(A_d)
        fill = lay.fill(X, t, known_velocity, inputs=True)
        f0, F = fill.f0, fill.F
        nom = self._nom
        nom.reshape(-1)[lay._state_pad] = nominal
        Hb = input_hessians(F, options.regularization * self._eye)
        self._H.flat[self._H.pos] = Hb.reshape(-1)[self._h_src]
        f = lay.unpad_inputs(np.einsum('snm,sn->sm', F, f0 - nom))
        if fill.pair_rows is None:
            G, order, names = fill.G, None, lay.ineq_names
        else:                                   # pruning: the rows in reach after the rest
            G, order, names = self._with_pairs(fill)
        rows = assemble(fill.A, G, fill.values, fill.const, lay.gain, lay.margin, ne,
                        lay.mode, options.active_tol, order)
        A, b = rows.A, rows.b
        if discrete:
            sel = self._discrete
            if sp.issparse(A):
                A = A.tolil()
                A[sel] = A_d
                A = A.tocsc()
            else:
                A[sel] = A_d
            b[sel] = A_d @ held
            target = b[sel] + (self._decay * fill.values[sel] - phi_next) / options.sample_time
            # trust region: the correction may ask for at most TRUST [input units] of extra
            # input along the row (near a singular configuration, where |A_k| -> 0, the
            # second-order drift cannot be cancelled through the first-order channel)
            norm = (np.sqrt(np.asarray(A.multiply(A).sum(axis=1)).ravel()) if sp.issparse(A)
                    else np.sqrt(np.einsum('ij,ij->i', A, A)))[sel]
            bound = TRUST * norm
            b[sel] = b[sel] + np.clip(target - b[sel], -bound, bound)
        if rows.keep is not None:
            names = tuple(n for n, k in zip(names, rows.keep) if k)
        qp = QP(self._H.matrix(), f, A, b.copy(), rows.G, rows.h.copy(), lay.lower, lay.upper)
        #: the problem of the last build (what deadlock detection reads after a step)
        self.problem = MotionProblem(qp, lay.decide, lay.columns, lay.eq_names, names,
                                     rows.values, lay, f0, F, time.perf_counter() - start)
        return self.problem

    def _with_pairs(self, fill):
        """``G``, its rows among the layout's and their names when pruning: the other
        families' rows (``layout.fixed_in``), then the pruned families' edges in reach."""
        lay = self.layout
        rows = fill.pair_rows
        r, c, d = fill.pair_G
        fixed = lay.fixed_in
        shape = (rows.size, lay.n_u)
        if lay.sparse:
            Gp = sp.csc_matrix((d, (r, c)), shape=shape)
            G = sp.vstack([fill.G, Gp], format='csc') if fixed.size else Gp
        else:
            Gp = np.zeros(shape)
            Gp[r, c] = d
            G = np.vstack([fill.G, Gp]) if fixed.size else Gp
        order = np.concatenate([fixed, rows])
        names = lay.fixed_in_names + tuple(lay.names[k] for k in rows)
        return G, order, names

    @property
    def discrete(self):
        """Whether this program corrects state equalities for the zero-order hold."""
        return self._discrete.size > 0

    def step(self, X, t, nominal, known_velocity=None, held=None):
        """Build and solve: the :class:`Motion` at ``X``. With sampled equalities the
        predictor is refined ``options.sample_iterations - 1`` times from the solution."""
        motion = solve_motion(self.build(X, t, nominal, known_velocity, held), self.options)
        motion = motion._replace(nominal=nominal)
        if self.discrete:
            # no held inputs yet (a first step): zero inputs are a poor predictor, refine more
            extra = 2 if held is None else 0
            for _ in range(self.options.sample_iterations - 1 + extra):
                # the linearisation errs by O(|u - u_held|^2 dt^2): refine only after a jump
                if motion.status != 'optimal' or (held is not None and np.max(
                        np.abs(motion.inputs - held), initial=0.0) <= REFINE_JUMP):
                    break
                held = motion.inputs
                motion = solve_motion(self.build(X, t, nominal, known_velocity, held),
                                      self.options)._replace(nominal=nominal)
        return motion


def input_hessians(F, reg):
    """Each deciding vehicle's block of the cost's Hessian, ``F_v' F_v + eps I`` (``F``:
    ``(N, n_max, m_max)`` zero-padded, ``reg``: ``eps I``): the one formula the centralized
    QP and the distributed filter both use (a follower's float step: its model's constant
    ``F'F`` plus the same ``eps I``, or this product on floats)."""
    return np.einsum('snm,snk->smk', F, F) + reg


def is_dense(solver, n=0):
    """Whether a backend takes dense matrices (the layout then fills dense buffers): from the
    backend's own declaration (:mod:`coord_ros.core.qp.solvers`)."""
    return backend(solver, n).dense


def build_motion_problem(task, states, t, decide, constraints, nominal, options,
                         known=None, sparse=None):
    """One-off :class:`MotionProblem` (compiles a :class:`MotionProgram` for this call).

    ``states``: ``{id: p}``; ``nominal``: ``{id: p'_nom}`` of the deciding vehicles;
    ``known``: ``{id: p'}`` of vehicles whose motion is given. Loops should keep a
    :class:`MotionProgram` instead.
    """
    known = known or {}
    program = MotionProgram(task, tuple(decide), constraints, options, tuple(known), sparse)
    lay = program.layout
    X = lay.stack(states)
    kv = (np.concatenate([np.asarray(known[v], dtype=float) for v in lay.known])
          if lay.known else None)
    nom = np.concatenate([np.asarray(nominal[v], dtype=float) for v in lay.decide])
    return program.build(X, t, nom, kv)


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
    """Solve a :class:`MotionProblem` into a :class:`Motion` (hard, then relaxed QPs); with
    ``options.decompose`` block by block (:mod:`coord_ros.core.decomposition`)."""
    qp = problem.qp
    soften = (lambda sub, equalities: relax(sub, equalities, options.slack_weight))
    if options.decompose and worth_splitting(options.solver, qp.n):
        u, status, solver, seconds = solve_blocks(qp, options.solver, soften,
                                                  options.solver_settings)
        return make_motion(problem, u, status, solver, seconds)
    u, level, seconds, solver = solve_relaxing(qp, options.solver, soften,
                                               options.solver_settings)
    return make_motion(problem, u, STATUS_ORDER[level], solver, seconds)


def make_motion(problem, u, status, solver, solve_time):
    """A :class:`Motion` from a solved :class:`MotionProblem`: residuals and slack from ``u``
    (then :func:`assemble_motion`)."""
    qp = problem.qp
    eq_res = float(np.max(np.abs(qp.A @ u - qp.b))) if qp.b.size else 0.0
    viol = (qp.G @ u - qp.h) if qp.h.size else np.zeros(0)
    names = problem.ineq_names
    slack = {names[k]: float(viol[k]) for k in np.flatnonzero(viol > 1e-9)}
    motion = assemble_motion(problem.vehicles, problem.columns, u, problem.velocities(u),
                             status, slack, eq_res, problem.ineq_names, solver, solve_time)
    if status in ('relaxed', 'degraded'):
        limits = _limits_hit(problem, u)
        if limits:
            motion = motion._replace(reason=f'{motion.reason}; at the input limits '
                                            f'{", ".join(limits)}')
    return motion


def _limits_hit(problem, u):
    """Names of the input limits a solution sits on (``'fol.v <= 0.5'``, as ``coord check``
    names them): with the rows, what the relaxed motion could not get past."""
    qp, task = problem.qp, problem.layout.task
    out = []
    for vid in problem.vehicles:
        cols = problem.columns[vid]
        for name, k in zip(task.by_id[vid].model.input_names, range(cols.start, cols.stop)):
            for op, bound in (('<=', qp.ub[k]), ('>=', qp.lb[k])):
                if np.isfinite(bound) and abs(u[k] - bound) <= 1e-7 * max(1.0, abs(bound)):
                    out.append(limit_name(vid, name, op, bound))
    return out


_FOUND = 'admissible motion found'


def assemble_motion(vehicles, columns, u, velocities, status, slack, eq_res, imposed, solver,
                    solve_time, nominal=None):
    """The one place every :class:`Motion` is made (the bulk path above and the follower's
    float path): its reason follows from its status, slack and residual."""
    if status == 'optimal':
        return Motion(vehicles, columns, u, velocities, status, slack, eq_res, imposed,
                      solver, solve_time, _FOUND, nominal)
    if status == 'relaxed':
        reason = ('no motion keeps every inequality; least violation on '
                  + ', '.join(sorted(slack, key=slack.get, reverse=True)[:4]))
    elif status == 'degraded':
        reason = (f'the equality rows cannot all hold (residual {eq_res:.3g}); '
                  f'least-squares motion')
    else:
        reason = 'every QP solve failed; holding the safe inputs clip(0, lb, ub)'
    return Motion(vehicles, columns, u, velocities, status, slack, eq_res, imposed, solver,
                  solve_time, reason, nominal)
