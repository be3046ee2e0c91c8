"""Figures of a run, like the paper's Figs. 2-4 (matplotlib, PNG, no screen needed).

* ``trajectories.png``: paths in the plane with heading arrows, goals as crosses;
* ``goals.png``: each goal vehicle's distance to its goal against ``goal_tolerance``, with
  the deadlocks of the run shaded;
* ``distances.png``: each distance against its band or its set value;
* ``visibility.png``: each visibility cosine ``<a, b_j>/|a|`` against ``cos(D)`` (and each
  bearing against its bounds);
* ``headings.png``: each heading difference against its band or offset;
* ``references.png``: reference inputs against the achieved ones (and the achieved speed);
* ``separation.png``: each separation family's closest pair over time (and the closest of the
  separations written out one by one) against ``r``;
* ``margins.png``: every inequality row's value ``g`` (``<= 0`` holds; the separation rows
  of a fleet as one line, their largest ``g``), every row its own colour and line style;
* ``equalities.png``: every equality row's residual ``Phi`` (formations, headings, distances,
  references: ``0`` holds), one panel per unit;
* ``animation.gif`` (``animate``; ``animation.mp4`` where ``ffmpeg`` is installed): the
  vehicles over time, coloured by model, each inside a disc of half the separation it keeps
  (two discs touch when a pair is at its distance), with the obstacles.

A fleet (more than :data:`FLEET` vehicles) is drawn as a fleet: paths coloured by model with
one legend entry per model, the distance to goal as its spread over the vehicles with the
count arrived, each pair family as its closest pair over time (a run recorded by family,
:mod:`coord_ros.core.recording`, gives exactly that; one with every row gives it from the
rows). Every title names the scenario; every axis has its unit.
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


#: Above this many vehicles the figures show the fleet, not one line per vehicle.
FLEET = 20
#: The most frames an animation gets (evenly spread over the recorded steps).
FRAMES = 150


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


def plot_run(run, out_dir, animate=False, progress=None):
    """Write the figures of a :class:`~coord_ros.timeseries.Run` into ``out_dir`` (with
    ``animate``, the animation too; ``progress(done, total)``: told each frame drawn).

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
        written.append(_separation(run, task, seps, out / 'separation.png'))
    refs = by_type.get('reference', [])
    if refs:
        written.append(_references(run, task, refs, out / 'references.png'))
    written.append(_margins(run, task, out / 'margins.png'))
    if any(c.kind == 'equality' for c in task.constraints):
        written.append(_equalities(run, task, out / 'equalities.png'))
    if animate:
        written.append(animate_run(run, scenario, out, progress=progress))
    return [p for p in written if p is not None]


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


def _models(task):
    """``{model kind: [vehicle, ...]}`` in task order, and a colour per kind."""
    kinds = {}
    for v in task.vehicles:
        kinds.setdefault(v.model.kind, []).append(v)
    return kinds, {kind: _COLORS[k % len(_COLORS)] for k, kind in enumerate(kinds)}


def _fleet_trajectories(run, task, path, obstacles=()):
    """A fleet's paths, one colour per model (a legend entry each, with its count), starts
    as dots and goals as crosses."""
    from matplotlib.collections import LineCollection
    fig, ax = plt.subplots(figsize=(8, 7))
    _obstacles(ax, run, task, obstacles)
    kinds, colors = _models(task)
    lw = 0.6 if len(task.vehicles) <= 200 else 0.35
    for kind, vehicles in kinds.items():
        color = colors[kind]
        paths = [np.column_stack(_xy(run, v.id)) for v in vehicles]
        ax.add_collection(LineCollection(paths, colors=color, linewidths=lw, alpha=0.8,
                                         label=f'{kind} ({len(vehicles)})'))
        starts = np.array([p[0] for p in paths])
        ax.plot(starts[:, 0], starts[:, 1], 'o', color=color, ms=1.5)
        goals = np.array([v.nominal['goal'] for v in vehicles if 'goal' in dict(v.nominal)],
                         dtype=float).reshape(-1, 2)
        if goals.size:
            ax.plot(goals[:, 0], goals[:, 1], 'x', color=color, ms=2.5, mew=0.8)
    ax.autoscale()
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(_title(f'{len(task.vehicles)} vehicles, '
                        + trajectory_title(task).replace('arrows: headings, ', '')
                        .replace(', arrows: headings', '')))
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', bbox_to_anchor=(1.0, 1.0), fontsize=8, title='model')
    return _save(fig, path)


