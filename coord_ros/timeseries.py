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
  approach; ``-inf``: never within reach); its texts and names are UTF-8 bytes (``S``
  arrays: ``.astype(str)`` where they are ASCII, :func:`decoded` always);
* ``summary.json``: steps, feasible_steps, max_violation, constraints, families, status
  counts, goals reached, deadlocks, the deviation from the nominal, how it was recorded;
* ``scenario.yaml``: the scenario as run (so a plot can rebuild the constraints).
"""
import csv
from dataclasses import dataclass, field
import json
from pathlib import Path
import zipfile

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
    """The run's columns in file order, as blocks ``[(names, array (k, m), is_text)]``: the
    one table both formats write (:func:`write_run`), a block per kind of column so that a
    fleet's thousands of columns are copied as a few arrays."""
    k = rec.recorded
    out = [(['t'], rec.t[:k, None], False),
           (list(rec.variables), rec.states[:k], False),
           ([f'{v}_dot' for v in rec.variables], rec.velocities[:k], False)]
    names = [f'{v.id}.input.{u}' for v in task.vehicles for u in v.model.input_names]
    out.append((names, rec.inputs[:k], False))
    if rec.nominal is not None:
        names = [f'{v.id}.nominal.{u}' for v in task.vehicles for u in v.model.input_names]
        finite = np.flatnonzero(np.all(np.isfinite(rec.nominal[:k]), axis=0))
        out.append(([names[j] for j in finite], rec.nominal[:k, finite], False))
    out.append(([f'{vid}.status' for vid in rec.vehicles],
                np.array(STATUSES, dtype='S')[rec.status[rec.step_of[:k]]], True))
    rows, row_names = rec.value_rows, rec.row_names
    out.append(([f'value:{row_names[r]}' for r in rows], rec.values[:k], False))
    ineq = [q for q, r in enumerate(rows) if rec.row_kinds[r] != 'equality']
    out.append(([f'active:{row_names[rows[q]]}' for q in ineq],
                rec.active[:k, ineq].astype(float), False))
    refs = rec.reference_rows
    finite = np.flatnonzero(np.any(np.isfinite(rec.references[:k]), axis=0))
    out.append(([f'reference:{row_names[refs[q]]}' for q in finite],
                rec.references[:k, finite], False))
    if rec.rows == 'families':
        for f, (name, c) in enumerate(zip(rec.families.names, rec.families.constraint)):
            best, row = rec.family_best[:k, f], rec.family_row[:k, f]
            pair = utf8([rec.row_constraints[r] if r >= 0 else '' for r in row])
            out += [([f'family:{name}.g'], best[:, None], False),
                    ([f'family:{name}.pair'], pair[:, None], True),
                    ([f'family:{name}.active'],
                     rec.family_active[:k, f, None].astype(float), False)]
            for key, series in family_report(c, best).items():
                out.append(([f'family:{name}.{key}'], series[:, None], False))
    return [(n, a, text) for n, a, text in out if n]


def utf8(texts):
    """``texts`` (strings) as an array of their UTF-8 bytes: a quarter of numpy's text
    (four bytes a character) for the names and statuses a recording holds."""
    try:
        return np.array(texts, dtype='S')        # ASCII, the usual case: encoded in C
    except UnicodeEncodeError:
        return np.array([t.encode('utf-8') for t in texts], dtype='S')


