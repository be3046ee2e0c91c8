"""The summary of a run: the printed lines and the JSON document (``--summary``,
``<bag>/summary.json``)."""
from pathlib import Path
import signal

import numpy as np


def _violation(worst, units):
    """``max violation W units``, or that no step evaluated the rows (``worst`` NaN: a run
    that ended before the monitor's first report is not reported as keeping them)."""
    if worst != worst:
        return 'not evaluated (no step reached the monitor)'
    return f'max violation {worst:.3g} {units}'


def _constraint_line(name, members, result):
    """One summary line: a constraint's largest violation, or a pairwise family's (one
    ``between: all`` line) with its pairs and its worst pair (for separation, the closest
    distance it came to)."""
    from coord_ros.core.simulation import largest_evaluated
    nan = float('nan')

    def worst_of(c):                        # NaN when none of its rows was evaluated
        return largest_evaluated(result.worst.get(n, nan) for n in c.row_names)
    c = members[0]
    if len(members) == 1 and c.family is None:
        return f'  {c.name:<28s} {c.kind:<10s} {_violation(worst_of(c), c.units)}'

    def largest(m):
        values = [result.largest.get(n, nan) for n in m.row_names]
        values = [v for v in values if v == v]
        return max(values) if values else nan
    scored = [(largest(m), m) for m in members]
    known = [s for s in scored if s[0] == s[0]]
    top = max(known, key=lambda s: s[0])[1] if known else members[0]
    worst = largest_evaluated(map(worst_of, members))
    what, which = ('pairs', 'worst pair') if len(c.vehicles) == 2 else ('vehicles', 'worst')
    line = (f'  {name:<28s} {c.kind:<10s} {_violation(worst, c.units)} over '
            f'{len(members)} {what}; {which} {top.name}')
    if known and hasattr(top, 'report') and c.kind != 'equality':
        shown = top.report(np.array([[largest(top)]]))
        line += ''.join(f', {k.replace("_", " ")} {v:.3g} m' for k, v in shown.items())
    return line


def summary_document(scenario, result):
    """The run summary as JSON-ready data (``--summary``, ``<bag>/summary.json``): each
    constraint as in ``coord sim``'s ``summary.json`` (every row of a pairwise family, its
    ``family`` named; from the monitor's largest value of each row), the followers' status
    counts per step, the coordinator's goals and deadlocks, the problems and the exit code."""
    from coord_ros.core.placement import as_dict
    from coord_ros.core.simulation import constraint_entry
    nan = float('nan')

    def clean(x):              # JSON has no NaN: a row never evaluated is null
        if isinstance(x, float) and x != x:
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x
    constraints = [constraint_entry(c, result.worst, np.array(
        [[result.largest.get(n, nan) for n in c.row_names]]))
        for c in scenario.task.constraints]
    return clean({'scenario': scenario.name, 'steps': result.steps,
                  'wall_time_s': result.wall_time, 'exit_code': result.exit_code,
                  'interrupted': None if result.signal is None
                  else signal.Signals(result.signal).name,
                  'constraints': constraints, 'status_counts': result.statuses,
                  'progress': dict(result.progress), 'recorded': dict(result.recorded),
                  'problems': list(result.problems),
                  'placement': as_dict(scenario.placement)})


def write_summary(scenario, result, record=None, summary=None):
    """After a run: the bag folder ``record`` (if any) gets the scenario (``scenario.yaml``,
    what ``coord plot BAG`` reads) and, unless ``summary`` names another file, the JSON
    summary (``summary.json``, :func:`summary_document`). Returns the summary's path or None."""
    import json
    from coord_ros.timeseries import SCENARIO, SUMMARY
    if record:
        Path(record).mkdir(parents=True, exist_ok=True)
        (Path(record) / SCENARIO).write_text(scenario.document())
        summary = summary or Path(record) / SUMMARY
    if summary:
        Path(summary).write_text(json.dumps(summary_document(scenario, result), indent=2)
                                 + '\n')
    return summary


def summary_lines(scenario, result):
    """The human summary printed at the end of a run."""
    head = (f'{scenario.name}: {result.steps} steps '
            f'({max(result.steps - 1, 0) * scenario.dt:.4g} s simulated) in '
            f'{result.wall_time:.2f} s wall time')
    if result.handshake is not None and result.steps > 1 and result.wall_time > 0:
        speed = (result.steps - 1) * scenario.dt / result.wall_time
        head += (f' after tick 0 ({speed:.2f}x real time; every node answered tick 0 '
                 f'{result.handshake:.2f} s after the start)')
    lines = [head + (f' ({result.repeats} lock-step ticks re-sent)' if result.repeats else '')]
    families = {}
    for c in scenario.task.constraints:
        families.setdefault(c.family or c.name, []).append(c)
    for name, members in families.items():
        lines.append(_constraint_line(name, members, result))
    for vid, counts in result.statuses.items():
        shown = ', '.join(f'{k} {v}' for k, v in counts.items() if v)
        lines.append(f'  {vid}: {shown} (of {result.steps} steps)' if shown
                     else f'  {vid}: no diagnostics')
    progress = result.progress
    shown = ('goals_total', 'deadlocks_open', 'deadlocks_resolved')
    if any(progress.get(k, '0') != '0' for k in shown):
        message = progress['message']
        if progress.get('goals_rest') and ' reached' in message:
            message = message.replace(' reached', f" reached ({progress['goals_rest']})", 1)
        lines.append(f'  {message}')
    for topic, n in result.recorded.items():
        lines.append(f'  recorded {topic}: {n} messages')
    for p in result.problems:
        lines.append(f'  problem: {p}')
    return lines
