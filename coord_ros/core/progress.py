"""Progress of a run: whether the vehicles got where they were going, and how far the filter
moved them off their nominal.

Safety is half the job: a run that keeps every row but leaves its vehicles short of their
goals (a stalled crowd, :mod:`coord_ros.core.deadlock`) has failed. For every vehicle whose
scenario nominal is a goal (``nominal: {goal: [x, y]}``) :func:`goal_report` gives its
distance to the goal over the run and whether it ended within ``goal_tolerance`` (default
:data:`GOAL_TOLERANCE`); for any nominal, :func:`nominal_deviation` measures
``|u - u_nom|`` per vehicle.
"""
import math

import numpy as np

from coord_ros.core.constraints import INEQUALITY

#: Distance to its goal [m] within which a vehicle has arrived (scenario key ``goal_tolerance``).
GOAL_TOLERANCE = 0.05


def goals_of(task):
    """``{id: (x, y)}`` of the vehicles whose nominal is a goal, in task order."""
    return {v.id: tuple(float(g) for g in v.nominal['goal']) for v in task.vehicles
            if 'goal' in dict(v.nominal)}


def unreachable_goals(task, tolerance=GOAL_TOLERANCE):
    """The goals no motion can reach: ``[(vehicle id, row name, value, gap)]`` for each goal
    at which a vehicle's own time-invariant state row is violated (``value > 0``: inside an
    obstacle written as its rows, outside a state band), farther than ``tolerance`` [m] from
    the row's boundary by the first-order estimate ``gap = value / |d value / d(x, y)|``
    (``inf`` where the row does not change with position). The goal state is the initial
    state with the goal's ``x, y``."""
    out = []
    goals = goals_of(task)
    if not goals:
        return out
    own = {}
    for c in task.select(lambda c: len(c.vehicles) == 1 and c.kind == INEQUALITY
                         and c.order == 0):
        own.setdefault(c.vehicles[0], []).append(c)
    for vid, (gx, gy) in goals.items():
        model = task.by_id[vid].model
        p = np.asarray(task.by_id[vid].initial, dtype=float).copy()
        ix, iy = model.index('x'), model.index('y')
        p[ix], p[iy] = gx, gy
        for c in own.get(vid, ()):
            ev = c.evaluate(p, None, 0.0)
            for k, name in enumerate(c.row_names):
                value, rate = float(ev.value[k]), float(ev.dt[k])
                if not (value > 0.0) or rate != 0.0:
                    continue
                slope = math.hypot(float(ev.jac_i[k][ix]), float(ev.jac_i[k][iy]))
                gap = value / slope if slope > 0.0 else math.inf
                if gap > tolerance:
                    out.append((vid, name, value, gap))
    return out


def goal_distances(task, states, goals=None):
    """Distance [m] of each goal vehicle to its goal at each recorded state: ``(K, M)`` with
    the vehicles of :func:`goals_of` (``goals``, when read already) as columns (one gather
    over every goal vehicle)."""
    goals = goals_of(task) if goals is None else goals
    states = np.asarray(states, dtype=float)
    if not goals:
        return np.zeros((states.shape[0], 0))
    ix, iy = (np.array([task.state_slices[vid].start + task.by_id[vid].model.index(s)
                        for vid in goals], dtype=np.int64) for s in 'xy')
    gx, gy = np.array(list(goals.values()), dtype=float).T
    return np.hypot(states[:, ix] - gx, states[:, iy] - gy)


def goal_report(task, t, states, tolerance=GOAL_TOLERANCE):
    """``summary.json``'s ``goals``: per goal vehicle ``reached`` (within ``tolerance`` at the
    end), ``time_reached`` (from when it stayed within it to the end; ``None`` if not) and
    ``final_distance`` [m]; with the count reached and the last arrival time."""
    goals = goals_of(task)
    t = np.asarray(t, dtype=float)
    dist = goal_distances(task, states, goals)
    vehicles = {}
    if dist.shape[0] == 0:
        vehicles = {vid: {'reached': False, 'time_reached': None, 'final_distance': None}
                    for vid in goals}
    else:
        inside = dist <= tolerance
        reached = inside[-1]
        # from the last step outside (each column's, counted from the end) to the end
        outside = ~inside[::-1]
        last_out = dist.shape[0] - 1 - np.argmax(outside, axis=0)
        since = np.where(outside.any(axis=0), t[np.minimum(last_out + 1, t.size - 1)], t[0])
        for vid, r, s, d in zip(goals, reached.tolist(), since.tolist(),
                                dist[-1].tolist()):
            vehicles[vid] = {'reached': r, 'time_reached': s if r else None,
                             'final_distance': d}
    times = [v['time_reached'] for v in vehicles.values() if v['reached']]
    return {'tolerance': float(tolerance), 'total': len(goals),
            'reached': sum(v['reached'] for v in vehicles.values()),
            'last_time_reached': max(times) if times else None, 'vehicles': vehicles}


