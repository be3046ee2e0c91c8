"""The offline simulator: controller + every vehicle's kinematics, step by step.

Each period ``dt`` the controller (centralized, Theorems 1-2, or the leader-follower tree,
Theorem 3) computes every vehicle's inputs at the current state; the inputs are held for the
period (zero-order hold) while each vehicle's model is integrated by RK4. Every step records
states, inputs, velocities, every constraint row's value, the active set and the solver status.
"""
from dataclasses import dataclass, field
import time

import numpy as np

from coord_ros.core.constraints import EQUALITY
from coord_ros.core.controller import make_controller
from coord_ros.core.integrators import rk4_batch
from coord_ros.core.layout import RowLayout
from coord_ros.core.nominal import PursuitGains
from coord_ros.core.placement import as_dict
from coord_ros.core.progress import goal_report, GOAL_TOLERANCE, nominal_deviation
from coord_ros.core.row_rule import BARRIER

STATUSES = ('optimal', 'relaxed', 'degraded', 'failed')


@dataclass
class Recording:
    """Everything a run recorded, one row per step ``k = 0..K`` (the last row is the final state
    with the inputs the controller would apply there).

    Attributes:
        t: times [s], shape ``(K+1,)``.
        states: stacked ``P``, shape ``(K+1, n_states)``; ``velocities``: applied ``P'``.
        inputs: applied inputs, shape ``(K+1, n_inputs)``.
        values: every constraint row's value, shape ``(K+1, n_rows)``; for velocity-level rows
            (references) the tracking residual ``J p' + dt`` of the applied motion.
        active: rows in the active set, same shape, bool.
        references: reference inputs ``r(t)`` of velocity-level rows, shape ``(K+1, n_rows)``
            (NaN for the other rows).
        status: per vehicle status codes (index into ``STATUSES``), ``(K+1, n_vehicles)``.
        reasons: the last non-optimal reason per vehicle.
        wall_time: seconds the run took.
        nominal: the nominal inputs each step was asked to stay closest to, like ``inputs``
            (NaN where the nominal is a velocity: a follower's pursuit).
        deadlocks: the controller's :class:`~coord_ros.core.deadlock.Deadlock` episodes.
    """

    variables: tuple
    input_names: tuple
    row_names: tuple
    row_kinds: tuple
    row_constraints: tuple
    vehicles: tuple
    t: np.ndarray
    states: np.ndarray
    velocities: np.ndarray
    inputs: np.ndarray
    values: np.ndarray
    active: np.ndarray
    references: np.ndarray
    status: np.ndarray
    reasons: dict
    wall_time: float = 0.0
    steps_done: int = 0
    nominal: np.ndarray = None
    deadlocks: list = field(default_factory=list)

    def violations(self):
        """Per row: the largest positive ``g`` (inequalities) or ``|Phi|`` (equalities)."""
        vals = self.values[:self.steps_done]
        kinds = np.array([k == EQUALITY for k in self.row_kinds])
        if vals.size == 0:
            return np.zeros(len(self.row_names))
        v = np.where(kinds[None, :], np.abs(vals), np.maximum(vals, 0.0))
        return np.nanmax(v, axis=0)

    def feasible_steps(self):
        done = self.status[:self.steps_done]
        return int(np.sum(np.all(done == 0, axis=1)))

    def summary(self, constraints, scenario=None, task=None):
        """The ``summary.json`` content (see the README). ``task`` (or the scenario's) gives
        the goals of :func:`~coord_ros.core.progress.goal_report`."""
        viol = self.violations()
        rows = dict(zip(self.row_names, viol))
        done = self.values[:self.steps_done]
        column = {n: k for k, n in enumerate(self.row_names)}
        per_constraint = [
            constraint_entry(c, rows, done[:, [column[n] for n in c.row_names]]
                             if done.size else None) for c in constraints]
        counts = {s: int(np.sum(self.status[:self.steps_done] == k))
                  for k, s in enumerate(STATUSES)}
        # beside each status that is not optimal: the largest equality residual and
        # inequality violation over the steps with that status and the steps right after
        # them (where the motion decided then shows), to weigh the status by its size
        is_eq = np.array([k == EQUALITY for k in self.row_kinds], dtype=bool)
        worst_by_status = {}
        for k, name in enumerate(STATUSES):
            steps = np.any(self.status[:self.steps_done] == k, axis=1)
            if name == 'optimal' or not np.any(steps) or not done.size:
                continue
            after = np.concatenate([[False], steps[:-1]])
            vals = done[steps | after]
            eq = np.abs(vals[:, is_eq]) if np.any(is_eq) else np.zeros((1, 0))
            ineq = np.maximum(vals[:, ~is_eq], 0.0) if np.any(~is_eq) else np.zeros((1, 0))
            worst_by_status[name] = {
                'steps': int(np.sum(steps)),
                'max_equality_residual': float(np.nanmax(eq)) if eq.size else 0.0,
                'max_inequality_violation': float(np.nanmax(ineq)) if ineq.size else 0.0}
        out = {
            'scenario': None if scenario is None else scenario.name,
            'steps': int(self.steps_done),
            'feasible_steps': self.feasible_steps(),
            'max_violation': float(np.max(viol)) if viol.size else 0.0,
            'constraints': per_constraint,
            'status_counts': counts,
            'status_residuals': worst_by_status,
            'reasons': dict(self.reasons),
            'wall_time_s': float(self.wall_time),
        }
        if scenario is not None and scenario.placement is not None:
            out['placement'] = as_dict(scenario.placement)
        seps = [e for e in per_constraint if 'min_distance' in e]
        if seps:
            closest = min(seps, key=lambda e: e['min_distance'])
            out['min_separation'] = {'distance': closest['min_distance'],
                                     'constraint': closest['name'],
                                     'vehicles': closest['vehicles'],
                                     'pairs': len(seps)}
        task = task if task is not None or scenario is None else scenario.task
        tolerance = GOAL_TOLERANCE if scenario is None else scenario.goal_tolerance
        if task is not None:
            out['goals'] = goal_report(task, self.t[:self.steps_done],
                                       self.states[:self.steps_done], tolerance)
        out['deadlocks'] = [d.to_dict() for d in self.deadlocks]
        if self.nominal is not None and task is not None:
            out['nominal_deviation'] = nominal_deviation(
                task, self.inputs[:self.steps_done], self.nominal[:self.steps_done])
        if scenario is not None:
            out.update(dt=scenario.dt, duration=float(self.t[self.steps_done - 1])
                       if self.steps_done else 0.0, mode=scenario.options.mode,
                       graph=scenario.task.graph)
        return out


