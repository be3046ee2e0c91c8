"""Figures of a run, like the paper's Figs. 2-4 (matplotlib, PNG, no screen needed).

* ``trajectories.png``: paths in the plane with heading arrows, goals as crosses;
* ``goals.png``: each goal vehicle's distance to its goal against ``goal_tolerance``, with
  the deadlocks of the run shaded;
* ``distances.png``: each distance against its band or its set value;
* ``visibility.png``: each visibility cosine ``<a, b_j>/|a|`` against ``cos(D)`` (and each
  bearing against its bounds);
* ``headings.png``: each heading difference against its band or offset;
* ``references.png``: reference inputs against the achieved ones (and the achieved speed);
* ``separation.png``: the smallest distance over all ``separation`` pairs against ``r``;
* ``margins.png``: every inequality row's value ``g`` (``<= 0`` holds; the separation rows
  of a fleet as one line, their largest ``g``), every row its own colour and line style;
* ``equalities.png``: every equality row's residual ``Phi`` (formations, headings, distances,
  references: ``0`` holds), one panel per unit.

Every title names the scenario; every axis has its unit.
"""
from pathlib import Path

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coord_ros.core.angles import wrap_array  # noqa: E402
from coord_ros.core.progress import goal_distances, goals_of  # noqa: E402
from coord_ros.core.scenario import parse_scenario  # noqa: E402

_COLORS = ['tab:red', 'tab:blue', 'tab:green', 'tab:orange', 'tab:purple', 'tab:brown',
           'tab:pink', 'tab:gray', 'tab:olive', 'tab:cyan']
_STYLES = ['-', '--', ':', '-.']


