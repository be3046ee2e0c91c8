"""Run directories: what ``coord sim`` writes and ``coord plot`` reads.

A run directory holds

* ``timeseries.csv`` (a small run) or ``timeseries.npz`` (a fleet, or ``--format npz``):
  one row per recorded step, columns (all numbers unless said):
  ``t`` [s]; ``<vehicle>.<state>`` and ``<vehicle>.<state>_dot`` (states and applied
  velocities); ``<vehicle>.input.<input>`` (applied inputs); ``<vehicle>.nominal.<input>``
  (the nominal inputs the filter was asked for, where they are inputs); ``<vehicle>.status`` (text:
  optimal, relaxed, degraded, failed); ``value:<row>`` (each recorded constraint row's value
  ``g`` or ``Phi``, or the tracking residual of a reference row); ``active:<row>`` (1 when in
  the active set); ``reference:<row>`` (the reference input ``r(t)`` of a reference row);
  with the pair families recorded by family (:mod:`coord_ros.core.recording`), per family
  ``family:<name>.g`` (its largest row value; ``-inf``: no pair within reach),
  ``family:<name>.pair`` (text: the constraint of that row), ``family:<name>.active`` (its
  active rows) and its type's report of the row (``family:<name>.min_distance`` [m]).
  The ``.npz`` holds the same columns (``numbers`` and ``texts`` with their ``*_names``) and,
  per row, its largest value over the run (``row_names``, ``row_peak``: each pair's closest
  approach; ``-inf``: never within reach);
* ``summary.json``: steps, feasible_steps, max_violation, constraints, families, status
  counts, goals reached, deadlocks, the deviation from the nominal, how it was recorded;
* ``scenario.yaml``: the scenario as run (so a plot can rebuild the constraints).
"""
import csv
from dataclasses import dataclass, field
import json
from pathlib import Path

import numpy as np

from coord_ros.core.scenario import read_yaml
from coord_ros.core.simulation import STATUSES

TIMESERIES = 'timeseries.csv'
TIMESERIES_NPZ = 'timeseries.npz'
SUMMARY = 'summary.json'
SCENARIO = 'scenario.yaml'
#: ``--format``: the CSV (every number as text, for a small run), numpy's ``.npz`` (binary
#: columns, a fleet's), or by size (the CSV when every row is recorded).
FORMATS = ('auto', 'csv', 'npz')


def columns(rec, task):
    """The run's columns in file order, ``[(name, array, is_text)]``: the one table both
    formats write (:func:`write_run`)."""
    k = rec.recorded
    out = [('t', rec.t[:k], False)]
    out += [(v, rec.states[:k, j], False) for j, v in enumerate(rec.variables)]
    out += [(f'{v}_dot', rec.velocities[:k, j], False) for j, v in enumerate(rec.variables)]
    names = [f'{v.id}.input.{u}' for v in task.vehicles for u in v.model.input_names]
    out += [(n, rec.inputs[:k, j], False) for j, n in enumerate(names)]
    if rec.nominal is not None:
        names = [f'{v.id}.nominal.{u}' for v in task.vehicles for u in v.model.input_names]
        finite = np.all(np.isfinite(rec.nominal[:k]), axis=0)
        out += [(names[j], rec.nominal[:k, j], False) for j in np.flatnonzero(finite)]
    status = rec.status[rec.step_of[:k]]
    labels = np.array(STATUSES)
    out += [(f'{vid}.status', labels[status[:, j]], True) for j, vid in enumerate(rec.vehicles)]
    rows = rec.value_rows
    out += [(f'value:{rec.row_names[r]}', rec.values[:k, q], False) for q, r in enumerate(rows)]
    ineq = [q for q, r in enumerate(rows) if rec.row_kinds[r] != 'equality']
    out += [(f'active:{rec.row_names[rows[q]]}', rec.active[:k, q].astype(float), False)
            for q in ineq]
    refs = rec.reference_rows
    finite = [q for q in range(refs.size) if np.any(np.isfinite(rec.references[:k, q]))]
    out += [(f'reference:{rec.row_names[refs[q]]}', rec.references[:k, q], False)
            for q in finite]
    if rec.rows == 'families':
        for f, (name, c) in enumerate(zip(rec.families.names, rec.families.constraint)):
            best, row = rec.family_best[:k, f], rec.family_row[:k, f]
            pair = np.array([rec.row_constraints[r] if r >= 0 else '' for r in row])
            out += [(f'family:{name}.g', best, False), (f'family:{name}.pair', pair, True),
                    (f'family:{name}.active', rec.family_active[:k, f].astype(float), False)]
            for key, series in family_report(c, best).items():
                out.append((f'family:{name}.{key}', series, False))
    return out