def _trajectories(run, task, path, obstacles=()):
    if len(task.vehicles) > FLEET:
        return _fleet_trajectories(run, task, path, obstacles)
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
    names = list(goals_of(task))
    if len(names) > FLEET:
        return _fleet_goals(run, scenario, dist, path)
    fig, ax = plt.subplots(figsize=(8, 4.5))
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


def _deadlock_spans(ax, run, t):
    for k, d in enumerate(run.summary.get('deadlocks', [])):
        end = t[-1] if d['end'] is None else d['end']
        ax.axvspan(d['start'], end, color='tab:red', alpha=0.15,
                   label='deadlock' if k == 0 else None)


def _fleet_goals(run, scenario, dist, path):
    """A fleet's distance to goal as its spread (median, 10-90 % and the farthest) and, on
    the right axis, how many are within ``goal_tolerance``."""
    t, tol = run['t'], scenario.goal_tolerance
    fig, ax = plt.subplots(figsize=(9, 4.5))
    lo, mid, hi = np.percentile(dist, [10, 50, 90], axis=1)
    ax.fill_between(t, lo, hi, color='tab:blue', alpha=0.25, lw=0, label='10-90 % of vehicles')
    ax.plot(t, mid, color='tab:blue', lw=1.5, label='median')
    ax.plot(t, dist.max(axis=1), color='tab:blue', lw=0.9, ls='--', label='farthest')
    ax.axhline(tol, color='k', ls=':', lw=1, label=f'goal_tolerance {tol:g} m')
    _deadlock_spans(ax, run, t)
    ax.set_yscale('symlog', linthresh=max(tol, 1e-3))
    ax.set_xlabel('t [s]')
    ax.set_ylabel('distance to goal [m]')
    right = ax.twinx()
    right.plot(t, (dist <= tol).sum(axis=1), color='tab:green', lw=1.5,
               label=f'within tolerance (of {dist.shape[1]})')
    right.set_ylim(0, dist.shape[1] * 1.05)
    right.set_ylabel('vehicles within tolerance [-]')
    goals = run.summary.get('goals')
    reached = (f"{goals['reached']} of {goals['total']} reached" if goals else
               f'{int((dist[-1] <= tol).sum())} of {dist.shape[1]} within tolerance')
    ax.set_title(_title(f'distance to goal ({reached})'))
    ax.grid(True, alpha=0.3)
    lines = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc='center left',
              bbox_to_anchor=(1.12, 0.5), fontsize=8)
    return _save(fig, path)


def family_series(run, task):
    """Each pair family's largest row value per recorded step, ``{name: (g, pair)}`` (the
    pair: the constraint holding it, ``''`` where no row was within reach): the run's
    ``family:`` columns where it was recorded by family, else the same reduction
    (:func:`~coord_ros.core.recording.family_stats`) of its ``value:`` columns."""
    from coord_ros.core.recording import family_stats
    fams = {}
    for c in task.constraints:
        if c.family is not None and getattr(type(c), 'prunable', False):
            fams.setdefault(c.family, []).append(c)
    out = {}
    for name, members in fams.items():
        if f'family:{name}.g' in run:
            out[name] = (run[f'family:{name}.g'], run[f'family:{name}.pair'])
            continue
        cols = [f'value:{c.name}' for c in members]
        if not all(col in run for col in cols):
            continue                               # recorded with no rows
        V = np.array([run[col] for col in cols])   # (pairs, K)
        K = V.shape[1]
        rows = np.tile(np.arange(len(members)), K)
        steps = np.repeat(np.arange(K), len(members))
        best, arg, _ = family_stats(steps, rows, V.T.reshape(-1), K, 0.0)
        out[name] = (best, np.array([members[a].name if a >= 0 else '' for a in arg]))
    return out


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