def _style(k):
    """A distinct (colour, line style) for the k-th line: 40 before any repeats."""
    return _COLORS[k % len(_COLORS)], _STYLES[(k // len(_COLORS)) % len(_STYLES)]


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _xy(run, vid):
    return run[f'{vid}.x'], run[f'{vid}.y']


def plot_run(run, out_dir):
    """Write the figures of a :class:`~coord_ros.timeseries.Run` into ``out_dir``.

    Returns the list of written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenario = parse_scenario(run.scenario_raw, Path(run.directory) / 'scenario.yaml')
    task = scenario.task
    t = run['t']
    global _NAME
    _NAME = scenario.name
    written = [_trajectories(run, task, out / 'trajectories.png', scenario.obstacles)]
    if goals_of(task):
        written.append(_goals(run, scenario, out / 'goals.png'))
    by_type = {}
    for c in task.constraints:
        by_type.setdefault(c.type_name, []).append(c)
    dist = by_type.get('distance', []) + by_type.get('distance_band', [])
    if dist:
        written.append(_panel(out / 'distances.png', 'Inter-vehicle distance', '|a_ij| [m]', t,
                              [_distance_series(run, c) for c in dist]))
    vis = by_type.get('visibility', []) + by_type.get('bearing', [])
    if vis:
        written.append(_panel(out / 'visibility.png', 'Visibility',
                              'cosine [-] or bearing [rad]', t,
                              [_visibility_series(run, c) for c in vis]))
    head = by_type.get('heading', []) + by_type.get('heading_band', [])
    if head:
        written.append(_panel(out / 'headings.png', 'Heading difference',
                              'theta_i - theta_j [rad]', t,
                              [_heading_series(run, c) for c in head]))
    seps = by_type.get('separation', [])
    if seps:
        written.append(_separation(run, seps, out / 'separation.png'))
    refs = by_type.get('reference', [])
    if refs:
        written.append(_references(run, task, refs, out / 'references.png'))
    written.append(_margins(run, task, out / 'margins.png'))
    if any(c.kind == 'equality' for c in task.constraints):
        written.append(_equalities(run, task, out / 'equalities.png'))
    return written


_NAME = ''


def _title(text):
    return f'{_NAME}: {text}' if _NAME else text


def _obstacles(ax, run, task, obstacles):
    """Each obstacle filled grey, and dashed the boundary its nearest vehicle may not cross
    (the obstacle grown by the smallest clearance any vehicle keeps from it); a moving
    obstacle where it started and ended, its centre's path dotted."""
    from matplotlib.patches import Circle, Polygon
    from coord_ros.core.constraints.obstacle import ObstacleClearance
    clear = {}
    for c in task.constraints:
        if isinstance(c, ObstacleClearance):
            clear[c.obstacle.name] = min(clear.get(c.obstacle.name, np.inf), c.clearance)
    t = run['t']
    for k, ob in enumerate(obstacles):
        c = clear.get(ob.name, 0.0)
        label = 'obstacles (dashed: clearance)' if k == 0 else None
        if ob.shape == 'circle':
            times = (t[0], t[-1]) if ob.moving else (t[-1],)
            for j, when in enumerate(times):
                (cx, cy), _ = ob.center_at(float(when))
                alpha = 0.5 if j == len(times) - 1 else 0.2
                ax.add_patch(Circle((cx, cy), ob.radius, color='0.5', alpha=alpha, lw=0,
                                    label=label if j == len(times) - 1 else None))
                ax.add_patch(Circle((cx, cy), ob.radius + c, fill=False, ls='--',
                                    color='0.4', lw=0.8))
            if ob.moving:
                path = np.array([ob.center_at(float(s))[0] for s in t])
                ax.plot(path[:, 0], path[:, 1], ':', color='0.4', lw=1)
            ax.annotate(ob.name, ob.center_at(float(t[-1]))[0], fontsize=7, ha='center',
                        va='center')
            continue
        v = np.asarray(ob.vertices, dtype=float)
        ax.add_patch(Polygon(v, closed=True, color='0.5', alpha=0.5, lw=0, label=label))
        ring = np.array(ob.grown_outline(c))
        if ring.size:
            ax.plot(ring[:, 0], ring[:, 1], '--', color='0.4', lw=0.8)
        ax.annotate(ob.name, v.mean(axis=0), fontsize=7, ha='center', va='center')


def _trajectories(run, task, path, obstacles=()):
    fig, ax = plt.subplots(figsize=(7, 6))
    _obstacles(ax, run, task, obstacles)
    colors = _COLORS if len(task.vehicles) <= len(_COLORS) else [
        plt.cm.tab20(k % 20) for k in range(len(task.vehicles))]
    for k, v in enumerate(task.vehicles):
        x, y = _xy(run, v.id)
        color = colors[k % len(colors)]
        ax.plot(x, y, color=color, lw=1.5, label=f'{v.id} ({v.model.kind})')
        ax.plot(x[0], y[0], 'o', color=color, ms=5)
        if 'goal' in dict(v.nominal):
            gx, gy = v.nominal['goal']
            ax.plot(gx, gy, 'x', color=color, ms=7, mew=2)
        if f'{v.id}.theta' in run:
            th = run[f'{v.id}.theta']
            idx = np.linspace(0, len(x) - 1, 15).astype(int)
            ax.quiver(x[idx], y[idx], np.cos(th[idx]), np.sin(th[idx]), color=color,
                      angles='xy', scale_units='xy', scale=4.0, width=0.004)
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(_title(trajectory_title(task)))
    ax.grid(True, alpha=0.3)
    if len(task.vehicles) > 4:          # a crowd fills the middle: legend beside the plot
        ax.legend(loc='center left', bbox_to_anchor=(1.0, 0.5), fontsize=7,
                  ncol=1 + len(task.vehicles) // 25)
    else:
        ax.legend(loc='best', fontsize=8)
    return _save(fig, path)


def trajectory_title(task):
    """What trajectories.png marks: starts, and headings and goals where there are any."""
    marks = ['o: start']
    if any('theta' in v.model.state_names for v in task.vehicles):
        marks.append('arrows: headings')
    if goals_of(task):
        marks.append('x: goals')
    return f'trajectories ({", ".join(marks)})'


def _goals(run, scenario, path):
    """Distance to goal [m] per goal vehicle, the tolerance, and the run's deadlocks."""
    task, t = scenario.task, run['t']
    states = np.stack([run[name] for name in task.variables], axis=1)
    dist = goal_distances(task, states)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    names = list(goals_of(task))
    for k, vid in enumerate(names):
        color, style = _style(k)
        ax.plot(t, dist[:, k], color=color, ls=style, lw=1.2,
                label=vid if len(names) <= 12 else None)
    ax.axhline(scenario.goal_tolerance, color='k', ls='--', lw=1,
               label=f'goal_tolerance {scenario.goal_tolerance:g} m')
    for k, d in enumerate(run.summary.get('deadlocks', [])):
        end = t[-1] if d['end'] is None else d['end']
        ax.axvspan(d['start'], end, color='tab:red', alpha=0.15,
                   label='deadlock' if k == 0 else None)
    goals = run.summary.get('goals')
    reached = (f"{goals['reached']} of {goals['total']} reached" if goals else '')
    ax.set_yscale('symlog', linthresh=max(scenario.goal_tolerance, 1e-3))
    ax.set_xlabel('t [s]')
    ax.set_ylabel('distance to goal [m]')
    ax.set_title(_title(f'distance to goal ({reached})' if reached else 'distance to goal'))
    ax.grid(True, alpha=0.3)
    ax.legend(loc='center left', bbox_to_anchor=(1.0, 0.5), fontsize=7)
    return _save(fig, path)


def _offset(run, c):
    i, j = c.vehicles
    (xi, yi), (xj, yj) = _xy(run, i), _xy(run, j)
    return xi - xj, yi - yj


def _distance_series(run, c):
    ax_, ay_ = _offset(run, c)
    bounds = ([c.lower, c.upper] if c.type_name == 'distance_band' else [c.distance])
    return c.name, np.hypot(ax_, ay_), bounds


def _visibility_series(run, c):
    i, j = c.vehicles
    ax_, ay_ = _offset(run, c)
    th = run[f'{j}.theta']
    if c.type_name == 'visibility':
        r = np.maximum(np.hypot(ax_, ay_), 1e-12)
        cosine = (ax_ * np.cos(th) + ay_ * np.sin(th)) / r
        return f'{c.name}: <a,b_{j}>/|a|', cosine, [np.cos(c.angle)]
    beta = wrap_array(np.arctan2(ay_, ax_) - th)
    return f'{c.name}: bearing [rad]', beta, [c.lower, c.upper]


def _heading_series(run, c):
    i, j = c.vehicles
    diff = wrap_array(run[f'{i}.theta'] - run[f'{j}.theta'])
    bounds = [c.lower, c.upper] if c.type_name == 'heading_band' else [c.offset]
    return c.name, diff, bounds


def _panel(path, title, ylabel, t, series):
    fig, axes = plt.subplots(len(series), 1, figsize=(8, 2.4 * len(series) + 0.6),
                             sharex=True, squeeze=False)
    for ax, (name, values, bounds) in zip(axes[:, 0], series):
        ax.plot(t, values, color='tab:blue', lw=1.2, label=name)
        for b in bounds:
            ax.axhline(b, color='k', ls='--', lw=0.9)
        ax.set_ylabel(ylabel or 'value')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle(_title(title + ' (dashed: bounds)'))
    return _save(fig, path)


def _references(run, task, refs, path):
    fig, axes = plt.subplots(len(refs), 1, figsize=(8, 3.0 * len(refs) + 0.5), squeeze=False)
    t = run['t']
    for ax, c in zip(axes[:, 0], refs):
        vid = c.vehicles[0]
        for k, name in enumerate(c.row_labels):
            color = _COLORS[(k + 1) % len(_COLORS)]
            ax.plot(t, run[f'reference:{c.row_names[k]}'], 'k-', lw=2.5, alpha=0.35)
            ax.plot(t, run[f'{vid}.input.{name}'], color=color, lw=1.1,
                    label=f'{vid} {name} (achieved)')
        if f'{vid}.x_dot' in run:
            speed = np.hypot(run[f'{vid}.x_dot'], run[f'{vid}.y_dot'])
            ax.plot(t, speed, color='tab:gray', lw=0.8, ls=':', label=f"{vid} |(x', y')|")
        ax.set_title(_title(f'{c.name}: reference (thick grey) vs achieved'))
        ax.set_ylabel('input [input units]')
        ax.set_xlabel('t [s]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    return _save(fig, path)


def _separation(run, seps, path):
    """The closest pair over time: ``min_ij |a_ij|`` against each distance ``r`` kept."""
    fig, ax = plt.subplots(figsize=(8, 4))
    t = run['t']
    gaps = np.array([np.hypot(*_offset(run, c)) for c in seps])
    closest = np.argmin(gaps, axis=0)
    ax.plot(t, gaps.min(axis=0), color='tab:blue', lw=1.3,
            label=f'closest of {len(seps)} pairs')
    for r in sorted({c.distance for c in seps}):
        ax.axhline(r, color='k', ls='--', lw=0.9, label=f'r = {r:g} m')
    k = int(np.argmin(gaps.min(axis=0)))
    pair = seps[closest[k]].vehicles
    ax.plot(t[k], gaps[closest[k], k], 'o', color='tab:red',
            label=f'minimum {gaps[closest[k], k]:.3f} m ({pair[0]}, {pair[1]}, t = {t[k]:.2f} s)')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('distance [m]')
    ax.set_title(_title('separation: the closest pair (dashed: kept distance)'))
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return _save(fig, path)


def _margins(run, task, path):
    rows = []
    seps = [c for c in task.constraints if c.type_name == 'separation']
    if seps:
        worst = np.max([run[f'value:{c.name}'] for c in seps], axis=0)
        rows.append((f'separation (largest g of {len(seps)} pairs) [m]', worst))
    for c in task.constraints:
        if c.kind != 'inequality' or c.type_name == 'separation':
            continue
        for name in c.row_names:
            rows.append((f'{name} [{c.units}]' if c.units else name, run[f'value:{name}']))
    fig, ax = plt.subplots(figsize=(8 + (2.5 if len(rows) > 8 else 0), 4.5))
    t = run['t']
    for k, (label, values) in enumerate(rows):
        color, ls = _style(k)
        ax.plot(t, values, lw=1.0, color=color, ls=ls, label=label)
    ax.axhline(0.0, color='k', lw=1.0)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('g [row units, in the legend]')
    ax.set_title(_title('inequality rows g <= 0'))
    ax.grid(True, alpha=0.3)
    if len(rows) > 8:       # many rows: a legend beside the axes, in columns, all readable
        ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=7,
                  ncol=1 + len(rows) // 20)
    else:
        ax.legend(loc='best', fontsize=7, ncol=2)
    return _save(fig, path)


def _equalities(run, task, path):
    """Every equality row's residual ``Phi`` over time (0 holds), one panel per unit."""
    by_unit = {}
    for c in task.constraints:
        if c.kind != 'equality':
            continue
        for name in c.row_names:
            by_unit.setdefault(c.units or 'row units', []).append(name)
    t = run['t']
    fig, axes = plt.subplots(len(by_unit), 1, figsize=(8, 2.6 * len(by_unit) + 0.8),
                             sharex=True, squeeze=False)
    k = 0
    for ax, (unit, names) in zip(axes[:, 0], by_unit.items()):
        for name in names:
            color, ls = _style(k)
            k += 1
            ax.plot(t, run[f'value:{name}'], lw=1.0, color=color, ls=ls, label=name)
        ax.axhline(0.0, color='k', lw=0.8)
        ax.set_ylabel(f'Phi [{unit}]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle(_title('equality residuals Phi = 0 (references: tracking residual)'))
    return _save(fig, path)
