"""The offline simulator: controller + every vehicle's kinematics, step by step.

Each period ``dt`` the controller (centralized, Theorems 1-2, or the leader-follower tree,
Theorem 3) computes every vehicle's inputs at the current state; the inputs are held for the
period (zero-order hold) while each vehicle's model is integrated by RK4. Every step records
states, inputs, velocities, every constraint row's value, the active set and the solver status.
"""
from dataclasses import dataclass, field
import time

import numpy as np

from coord_ros.core.constraints import EQUALITY, INEQUALITY
from coord_ros.core.controller import make_controller
from coord_ros.core.integrators import rk4_batch
from coord_ros.core.layout import state_layout
from coord_ros.core.nominal import PursuitGains
from coord_ros.core.pair_family import Constraints
from coord_ros.core.placement import as_dict
from coord_ros.core.progress import goal_report, GOAL_TOLERANCE, nominal_deviation
from coord_ros.core.recording import RowRecorder
from coord_ros.core.row_rule import BARRIER

STATUSES = ('optimal', 'relaxed', 'degraded', 'failed')

#: a row's kind by ``is_eq`` (0, 1): a fleet's half a million kinds in one gather, where a
#: tuple of them took 0.03-0.06 s of every run before its first step
_KINDS = np.array([INEQUALITY, EQUALITY], dtype=object)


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
        row_names: every constraint row's name; ``row_kinds`` its kind (``'equality'`` or
            ``'inequality'``) and ``row_constraints`` its constraint's name, as object arrays
            in the same order.
        references: reference inputs ``r(t)`` of velocity-level rows, shape ``(K+1, n_rows)``
            (NaN for the other rows).
        status: per vehicle status codes (index into ``STATUSES``), ``(K+1, n_vehicles)``.
        reasons: the last non-optimal reason per vehicle.
        wall_time: seconds the run took.
        nominal: the nominal inputs each step was asked to stay closest to, like ``inputs``
            (NaN where the nominal is a velocity: a follower's pursuit).
        deadlocks: the controller's :class:`~coord_ros.core.deadlock.Deadlock` episodes.

    A run recorded every ``every`` steps (``coord sim --record-every``) holds
    ``t``, ``states``, ``velocities``, ``inputs``, ``nominal``, ``values``, ``active``,
    ``references`` and the family series at steps ``0, every, 2 every, ...`` and the last
    (``recorded`` rows, step numbers ``step_of``); ``status``, ``step_eq``, ``step_ineq``
    and ``peak`` cover every step (``steps_done``). With ``rows`` other than ``'all'``
    (:mod:`coord_ros.core.recording`), ``values`` and ``active`` hold the rows
    ``value_rows`` only, and each pair family is recorded as ``family_best`` (its largest
    row value per recorded step), ``family_row`` (the row holding it, -1: none within
    reach) and ``family_active`` (its active rows).
    """

    variables: tuple
    input_names: tuple
    row_names: tuple
    row_kinds: np.ndarray
    row_constraints: np.ndarray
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
    rows: str = 'all'
    every: int = 1
    recorded: int = 0
    step_of: np.ndarray = None
    value_rows: np.ndarray = None
    reference_rows: np.ndarray = None
    peak: np.ndarray = None
    step_eq: np.ndarray = None
    step_ineq: np.ndarray = None
    families: object = None
    family_best: np.ndarray = None
    family_row: np.ndarray = None
    family_active: np.ndarray = None
    family_peak: np.ndarray = None
    family_peak_row: np.ndarray = None

    def violations(self):
        """Per row: the largest positive ``g`` (inequalities) or ``|Phi|`` (equalities),
        over every step."""
        if not self.steps_done:
            return np.zeros(len(self.row_names))
        # ``peak`` holds |Phi| for an equality and g for an inequality, -inf where a row was
        # never evaluated (a far pair): the violation is its positive part either way
        return np.maximum(self.peak, 0.0)

    def feasible_steps(self):
        done = self.status[:self.steps_done]
        return int(np.sum(np.all(done == 0, axis=1)))

    def summary(self, constraints, scenario=None, task=None, pairs=None):
        """The ``summary.json`` content (see the README). ``task`` (or the scenario's) gives
        the goals of :func:`~coord_ros.core.progress.goal_report`. ``pairs``: an entry per
        pair of each pair family besides the family's own (default: when every row was
        recorded)."""
        viol = self.violations()
        task = task if task is not None or scenario is None else scenario.task
        # a task's constraints read as runs, its pair families as their arrays (the
        # constraints alone, as a task holds them, tell their families too)
        spans = (task.spans() if task is not None and task.constraints is constraints
                 else constraints.spans() if isinstance(constraints, Constraints) else None)
        per_constraint = constraint_entries(constraints, self, viol, pairs, spans)
        counts = {s: int(np.sum(self.status[:self.steps_done] == k))
                  for k, s in enumerate(STATUSES)}
        # beside each status that is not optimal: the largest equality residual and
        # inequality violation over the steps with that status and the steps right after
        # them (where the motion decided then shows), to weigh the status by its size
        worst_by_status = {}
        for k, name in enumerate(STATUSES):
            steps = np.any(self.status[:self.steps_done] == k, axis=1)
            if name == 'optimal' or not np.any(steps) or not self.row_names:
                continue
            after = np.concatenate([[False], steps[:-1]])
            pick = steps | after
            eq, ineq = self.step_eq[:self.steps_done][pick], self.step_ineq[:self.steps_done][pick]
            worst_by_status[name] = {
                'steps': int(np.sum(steps)),
                'max_equality_residual': float(np.max(eq)) if eq.size else 0.0,
                'max_inequality_violation': float(max(np.max(ineq), 0.0)) if ineq.size
                else 0.0}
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
        out['families'] = family_entries(self, constraints, spans)
        seps = [e for e in per_constraint if e.get('min_distance') is not None
                and e.get('type') == 'separation']
        seps += [e for e in out['families'] if e.get('min_distance') is not None
                 and e['type'] == 'separation']
        if seps or any(e['type'] == 'separation' for e in out['families']):
            n_pairs = (sum(e['rows'] for e in out['families'] if e['type'] == 'separation')
                       + sum(1 for e in per_constraint if e['type'] == 'separation'
                             and e.get('family') is None))
            if seps:
                closest = min(seps, key=lambda e: e['min_distance'])
                out['min_separation'] = {'distance': closest['min_distance'],
                                         'constraint': closest.get('closest', closest['name']),
                                         'vehicles': closest['vehicles'],
                                         'pairs': n_pairs}
            else:
                out['min_separation'] = {'distance': None, 'constraint': None,
                                         'vehicles': None, 'pairs': n_pairs}
        tolerance = GOAL_TOLERANCE if scenario is None else scenario.goal_tolerance
        k = self.recorded
        if task is not None:
            out['goals'] = goal_report(task, self.t[:k], self.states[:k], tolerance)
        out['deadlocks'] = [d.to_dict() for d in self.deadlocks]
        if self.nominal is not None and task is not None:
            out['nominal_deviation'] = nominal_deviation(
                task, self.inputs[:k], self.nominal[:k])
        out['recording'] = {'rows': self.rows, 'every': int(self.every),
                            'recorded_steps': int(k)}
        if scenario is not None:
            out.update(dt=scenario.dt, duration=float(self.t[k - 1]) if k else 0.0,
                       mode=scenario.options.mode, graph=scenario.task.graph)
        return out


def constraint_entries(constraints, rec, violations, pairs=None, spans=None):
    """Every constraint's ``summary.json`` entry (:func:`constraint_entry`) from the run's
    per-row peaks; a pair family's members only with ``pairs`` (default: when every row was
    recorded), the family itself being summarised by :func:`family_entries`. ``spans``:
    the constraints as :meth:`~coord_ros.core.task.Task.spans` (a family recorded as one
    passed over at once)."""
    pairs = rec.rows == 'all' if pairs is None else pairs
    fam_of = rec.families.of_row if rec.families is not None else None
    skip = not pairs and fam_of is not None
    out = []
    at = 0
    for lo, hi, family in (spans if spans is not None else [(0, len(constraints), None)]):
        if family is not None:
            n = int(family.member_rows().sum())
            if skip and np.all(fam_of[at:at + n] >= 0):
                at += n
                continue
        for c in constraints[lo:hi]:
            n = c.n_rows
            sl = slice(at, at + n)
            at += n
            if skip and c.family is not None and fam_of[sl.start] >= 0:
                continue
            rows = dict(zip(c.row_names, violations[sl]))
            peak = rec.peak[sl]
            out.append(constraint_entry(c, rows, peak[None, :] if rec.steps_done and
                                        np.any(np.isfinite(peak)) else None))
    return out


def family_entries(rec, constraints, spans=None):
    """Per pair family (recorded by family or not): its type, row count, largest violation
    and smallest margin over the run, its type's report (a separation's ``min_distance``)
    and which pair came closest (``closest``, ``vehicles``); ``spans`` as for
    :func:`constraint_entries`."""
    fams = rec.families
    if fams is None or not fams.names:
        return []
    out = []
    for k, (name, c) in enumerate(zip(fams.names, fams.constraint)):
        entry = {'name': name, 'type': c.type_name, 'kind': c.kind, 'units': c.units,
                 'rows': int(fams.size[k]), 'max_violation': 0.0, 'min_margin': None,
                 'closest': None, 'vehicles': None}
        if rec.steps_done and rec.family_peak_row[k] >= 0:
            g = float(rec.family_peak[k])
            owner = rec.row_constraints[rec.family_peak_row[k]]
            entry.update(max_violation=max(g, 0.0), min_margin=-g, closest=owner,
                         vehicles=list(_vehicles_of(owner, constraints, spans)))
            entry.update(c.report(np.array([[g]])))
        out.append(entry)
    return out


def _vehicles_of(name, constraints, spans=None):
    """The vehicles of the constraint named ``name`` (a family member's from its arrays)."""
    for lo, hi, family in (spans if spans is not None else [(0, len(constraints), None)]):
        if family is None:
            c = next((x for x in constraints[lo:hi] if x.name == name), None)
            if c is not None:
                return c.vehicles
        else:
            k = family.index_of(name)
            if k >= 0:
                return family.ids[family.i[k]], family.ids[family.j[k]]
    raise KeyError(name)


def largest_evaluated(values):
    """The largest of ``values`` that is not NaN (a row never evaluated); NaN (null in JSON)
    when none was evaluated, 0 for no values."""
    values = list(values)
    return float(max((v for v in values if v == v),
                     default=float('nan') if values else 0.0))


def constraint_entry(c, violations, values=None):
    """One constraint's ``summary.json`` entry: its rows' largest violations (``violations``,
    row name -> value) and, for an inequality with recorded row values ``values`` ``(K, r)``
    (the values of its rows ``I_ij`` over the run, or just their largest), its smallest
    margin and the constraint's own report (a separation's closest distance)."""
    vals = [violations.get(n, float('nan')) for n in c.row_names]
    entry = {'name': c.name, 'type': c.type_name, 'kind': c.kind, 'units': c.units,
             'vehicles': list(c.vehicles),
             'max_violation': largest_evaluated(vals),
             'rows': {n: float(v) for n, v in zip(c.row_names, vals)}}
    if c.family is not None:
        entry['family'] = c.family
    if c.kind != EQUALITY and values is not None and np.size(values) \
            and not np.all(np.isnan(values)):
        entry['min_margin'] = float(np.nanmin(-np.asarray(values)))
        entry.update(c.report(np.asarray(values)))
    return entry


def _names(task, layout):
    """The names of ``layout``'s constraints (its order), as an object array."""
    own = layout.given is task.constraints          # the task's: by its families' names
    names = task.constraint_names() if own else [c.name for c in layout.constraints]
    out = np.empty(len(names), dtype=object)
    out[:] = names
    return out[layout.given_index] if own else out


class Simulator:
    """Steps a task under its controller; state lives here, the mathematics in the core."""

    def __init__(self, task, options, dt, gains=None, substeps=1, commands=None,
                 command_timeout=0.5, rows='auto', every=1):
        """``commands``: a :class:`~coord_ros.core.commands.CommandLog` replayed into the
        nominals of its vehicles (``nominal: topic``), a command older than
        ``command_timeout`` [s] counting as zero, as on ROS. ``rows``: how the constraint
        rows are recorded (:data:`~coord_ros.core.recording.ROW_MODES`); ``every``: record
        every that many steps (and the last), the summary's figures still every step's."""
        if not (isinstance(every, (int, np.integer)) and every >= 1):
            raise ValueError(f'every must be a whole number >= 1, got {every!r}')
        self.every = int(every)
        self.task = task
        self.commands, self.command_timeout = commands, float(command_timeout)
        self.options = options
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.controller = make_controller(task, options, gains or PursuitGains())
        self.active_tol = options.active_tol + (options.margin if options.mode == BARRIER
                                                else 0.0)
        self.rows = state_layout(task)
        self.recorder = RowRecorder(task, options, self.active_tol, rows)
        groups = {}
        for v in task.vehicles:
            sl, ul = task.state_slices[v.id], task.input_slices[v.id]
            g = groups.setdefault(v.model.batch_key(), (v.model, [], []))
            g[1].append(range(sl.start, sl.stop))
            g[2].append(range(ul.start, ul.stop))
        self._model_groups = [(m, np.array(s, dtype=int), np.array(u, dtype=int))
                              for m, s, u in groups.values()]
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
        task, lay, recorder = self.task, self.rows, self.recorder
        K = int(n_steps) + 1
        every = self.every
        S = (K - 1) // every + 2 if every > 1 else K       # recorded slots, the last too
        owner = lay.row_owner[lay.report]
        ref_rows = np.array([col + r for c, col in self._refs for r in range(c.n_rows)],
                            dtype=np.int64)
        fams = recorder.families
        F = len(fams.names)
        recorder.reset()
        rec = Recording(
            variables=task.variables, input_names=task.input_names,
            row_names=lay.report_names,
            row_kinds=_KINDS[lay.is_eq[lay.report].view(np.int8)],
            row_constraints=_names(task, lay)[owner], vehicles=task.ids,
            t=np.zeros(S), states=np.zeros((S, task.n_states)),
            velocities=np.zeros((S, task.n_states)), inputs=np.zeros((S, task.n_inputs)),
            values=np.zeros((S, recorder.value_rows.size)),
            active=np.zeros((S, recorder.value_rows.size), dtype=bool),
            references=np.full((S, ref_rows.size), np.nan),
            status=np.zeros((K, len(task.ids)), dtype=np.int8), reasons={},
            nominal=np.full((S, task.n_inputs), np.nan),
            rows=recorder.mode, every=every, step_of=np.zeros(S, dtype=np.int64),
            value_rows=recorder.value_rows, reference_rows=ref_rows, peak=recorder.peak,
            step_eq=np.zeros(K), step_ineq=np.full(K, -np.inf), families=fams,
            family_best=np.full((S, F), -np.inf), family_row=np.full((S, F), -1, np.int64),
            family_active=np.zeros((S, F), dtype=np.int64),
            family_peak=recorder.family_peak, family_peak_row=recorder.family_peak_row)
        P = task.initial_state() if P0 is None else np.asarray(P0, dtype=float).copy()
        start = time.perf_counter()
        status_code = {s: k for k, s in enumerate(STATUSES)}
        slot, held = 0, False          # the slot written, and whether it holds a whole step
        try:
            for k in range(K):
                t = t0 + k * self.dt
                step = self.controller.control(P, t, self._commanded(P, t))
                held = False
                rec.t[slot] = t
                rec.step_of[slot] = k
                rec.states[slot] = P
                rec.inputs[slot] = step.inputs
                rec.velocities[slot] = step.velocities
                if step.nominal is not None:
                    rec.nominal[slot] = step.nominal
                codes = rec.status[k]
                codes[:] = [status_code[status] for status in step.status]
                for idx in np.flatnonzero(codes).tolist():     # not 'optimal' (code 0)
                    vid = task.ids[idx]
                    rec.reasons[vid] = f't={t:.3f}: {step.reasons[vid]}'
                self._record_rows(rec, k, slot, P, t, step.velocities)
                rec.steps_done = k + 1
                held = True
                if k % every == 0 or k == K - 1:
                    slot += 1
                    held = False
                rec.recorded = slot
                if progress is not None:
                    progress(k)
                if k + 1 < K:
                    P = self.advance(P, step.inputs)
                    if not np.all(np.isfinite(P)):
                        rec.reasons['simulator'] = f't={t:.3f}: the state became non-finite'
                        break
        except KeyboardInterrupt:
            rec.reasons['simulator'] = f'interrupted after {rec.steps_done} steps'
        if held:                        # the last step, not on the grid of every: kept too
            rec.recorded = slot + 1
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
        task = self.task
        for lo, hi, family in task.spans():
            if family is not None and all(rep.order == 0 for rep in family.reps):
                col += int(family.member_rows().sum())
                continue
            for c in task.constraints[lo:hi]:
                if c.order != 0:
                    out.append(c)
                    cols.append(col)
                col += c.n_rows
        return out, cols

    def _record_rows(self, rec, k, slot, P, t, V):
        values, active, (best, row, count), worst_eq, worst_in = self.recorder.step(P, V, t)
        rec.values[slot] = values
        rec.active[slot] = active
        rec.family_best[slot], rec.family_row[slot], rec.family_active[slot] = best, row, count
        rec.step_eq[k], rec.step_ineq[k] = worst_eq, worst_in
        at = 0
        for c, col in self._refs:
            rec.references[slot, at:at + c.n_rows] = c.reference(t)
            at += c.n_rows


def simulate(scenario, duration=None, dt=None, progress=None, rows='auto', every=1):
    """Run a :class:`~coord_ros.core.scenario.Scenario` (optionally overriding duration, dt;
    ``rows``, ``every``: how it is recorded, :class:`Simulator`)."""
    dt = scenario.dt if dt is None else float(dt)
    duration = scenario.duration if duration is None else float(duration)
    sim = Simulator(scenario.task, scenario.options, dt, scenario.gains, scenario.substeps,
                    rows=rows, every=every)
    return sim.run(int(round(duration / dt)), progress=progress)