def _separation(run, task, seps, path):
    """Each separation family's closest pair over time (from :func:`family_series`: its
    recorded closest, or the largest of its recorded rows), and the closest of the
    separations not in a family, against each distance ``r`` kept; ``None`` for a run
    recorded with neither."""
    series = family_series(run, task)
    single = [c for c in seps if c.family is None]
    if not single and not any(c.family in series for c in seps):
        return None                          # recorded without rows: nothing to draw
    fig, ax = plt.subplots(figsize=(8, 4))
    t = run['t']
    by_name = {c.name: c for c in seps}
    worst = None
    k = 0
    for name, (g, pair) in series.items():
        members = [c for c in seps if c.family == name]
        if not members:
            continue
        r = members[0].distance
        with np.errstate(invalid='ignore'):
            d = np.sqrt(np.maximum(r * r - 2.0 * np.where(np.isfinite(g), g, np.nan), 0.0))
        color, ls = _style(k)
        k += 1
        ax.plot(t, d, color=color, ls=ls, lw=1.3,
                label=f'{name}: closest of {len(members)} pairs')
        if np.any(np.isfinite(d)):
            j = int(np.nanargmin(d))
            if worst is None or d[j] < worst[0]:
                worst = (d[j], t[j], by_name[pair[j]].vehicles)
    if single:
        gaps = np.array([np.hypot(*_offset(run, c)) for c in single])
        color, ls = _style(k)
        ax.plot(t, gaps.min(axis=0), color=color, ls=ls, lw=1.3,
                label=f'closest of {len(single)} separations')
        j = int(np.argmin(gaps.min(axis=0)))
        q = int(np.argmin(gaps[:, j]))
        if worst is None or gaps[q, j] < worst[0]:
            worst = (gaps[q, j], t[j], single[q].vehicles)
    for r in sorted({c.distance for c in seps}):
        ax.axhline(r, color='k', ls='--', lw=0.9, label=f'r = {r:g} m')
    if worst is not None:
        d, when, pair = worst
        ax.plot(when, d, 'o', color='tab:red',
                label=f'minimum {d:.3f} m ({pair[0]}, {pair[1]}, t = {when:.2f} s)')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('distance [m]')
    ax.set_title(_title('separation: the closest pair (dashed: kept distance)'))
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return _save(fig, path)


def _margins(run, task, path):
    rows = []
    seps = [c for c in task.constraints if c.type_name == 'separation']
    series = family_series(run, task)
    size = {}
    for c in task.constraints:
        if c.family is not None:
            size[c.family] = size.get(c.family, 0) + c.n_rows
    # a large family, or one recorded by family, as one line: its largest g
    whole = {name for name in series
             if size.get(name, 0) > FLEET or f'family:{name}.g' in run}
    if seps and all(f'value:{c.name}' in run for c in seps) and len(task.vehicles) <= FLEET:
        worst = np.max([run[f'value:{c.name}'] for c in seps], axis=0)
        rows.append((f'separation (largest g of {len(seps)} pairs) [m^2]', worst))
        whole -= {c.family for c in seps}
    else:
        single = [c for c in seps if c.family is None]
        if single:
            worst = np.max([run[f'value:{c.name}'] for c in single], axis=0)
            rows.append((f'separation (largest g of {len(single)} pairs) [m^2]', worst))
        whole |= {c.family for c in seps if c.family in series}
    for name in sorted(whole):
        g = series[name][0]
        rows.append((f'{name} (largest g of {size[name]} rows)',
                     np.where(np.isfinite(g), g, np.nan)))
    for c in task.constraints:
        if c.kind != 'inequality' or c.type_name == 'separation' or c.family in whole:
            continue
        for name in c.row_names:
            if f'value:{name}' in run:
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