def decoded(raw):
    """A stored array of text as text: UTF-8 bytes (:func:`utf8`) decoded, numpy's text as
    it is."""
    if raw.dtype.kind != 'S':
        return raw
    try:
        return raw.astype(str)                   # ASCII, the usual case: decoded in C
    except UnicodeDecodeError:
        return np.array([b.decode('utf-8') for b in raw.ravel().tolist()],
                        dtype=str).reshape(raw.shape)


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
        header, cells = [], []
        for names, a, text in table:
            for name, col in zip(names, a.T):
                header.append(name)
                if text:
                    cells.append(decoded(col).tolist())
                elif name.startswith('active:'):      # booleans as 0/1
                    cells.append(['1' if x else '0' for x in col.tolist()])
                else:
                    cells.append([repr(x) for x in np.asarray(col, float).tolist()])
        with open(out / TIMESERIES, 'w', newline='') as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for i in range(k):
                writer.writerow([col[i] for col in cells])
                if i % 500 == 0:
                    say(i / max(k, 1))
    else:
        (out / TIMESERIES).unlink(missing_ok=True)
        k = rec.recorded
        say(0.0)
        with zipfile.ZipFile(out / TIMESERIES_NPZ, 'w', zipfile.ZIP_STORED,
                             allowZip64=True) as zf:
            for texts, label in ((False, 'number'), (True, 'text')):
                blocks = [(n, a) for n, a, is_text in table if is_text == texts]
                npz_member(zf, f'{label}_names', utf8([x for n, _ in blocks for x in n]))
                arrays = [a for _, a in blocks] or [np.zeros((k, 0), 'S1' if texts else float)]
                npz_member(zf, f'{label}s', side_by_side(arrays, k, None if texts else float))
            npz_member(zf, 'row_names', utf8(rec.row_names))
            npz_member(zf, 'row_peak', np.ascontiguousarray(rec.peak, dtype=float))
    say(1.0)
    summary = rec.summary(task.constraints, scenario, pairs=pairs)
    (out / SUMMARY).write_text(json.dumps(summary, indent=2) + '\n')
    (out / SCENARIO).write_text(scenario.document())
    return summary


#: The rows of a block written at once into a ``.npz`` member: a buffer of at most this many
#: bytes, reused (:func:`side_by_side`).
CHUNK_BYTES = 1 << 20


def side_by_side(arrays, k, dtype=None):
    """``(shape, dtype, chunks)`` of the arrays ``(k, m_i)`` joined column-wise (as
    ``dtype``, default their common type), its C-order data as buffers of a few rows each
    (:data:`CHUNK_BYTES`), one buffer reused: what :func:`numpy.concatenate` would give,
    never held whole (a fleet's columns are tens of megabytes, and fresh memory that size
    costs more in page faults than the copy)."""
    dtype = np.dtype(dtype) if dtype is not None else np.result_type(*arrays)
    widths = [a.shape[1] for a in arrays]
    m = sum(widths)
    step = max(1, CHUNK_BYTES // max(m * dtype.itemsize, 1))

    def chunks():
        buf = np.empty((min(step, k), m), dtype=dtype)
        for r0 in range(0, k, step):
            view = buf[:min(step, k - r0)]
            c = 0
            for a, w in zip(arrays, widths):
                view[:, c:c + w] = a[r0:r0 + view.shape[0]]
                c += w
            yield view
    return (k, m), dtype, chunks()


def npz_member(zf, name, data):
    """Write ``data`` (an array, or ``(shape, dtype, chunks)`` as :func:`side_by_side`
    gives) as the member ``name.npy`` of the open zip ``zf``: what :func:`numpy.savez`
    writes (``numpy.load`` reads it), the data streamed without a copy."""
    if isinstance(data, np.ndarray):
        data = data.shape, data.dtype, (np.ascontiguousarray(data),)
    shape, dtype, chunks = data
    header = {'descr': np.lib.format.dtype_to_descr(np.dtype(dtype)), 'fortran_order': False,
              'shape': tuple(int(n) for n in shape)}
    with zf.open(f'{name}.npy', 'w', force_zip64=True) as fh:
        np.lib.format.write_array_header_1_0(fh, header)
        for chunk in chunks:
            if chunk.size:
                fh.write(chunk)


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
            numbers, texts = data['numbers'], decoded(data['texts'])
            columns.update({n: numbers[:, j]
                            for j, n in enumerate(decoded(data['number_names']).tolist())})
            columns.update({n: texts[:, j]
                            for j, n in enumerate(decoded(data['text_names']).tolist())})
            if 'row_peak' in data:
                peaks = dict(zip(decoded(data['row_names']).tolist(),
                                 data['row_peak'].tolist()))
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