def family_report(c, best):
    """Each of ``c``'s report figures (``Constraint.report``) for a series of a family's
    largest row values (NaN where no row was within reach)."""
    out = {}
    for k, g in enumerate(best):
        if not np.isfinite(g):
            continue
        for key, value in c.report(np.array([[g]])).items():
            out.setdefault(key, np.full(best.shape, np.nan))[k] = value
    return out


def pick_format(fmt, rec):
    """``'csv'`` or ``'npz'`` for ``--format fmt`` (``auto``: the CSV when every row was
    recorded, a small run's)."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == 'auto':
        return 'csv' if rec.rows == 'all' else 'npz'
    return fmt


def write_run(directory, rec, scenario, fmt='auto', pairs=None, progress=None):
    """Write a :class:`~coord_ros.core.simulation.Recording` as a run directory (``fmt``:
    :data:`FORMATS`; ``pairs``: the summary's per-pair entries, ``Recording.summary``;
    ``progress``: a callable told each fraction written). Returns the summary."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    task = scenario.task
    table = columns(rec, task)
    fmt = pick_format(fmt, rec)
    say = progress or (lambda fraction: None)
    if fmt == 'csv':
        (out / TIMESERIES_NPZ).unlink(missing_ok=True)
        k = rec.recorded
        cells = [a.tolist() if text else [repr(x) for x in np.asarray(a, float).tolist()]
                 for _, a, text in table]
        # booleans as 0/1 (the active columns)
        for q, (name, _, _) in enumerate(table):
            if name.startswith('active:'):
                cells[q] = ['1' if float(x) else '0' for x in cells[q]]
        with open(out / TIMESERIES, 'w', newline='') as fh:
            writer = csv.writer(fh)
            writer.writerow([name for name, _, _ in table])
            for i in range(k):
                writer.writerow([col[i] for col in cells])
                if i % 500 == 0:
                    say(i / max(k, 1))
    else:
        (out / TIMESERIES).unlink(missing_ok=True)
        numbers = [(n, a) for n, a, text in table if not text]
        texts = [(n, a) for n, a, text in table if text]
        k = rec.recorded
        say(0.0)
        with open(out / TIMESERIES_NPZ, 'wb') as fh:
            np.savez(fh,
                     number_names=np.array([n for n, _ in numbers]),
                     numbers=np.column_stack([a for _, a in numbers]) if numbers
                     else np.zeros((k, 0)),
                     text_names=np.array([n for n, _ in texts]),
                     texts=np.column_stack([a for _, a in texts]).astype(str) if texts
                     else np.zeros((k, 0), dtype=str),
                     row_names=np.array(rec.row_names), row_peak=rec.peak)
    say(1.0)
    summary = rec.summary(task.constraints, scenario, pairs=pairs)
    (out / SUMMARY).write_text(json.dumps(summary, indent=2) + '\n')
    (out / SCENARIO).write_text(scenario.document())
    return summary


@dataclass
class Run:
    """A run directory read back: ``columns`` maps a column name to its array;
    ``row_peak`` (from a ``.npz``) maps each row to its largest value over the run."""

    directory: Path
    columns: dict
    summary: dict
    scenario_raw: dict
    row_peak: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns


def read_run(directory):
    """Read a run directory written by :func:`write_run` (either format)."""
    directory = Path(directory)
    columns, peaks = {}, {}
    if (directory / TIMESERIES_NPZ).is_file() and not (directory / TIMESERIES).is_file():
        with np.load(directory / TIMESERIES_NPZ) as data:
            numbers, texts = data['numbers'], data['texts']
            columns.update({str(n): numbers[:, j] for j, n in enumerate(data['number_names'])})
            columns.update({str(n): texts[:, j] for j, n in enumerate(data['text_names'])})
            if 'row_peak' in data:
                peaks = dict(zip(data['row_names'].tolist(), data['row_peak'].tolist()))
    else:
        with open(directory / TIMESERIES, newline='') as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = list(reader)
        for j, name in enumerate(header):
            raw = [r[j] for r in rows]
            if name.endswith('.status') or (name.startswith('family:')
                                            and name.endswith('.pair')):
                columns[name] = np.array(raw)
            else:
                columns[name] = np.array([float(x) for x in raw])
    summary_path = directory / SUMMARY
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    scenario_raw = read_yaml((directory / SCENARIO).read_text())
    return Run(directory, columns, summary, scenario_raw, peaks)