def animate_run(run, scenario, out_dir, frames=FRAMES, progress=None):
    """The run as an animation (module docstring): ``animation.mp4`` where ``ffmpeg`` is
    on the path, else ``animation.gif`` (Pillow); at most ``frames`` frames, evenly over
    the recorded steps, at the run's pace. Returns the path written."""
    import shutil
    from matplotlib.animation import FFMpegWriter, PillowWriter
    from matplotlib.collections import EllipseCollection
    from matplotlib.patches import Circle
    task, t = scenario.task, run['t']
    picks = np.unique(np.linspace(0, len(t) - 1, min(frames, len(t))).round().astype(int))
    fps = max(1.0, min(20.0, (len(picks) - 1) / max(t[-1] - t[0], 1e-9)))
    kinds, colors = _models(task)
    xy = np.stack([np.column_stack(_xy(run, v.id)) for v in task.vehicles], axis=1)
    r = min((c.distance for c in task.constraints if c.type_name == 'separation'),
            default=None)
    fig, ax = plt.subplots(figsize=(8, 6.5))
    static = [ob for ob in scenario.obstacles if not ob.moving]
    _obstacles(ax, run, task, static)
    moving = [(ob, ax.add_patch(Circle(ob.center_at(float(t[0]))[0], ob.radius, color='0.5',
                                       alpha=0.5, lw=0)))
              for ob in scenario.obstacles if ob.moving]
    color = np.array([colors[v.model.kind] for v in task.vehicles], dtype=object)
    dot = 2.0 if len(task.vehicles) > 200 else 4.0
    dots = ax.scatter(xy[0, :, 0], xy[0, :, 1], s=dot ** 2, c=list(color), zorder=3)
    discs = None
    if r is not None:
        discs = EllipseCollection(np.full(len(task.vehicles), r), np.full(len(task.vehicles), r),
                                  np.zeros(len(task.vehicles)), units='xy', offsets=xy[0],
                                  offset_transform=ax.transData, facecolors='none',
                                  edgecolors=list(color), linewidths=0.5, alpha=0.7)
        ax.add_collection(discs)
    goals = goals_of(task)
    if goals:
        g = np.array(list(goals.values()))
        ax.plot(g[:, 0], g[:, 1], 'x', color='0.3', ms=3 if len(goals) > FLEET else 6, mew=0.8)
    pad = (r or 0.0) + 0.5
    ax.set_xlim(xy[..., 0].min() - pad, xy[..., 0].max() + pad)
    ax.set_ylim(xy[..., 1].min() - pad, xy[..., 1].max() + pad)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.3)
    for kind in kinds:
        ax.plot([], [], 'o', color=colors[kind], label=f'{kind} ({len(kinds[kind])})')
    if r is not None:
        ax.plot([], [], 'o', mfc='none', color='0.3', label=f'disc of r/2 = {r / 2:g} m')
    ax.legend(loc='upper left', bbox_to_anchor=(1.0, 1.0), fontsize=8)
    title = ax.set_title('')
    fig.tight_layout()
    mp4 = shutil.which('ffmpeg') is not None
    path = Path(out_dir) / ('animation.mp4' if mp4 else 'animation.gif')
    writer = FFMpegWriter(fps=fps) if mp4 else PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for n, k in enumerate(picks):
            dots.set_offsets(xy[k])
            if discs is not None:
                discs.set_offsets(xy[k])
            for ob, patch in moving:
                patch.center = ob.center_at(float(t[k]))[0]
            title.set_text(_title(f't = {t[k]:.2f} s'))
            writer.grab_frame()
            if progress is not None:
                progress(n + 1, len(picks))
    plt.close(fig)
    return path