def constraint_entry(c, violations, values=None):
    """One constraint's ``summary.json`` entry: its rows' largest violations (``violations``,
    row name -> value) and, for an inequality with recorded row values ``values`` ``(K, r)``
    (the values of its rows ``I_ij`` over the run, or just their largest), its smallest
    margin and the constraint's own report (a separation's closest distance)."""
    vals = [violations.get(n, float('nan')) for n in c.row_names]
    entry = {'name': c.name, 'type': c.type_name, 'kind': c.kind, 'units': c.units,
             'vehicles': list(c.vehicles),
             'max_violation': float(max(vals)) if vals else 0.0,
             'rows': {n: float(v) for n, v in zip(c.row_names, vals)}}
    if c.family is not None:
        entry['family'] = c.family
    if c.kind != EQUALITY and values is not None and np.size(values) \
            and not np.all(np.isnan(values)):
        entry['min_margin'] = float(np.nanmin(-np.asarray(values)))
        entry.update(c.report(np.asarray(values)))
    return entry


class Simulator:
    """Steps a task under its controller; state lives here, the mathematics in the core."""

    def __init__(self, task, options, dt, gains=None, substeps=1, commands=None,
                 command_timeout=0.5):
        """``commands``: a :class:`~coord_ros.core.commands.CommandLog` replayed into the
        nominals of its vehicles (``nominal: topic``), a command older than
        ``command_timeout`` [s] counting as zero, as on ROS."""
        self.task = task
        self.commands, self.command_timeout = commands, float(command_timeout)
        self.options = options
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.controller = make_controller(task, options, gains or PursuitGains())
        self.active_tol = options.active_tol + (options.margin if options.mode == BARRIER
                                                else 0.0)
        self.rows = RowLayout(task, task.constraints, task.ids, inputs=False)
        groups = {}
        for v in task.vehicles:
            sl, ul = task.state_slices[v.id], task.input_slices[v.id]
            g = groups.setdefault(v.model.batch_key(), (v.model, [], []))
            g[1].append(range(sl.start, sl.stop))
            g[2].append(range(ul.start, ul.stop))
        self._model_groups = [(m, np.array(s, dtype=int), np.array(u, dtype=int))
                              for m, s, u in groups.values()]
        is_ineq = np.array([k != EQUALITY for k in self.rows.kinds], dtype=bool)
        self._is_ineq = is_ineq[self.rows.report]
        self._refs = list(zip(*self._reference_columns()))

    @classmethod
    def from_scenario(cls, scenario):
        return cls(scenario.task, scenario.options, scenario.dt, scenario.gains,
                   scenario.substeps)

    def advance(self, P, U):
        """Integrate every vehicle over one period with its inputs held (stacked ``U``),
        all vehicles of one model at once."""
        Pn = np.empty_like(P)
        for model, sidx, uidx in self._model_groups:
            Pn[sidx] = rk4_batch(model, P[sidx], U[uidx], self.dt, self.substeps)
        return Pn

    def run(self, n_steps, P0=None, t0=0.0, progress=None):
        """Run ``n_steps`` periods from ``P0`` (default: the initial state).

        Args:
            progress: optional callable ``progress(k)`` called after each step (a tqdm update).

        Returns:
            A :class:`Recording` (``steps_done < n_steps + 1`` if interrupted by Ctrl-C or a
            non-finite state; ``reasons`` then says why).
        """
        task = self.task
        K = int(n_steps) + 1
        rows = [(c, n) for c in task.constraints for n in c.row_names]
        n_rows = len(rows)
        rec = Recording(
            variables=task.variables, input_names=task.input_names,
            row_names=tuple(n for _, n in rows), row_kinds=tuple(c.kind for c, _ in rows),
            row_constraints=tuple(c.name for c, _ in rows), vehicles=task.ids,
            t=np.zeros(K), states=np.zeros((K, task.n_states)),
            velocities=np.zeros((K, task.n_states)), inputs=np.zeros((K, task.n_inputs)),
            values=np.zeros((K, n_rows)), active=np.zeros((K, n_rows), dtype=bool),
            references=np.full((K, n_rows), np.nan),
            status=np.zeros((K, len(task.ids)), dtype=np.int8), reasons={},
            nominal=np.full((K, task.n_inputs), np.nan))
        P = task.initial_state() if P0 is None else np.asarray(P0, dtype=float).copy()
        start = time.perf_counter()
        status_code = {s: k for k, s in enumerate(STATUSES)}
        try:
            for k in range(K):
                t = t0 + k * self.dt
                step = self.controller.control(P, t, self._commanded(P, t))
                rec.t[k] = t
                rec.states[k] = P
                rec.inputs[k] = step.inputs
                rec.velocities[k] = step.velocities
                if step.nominal is not None:
                    rec.nominal[k] = step.nominal
                for idx, (vid, status) in enumerate(zip(task.ids, step.status)):
                    rec.status[k, idx] = status_code[status]
                    if status != 'optimal':
                        rec.reasons[vid] = f't={t:.3f}: {step.reasons[vid]}'
                self._record_rows(rec, k, P, t)
                rec.steps_done = k + 1
                if progress is not None:
                    progress(k)
                if k + 1 < K:
                    P = self.advance(P, rec.inputs[k])
                    if not np.all(np.isfinite(P)):
                        rec.reasons['simulator'] = f't={t:.3f}: the state became non-finite'
                        break
        except KeyboardInterrupt:
            rec.reasons['simulator'] = f'interrupted after {rec.steps_done} steps'
        rec.wall_time = time.perf_counter() - start
        rec.deadlocks = self.controller.deadlock_log()
        return rec

    def _commanded(self, P, t):
        """The nominal inputs at ``(P, t)`` with the replayed commands in (None: the
        scenario's own)."""
        if self.commands is None:
            return None
        from coord_ros.core.commands import overlay
        u, _ = overlay(self.controller.nominal_inputs(P, t), self.task, P,
                       self.commands.latest(t), t, self.command_timeout)
        return u

    def _reference_columns(self):
        """Velocity-level constraints and their first column in the recording."""
        out, cols, col = [], [], 0
        for c in self.task.constraints:
            if c.order != 0:
                out.append(c)
                cols.append(col)
            col += c.n_rows
        return out, cols

    def _record_rows(self, rec, k, P, t):
        values = self.rows.record(P, rec.velocities[k], t)
        rec.values[k] = values
        rec.active[k] = self._is_ineq & (values >= -self.active_tol)
        for c, col in self._refs:
            rec.references[k, col:col + c.n_rows] = c.reference(t)


def simulate(scenario, duration=None, dt=None, progress=None):
    """Run a :class:`~coord_ros.core.scenario.Scenario` (optionally overriding duration, dt)."""
    dt = scenario.dt if dt is None else float(dt)
    duration = scenario.duration if duration is None else float(duration)
    sim = Simulator(scenario.task, scenario.options, dt, scenario.gains, scenario.substeps)
    return sim.run(int(round(duration / dt)), progress=progress)
