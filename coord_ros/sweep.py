"""``coord sweep``: the offline simulator over sampled initial states, in parallel.

Each sample draws the varied initial-state entries uniformly from their ranges (seeded), checks
the start against every constraint, simulates, and records whether the task stayed feasible
(every step optimal, no row beyond the scenario tests' tolerances). The table and a scatter plot
of the first two varied entries estimate the viable set of initial conditions. Locally a
process pool runs the samples; given a Dask scheduler address, the same function runs on the
cluster.
"""
import copy
import csv
from dataclasses import dataclass
import json
import logging
import math
from pathlib import Path

import numpy as np

from coord_ros.core.errors import CoordError, ScenarioError
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate

#: A sample is viable when no inequality row exceeds this and no equality row exceeds EQ_TOL.
INEQ_TOL = 1e-9
EQ_TOL = 2e-3


@dataclass(frozen=True)
class Range:
    """One varied entry: ``vehicle.state`` drawn uniformly from ``[low, high]``; ``index`` is
    the state's position in the vehicle's model (set by :func:`sweep`)."""

    vehicle: str
    state: str
    low: float
    high: float
    index: int = -1

    @property
    def name(self):
        return f'{self.vehicle}.{self.state}'


def parse_range(text):
    """``'follower1.x=-2.5:-0.5'`` -> :class:`Range` (a :class:`CoordError` if malformed)."""
    try:
        key, span = text.split('=', 1)
        vehicle, state = key.strip().split('.', 1)
        low, high = (float(v) for v in span.split(':', 1))
    except ValueError:
        raise CoordError(f'--vary {text!r}: expected VEHICLE.STATE=LOW:HIGH, e.g. '
                         'follower1.x=-2.5:-0.5') from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise CoordError(f'--vary {text!r}: need finite LOW < HIGH')
    return Range(vehicle, state, low, high)


def sample_points(ranges, samples, seed):
    rng = np.random.default_rng(seed)
    lows = np.array([r.low for r in ranges])
    highs = np.array([r.high for r in ranges])
    return lows + (highs - lows) * rng.random((samples, len(ranges)))


def run_sample(raw, ranges, values, duration):
    """Simulate one sample; returns a dict row (never raises for a bad start)."""
    doc = copy.deepcopy(raw)
    by_id = {v['id']: v for v in doc['vehicles']}
    for r, value in zip(ranges, values):
        initial = by_id[r.vehicle]['initial']
        if isinstance(initial, dict):
            initial[r.state] = float(value)
        else:
            initial[r.index] = float(value)
    row = {r.name: float(v) for r, v in zip(ranges, values)}
    try:
        scenario = parse_scenario(doc, 'sweep')
    except ScenarioError as exc:
        return {**row, 'start_ok': False, 'viable': False, 'steps': 0, 'feasible_steps': 0,
                'max_violation': float('nan'), 'reason': exc.detail}
    rec = simulate(scenario, duration=duration)
    if 'interrupted' in rec.reasons.get('simulator', ''):
        raise KeyboardInterrupt          # Ctrl-C inside the sample: the sweep stops too
    summary = rec.summary(scenario.task.constraints, scenario)
    worst_eq = max([c['max_violation'] for c in summary['constraints']
                    if c['kind'] == 'equality'] or [0.0])
    worst_in = max([c['max_violation'] for c in summary['constraints'] + summary['families']
                    if c['kind'] == 'inequality'] or [0.0])
    viable = (summary['feasible_steps'] == summary['steps'] and worst_in <= INEQ_TOL
              and worst_eq <= EQ_TOL)
    return {**row, 'start_ok': True, 'viable': bool(viable), 'steps': summary['steps'],
            'feasible_steps': summary['feasible_steps'],
            'max_violation': summary['max_violation'],
            'reason': '; '.join(summary['reasons'].values())}


#: seconds to wait for a Dask scheduler before saying it is unreachable
DASK_CONNECT_TIMEOUT = 5.0


class Rows(list):
    """The rows of a sweep, in sample order; ``interrupted``: Ctrl-C stopped it, and these
    are the samples that had finished."""

    interrupted = False


def _close(client):
    """Close the Dask client, but not at the cost of the samples in hand: a scheduler busy
    with the cancelled samples did not confirm within distributed's 10 s, and the
    ``TimeoutError`` out of ``with client:`` replaced the interrupted sweep's result (a
    traceback, nothing written). A close that times out is given up quietly: distributed
    logs the cancelled close as an ERROR with a traceback (from its event-loop thread, so
    the logger stays quiet from then on), and ``Client.__del__`` would try again at exit
    and print a second one, so the client is marked closed."""
    log = logging.getLogger('distributed.client')
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        client.close(timeout=DASK_CONNECT_TIMEOUT)
    except (TimeoutError, OSError):
        client.status = 'closed'        # no second attempt from Client.__del__
        return
    log.setLevel(level)


