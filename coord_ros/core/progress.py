"""Progress of a run: whether the vehicles got where they were going, and how far the filter
moved them off their nominal.

Safety is half the job: a run that keeps every row but leaves its vehicles short of their
goals (a stalled crowd, :mod:`coord_ros.core.deadlock`) has failed. For every vehicle whose
scenario nominal is a goal (``nominal: {goal: [x, y]}``) :func:`goal_report` gives its
distance to the goal over the run and whether it ended within ``goal_tolerance`` (default
:data:`GOAL_TOLERANCE`); for any nominal, :func:`nominal_deviation` measures
``|u - u_nom|`` per vehicle.
"""
import numpy as np

#: Distance to its goal [m] within which a vehicle has arrived (scenario key ``goal_tolerance``).
GOAL_TOLERANCE = 0.05


def goals_of(task):
    """``{id: (x, y)}`` of the vehicles whose nominal is a goal, in task order."""
    return {v.id: tuple(float(g) for g in v.nominal['goal']) for v in task.vehicles
            if 'goal' in dict(v.nominal)}


def goal_distances(task, states):
    """Distance [m] of each goal vehicle to its goal at each recorded state: ``(K, M)`` with
    the vehicles of :func:`goals_of` as columns."""
    goals = goals_of(task)
    states = np.asarray(states, dtype=float)
    out = np.zeros((states.shape[0], len(goals)))
    for col, (vid, (gx, gy)) in enumerate(goals.items()):
        model, start = task.by_id[vid].model, task.state_slices[vid].start
        x = states[:, start + model.index('x')]
        y = states[:, start + model.index('y')]
        out[:, col] = np.hypot(x - gx, y - gy)
    return out


def goal_report(task, t, states, tolerance=GOAL_TOLERANCE):
    """``summary.json``'s ``goals``: per goal vehicle ``reached`` (within ``tolerance`` at the
    end), ``time_reached`` (from when it stayed within it to the end; ``None`` if not) and
    ``final_distance`` [m]; with the count reached and the last arrival time."""
    goals = goals_of(task)
    t = np.asarray(t, dtype=float)
    dist = goal_distances(task, states)
    vehicles = {}
    for col, vid in enumerate(goals):
        d = dist[:, col]
        if d.size == 0:
            vehicles[vid] = {'reached': False, 'time_reached': None, 'final_distance': None}
            continue
        inside = d <= tolerance
        reached = bool(inside[-1])
        since = None
        if reached:
            outside = np.flatnonzero(~inside)
            since = float(t[outside[-1] + 1]) if outside.size else float(t[0])
        vehicles[vid] = {'reached': reached, 'time_reached': since,
                         'final_distance': float(d[-1])}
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
    for v in task.vehicles:
        cols = task.input_slices[v.id]
        nom = nominal[:, cols]
        if nom.size == 0 or not np.all(np.isfinite(nom)):
            continue
        gap = np.linalg.norm(inputs[:, cols] - nom, axis=1)
        out[v.id] = {'mean': float(np.mean(gap)), 'max': float(np.max(gap))}
    return out


def goal_line(goals, deadlocks, limit=6):
    """The one line ``coord sim`` and ``coord bringup`` print about arrival, e.g.
    ``goals: 16 of 16 reached by t = 9.4 s`` or ``goals: 0 of 8 reached; deadlock from
    t = 2.9 s: s0, s1, ... (sep_s0_s1, ...)``; ``None`` without goals or deadlocks."""
    parts = []
    if goals and goals['total']:
        text = f"goals: {goals['reached']} of {goals['total']} reached"
        if goals['reached'] == goals['total'] and goals['last_time_reached'] is not None:
            text += f" by t = {goals['last_time_reached']:.1f} s"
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


def run_failed_to_arrive(goals, deadlocks):
    """Whether a run ended short of the job: a goal not reached or a deadlock still open."""
    return bool((goals and goals['reached'] < goals['total'])
                or any(d['end'] is None for d in deadlocks))
