"""Run directories: what ``coord sim`` writes and ``coord plot`` reads.

A run directory holds

* ``timeseries.csv``: one row per step, columns (all numbers unless said):
  ``t`` [s]; ``<vehicle>.<state>`` and ``<vehicle>.<state>_dot`` (states and applied
  velocities); ``<vehicle>.input.<input>`` (applied inputs); ``<vehicle>.nominal.<input>``
  (the nominal inputs the filter was asked for, where they are inputs); ``<vehicle>.status`` (text:
  optimal, relaxed, degraded, failed); ``value:<row>`` (each constraint row's value ``g`` or
  ``Phi``, or the tracking residual of a reference row); ``active:<row>`` (1 when in the active
  set); ``reference:<row>`` (the reference input ``r(t)`` of a reference row);
* ``summary.json``: steps, feasible_steps, max_violation, constraints, status counts, goals
  reached, deadlocks, the deviation from the nominal;
* ``scenario.yaml``: the scenario as run (so a plot can rebuild the constraints).
"""
import csv
from dataclasses import dataclass
import json
from pathlib import Path

import numpy as np
import yaml

from coord_ros.core.scenario import read_yaml
from coord_ros.core.simulation import STATUSES

TIMESERIES = 'timeseries.csv'
SUMMARY = 'summary.json'
SCENARIO = 'scenario.yaml'


def write_run(directory, rec, scenario):
    """Write a :class:`~coord_ros.core.simulation.Recording` as a run directory."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    task = scenario.task
    k = rec.steps_done
    ref_rows = [j for j in range(len(rec.row_names)) if np.any(np.isfinite(rec.references[:k, j]))]
    header = ['t'] + list(rec.variables) + [f'{v}_dot' for v in rec.variables]
    header += [f'{v.id}.input.{u}' for v in task.vehicles for u in v.model.input_names]
    nominal = ([] if rec.nominal is None else
               [j for j in range(rec.nominal.shape[1]) if np.all(np.isfinite(rec.nominal[:k, j]))])
    names = [f'{v.id}.nominal.{u}' for v in task.vehicles for u in v.model.input_names]
    header += [names[j] for j in nominal]
    header += [f'{vid}.status' for vid in rec.vehicles]
    header += [f'value:{n}' for n in rec.row_names]
    header += [f'active:{rec.row_names[j]}' for j in range(len(rec.row_names))
               if rec.row_kinds[j] != 'equality']
    header += [f'reference:{rec.row_names[j]}' for j in ref_rows]
    ineq = [j for j in range(len(rec.row_names)) if rec.row_kinds[j] != 'equality']
    with open(out / TIMESERIES, 'w', newline='') as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for i in range(k):
            row = [repr(float(rec.t[i]))]
            row += [repr(float(x)) for x in rec.states[i]]
            row += [repr(float(x)) for x in rec.velocities[i]]
            row += [repr(float(x)) for x in rec.inputs[i]]
            row += [repr(float(rec.nominal[i, j])) for j in nominal]
            row += [STATUSES[s] for s in rec.status[i]]
            row += [repr(float(x)) for x in rec.values[i]]
            row += ['1' if rec.active[i, j] else '0' for j in ineq]
            row += [repr(float(rec.references[i, j])) for j in ref_rows]
            writer.writerow(row)
    summary = rec.summary(task.constraints, scenario)
    (out / SUMMARY).write_text(json.dumps(summary, indent=2) + '\n')
    (out / SCENARIO).write_text(yaml.safe_dump(scenario.raw, sort_keys=False))
    return summary


@dataclass
class Run:
    """A run directory read back: ``columns`` maps a column name to its array."""

    directory: Path
    columns: dict
    summary: dict
    scenario_raw: dict

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns


def read_run(directory):
    """Read a run directory written by :func:`write_run`."""
    directory = Path(directory)
    with open(directory / TIMESERIES, newline='') as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    columns = {}
    for j, name in enumerate(header):
        raw = [r[j] for r in rows]
        if name.endswith('.status'):
            columns[name] = np.array(raw)
        else:
            columns[name] = np.array([float(x) for x in raw])
    summary_path = directory / SUMMARY
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    scenario_raw = read_yaml((directory / SCENARIO).read_text())
    return Run(directory, columns, summary, scenario_raw)