def nominal_deviation(task, inputs, nominal):
    """Per vehicle whose nominal inputs were recorded: the mean and largest ``|u - u_nom|``
    [input units] over the steps (how far the filter moved it off the motion it was asked
    for)."""
    inputs, nominal = np.asarray(inputs, dtype=float), np.asarray(nominal, dtype=float)
    out = {}
    # the input slices tile the columns in task order: each vehicle's squared gaps summed
    # over its columns in one reduceat, over the vehicles with inputs
    own = [v for v in task.vehicles if v.model.n_inputs]
    if not own or nominal.shape[0] == 0:
        return out
    starts = np.array([task.input_slices[v.id].start for v in own], dtype=np.int64)
    finite = np.logical_and.reduceat(np.isfinite(nominal), starts, axis=1).all(axis=0)
    with np.errstate(invalid='ignore'):
        gap = inputs - nominal
        np.square(gap, out=gap)
        # (M, K): each vehicle's steps contiguous, summed as one vehicle's alone would be
        gap = np.sqrt(np.add.reduceat(gap, starts, axis=1)).T.copy()
    mean, top = gap.mean(axis=1).tolist(), gap.max(axis=1).tolist()
    for k in np.flatnonzero(finite).tolist():
        out[own[k].id] = {'mean': mean[k], 'max': top[k]}
    return out


def goal_line(goals, deadlocks, limit=6):
    """The one line ``coord sim`` and ``coord bringup`` print about arrival, e.g.
    ``goals: 16 of 16 reached by t = 9.4 s`` or ``goals: 6 of 8 reached (the rest within
    0.41 m of their goals); deadlock from t = 2.9 s: s0, s1 (sep_s0_s1)``; ``None`` without
    goals or deadlocks."""
    parts = []
    if goals and goals['total']:
        text = f"goals: {goals['reached']} of {goals['total']} reached"
        if goals['reached'] == goals['total'] and goals['last_time_reached'] is not None:
            text += f" by t = {goals['last_time_reached']:.1f} s"
        rest = unreached_line(goals)
        if rest:
            text += f' ({rest})'
        parts.append(text)
    for d in deadlocks:
        if d['end'] is not None:
            continue
        names = ', '.join(d['vehicles'][:limit]) + (', ...' if len(d['vehicles']) > limit
                                                    else '')
        rows = ', '.join(d['rows'][:3]) + (', ...' if len(d['rows']) > 3 else '')
        parts.append(f"deadlock from t = {d['start']:.1f} s: {names} ({rows})")
    resolved = [d for d in deadlocks if d['end'] is not None]
    if resolved:
        parts.append(f'{len(resolved)} deadlock{"s" if len(resolved) > 1 else ""} resolved')
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else parts[0] + '; ' + '; '.join(parts[1:])


def unreached_line(goals):
    """How close the vehicles that did not arrive came, e.g. ``the rest within 0.32 m of
    their goals`` (``None`` when every one arrived or no distances are known)."""
    missing = [v['final_distance'] for v in (goals or {}).get('vehicles', {}).values()
               if not v['reached'] and v.get('final_distance') is not None]
    if not missing:
        return None
    far = max(missing)
    if goals['total'] == 1:
        return f'{far:.2f} m from its goal'
    if goals['reached'] == 0:
        return f'all within {far:.2f} m of their goals'
    if len(missing) == 1:
        return f'the other within {far:.2f} m of its goal'
    return f'the rest within {far:.2f} m of their goals'


def run_failed_to_arrive(goals, deadlocks):
    """Whether a run ended short of the job: a goal not reached or a deadlock still open."""
    return bool((goals and goals['reached'] < goals['total'])
                or any(d['end'] is None for d in deadlocks))