def sweep(raw, ranges, samples, jobs=1, seed=0, duration=None, dask_address=None,
          progress=None):
    """Run the samples; returns the :class:`Rows` in sample order. Ctrl-C stops the whole
    sweep (pending samples are cancelled) and returns the samples that finished, marked
    ``interrupted``."""
    task = parse_scenario(raw, 'sweep').task
    resolved = []
    for r in ranges:
        if r.vehicle not in task.by_id:
            raise CoordError(f'--vary {r.name}: no vehicle {r.vehicle!r} '
                             f'(vehicles: {", ".join(task.ids)})')
        model = task.by_id[r.vehicle].model
        if r.state not in model.state_names:
            raise CoordError(f'--vary {r.name}: {r.vehicle} (a {model.kind}) has no state '
                             f'{r.state!r} (its states: {", ".join(model.state_names)})')
        index = model.index(r.state)
        resolved.append(Range(r.vehicle, r.state, r.low, r.high, index))
    ranges = resolved
    points = sample_points(ranges, samples, seed)
    args = [(raw, ranges, p, duration) for p in points]
    if dask_address:
        from dask.distributed import as_completed, Client
        try:
            client = Client(dask_address, timeout=DASK_CONNECT_TIMEOUT)
        except ValueError as exc:          # e.g. another process's inproc:// address
            raise CoordError(f'--dask {dask_address}: not an address this process can reach '
                             f'({exc}); give the scheduler as tcp://HOST:PORT') from None
        except (OSError, TimeoutError) as exc:
            raise CoordError(f'--dask {dask_address}: no Dask scheduler answered within '
                             f'{DASK_CONNECT_TIMEOUT:g} s ({type(exc).__name__}); start one '
                             '(dask scheduler) or check the address') from None
        done, futures = [None] * len(args), []
        try:
            futures.extend(client.submit(run_sample, *a, pure=False) for a in args)
            index = {f.key: k for k, f in enumerate(futures)}
            # results come with their futures: a ``future.result()`` here is a blocking
            # call into distributed's event loop, and a Ctrl-C that lands in one before the
            # loop has started it makes distributed log a NameError traceback of its own
            # (its ``sync`` cancels a future not yet made); waiting in ``as_completed`` is a
            # plain thread wait
            for future, result in as_completed(futures, with_results=True):
                done[index[future.key]] = result
                if progress:
                    progress()
        except KeyboardInterrupt:
            client.cancel(futures)
            return _finished(done, interrupted=True)
        finally:
            _close(client)
        return _finished(done)
    if jobs <= 1:
        rows = Rows()
        try:
            for a in args:
                rows.append(run_sample(*a))
                if progress:
                    progress()
        except KeyboardInterrupt:
            rows.interrupted = True
        return rows
    import multiprocessing
    done = [None] * len(args)
    # the workers ignore SIGINT (a terminal's Ctrl-C reaches the whole group): this process
    # stops the sweep, keeps what finished and terminates the workers, without tracebacks
    pool = multiprocessing.Pool(jobs, initializer=_ignore_sigint)
    try:
        for k, row in pool.imap_unordered(_indexed_sample, enumerate(args)):
            done[k] = row
            if progress:
                progress()
    except KeyboardInterrupt:
        pool.terminate()
        pool.join()
        return _finished(done, interrupted=True)
    pool.close()
    pool.join()
    return _finished(done)


def _ignore_sigint():
    """A pool worker's signals: Ctrl-C is the sweep's to handle, SIGTERM (the sweep's
    ``terminate``) ends the worker at once."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _indexed_sample(item):
    k, a = item
    return k, run_sample(*a)


def _finished(done, interrupted=False):
    """The finished rows of ``done`` (``None`` where a sample did not finish), in order."""
    rows = Rows(row for row in done if row is not None)
    rows.interrupted = interrupted
    return rows


def write_sweep(out, ranges, rows, raw):
    """``sweep.csv``, ``sweep.json`` (summary) and ``viable_set.png`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fields = [r.name for r in ranges] + ['start_ok', 'viable', 'steps', 'feasible_steps',
                                         'max_violation', 'reason']
    with open(out / 'sweep.csv', 'w', newline='') as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    summary = {'samples': len(rows), 'start_ok': sum(r['start_ok'] for r in rows),
               'viable': sum(r['viable'] for r in rows),
               'varied': {r.name: [r.low, r.high] for r in ranges},
               'interrupted': bool(getattr(rows, 'interrupted', False))}
    (out / 'sweep.json').write_text(json.dumps(summary, indent=2) + '\n')
    _plot(out / 'viable_set.png', ranges, rows, raw.get('name', 'scenario'))
    return summary


def _unit(state):
    return {'x': 'm', 'y': 'm', 'theta': 'rad', 'phi': 'rad'}.get(state, 'state units')


def _plot(path, ranges, rows, name):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    x = [r[ranges[0].name] for r in rows]
    y = ([r[ranges[1].name] for r in rows] if len(ranges) > 1 else [0.0] * len(rows))
    groups = (('viable', lambda r: r['viable'], 'tab:green', 'o'),
              ('not viable', lambda r: r['start_ok'] and not r['viable'], 'tab:red', 'x'),
              ('start violates a constraint', lambda r: not r['start_ok'], 'tab:gray', '.'))
    for label, keep, color, marker in groups:
        idx = [k for k, r in enumerate(rows) if keep(r)]
        ax.scatter([x[k] for k in idx], [y[k] for k in idx], c=color, marker=marker, s=28,
                   label=f'{label} ({len(idx)})')
    # the whole sampled box, not just where the samples happened to fall
    from matplotlib.patches import Rectangle
    x0, x1 = ranges[0].low, ranges[0].high
    y0, y1 = (ranges[1].low, ranges[1].high) if len(ranges) > 1 else (-0.5, 0.5)
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls='--', lw=0.9,
                           ec='k', label='sampled box'))
    px, py = 0.04 * (x1 - x0), 0.04 * (y1 - y0)
    ax.set_xlim(x0 - px, x1 + px)
    ax.set_ylim(y0 - py, y1 + py)
    ax.set_xlabel(f'{ranges[0].name} [{_unit(ranges[0].state)}]')
    ax.set_ylabel(f'{ranges[1].name} [{_unit(ranges[1].state)}]' if len(ranges) > 1 else '')
    ax.set_title(f'{name}: viable initial conditions (estimate)')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
