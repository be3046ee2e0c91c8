"""Reading rosbag2 bags of coord topics (with ``rosbags``, no ROS needed) into a
:class:`~coord_ros.timeseries.Run`, so that ``coord plot`` draws a bag like a ``coord sim`` run.

Works on bags written by ``coord bringup --record`` (which store ``scenario.yaml`` beside the
MCAP file) and on bags made by ``ros2 bag record`` of the same topics (give the scenario).
Rows come from each vehicle's ``state`` messages; a step is a stamp at which every vehicle
reported (lock-step), or, for free-running bags, the leader-paced sequence of the first
vehicle's messages with every other vehicle's latest state.
"""
from pathlib import Path

import numpy as np

from coord_ros.core.errors import CoordError
from coord_ros.core.scenario import parse_scenario, read_yaml
from coord_ros.timeseries import Run, SCENARIO


def is_bag(path):
    return (Path(path) / 'metadata.yaml').is_file()


def read_states(path, task):
    """``{id: [(stamp_ns, p, pdot)]}`` of every vehicle's ``state`` messages, in stamp order,
    one per stamp (a lock-step tick re-sent after a stall repeats identical messages)."""
    from rosbags.highlevel import AnyReader
    out = {v.id: [] for v in task.vehicles}
    with AnyReader([Path(path)]) as reader:
        # the run's namespace ('' or /fleetA, coord bringup --namespace): the prefix under
        # which every vehicle of the scenario has its state topic
        names = {c.topic for c in reader.connections}
        first = f'/{task.ids[0]}/state'
        prefixes = sorted(t[:-len(first)] for t in names if t.endswith(first))
        ns = next((p for p in prefixes
                   if all(f'{p}/{vid}/state' in names for vid in task.ids)), '')
        topics = {f'{ns}/{v.id}/state': v.id for v in task.vehicles}
        conns = [c for c in reader.connections if c.topic in topics]
        if not conns:
            raise CoordError(f'{path}: no /<vehicle>/state topic of this scenario in the bag')
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if len(msg.velocity) == 0:
                continue
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            out[topics[conn.topic]].append((stamp, np.array(msg.position, dtype=float),
                                            np.array(msg.velocity, dtype=float)))
    for vid, msgs in out.items():
        unique = {}
        for m in msgs:
            unique.setdefault(m[0], m)
        out[vid] = [unique[s] for s in sorted(unique)]
        names = task.by_id[vid].model.state_names
        if 'theta' in names and out[vid]:       # published wrapped: the continuous angle
            k = names.index('theta')
            theta = np.unwrap([p[k] for _, p, _ in out[vid]])
            start = float(task.by_id[vid].initial[k])      # from the scenario's own turn
            theta += 2.0 * np.pi * np.round((start - theta[0]) / (2.0 * np.pi))
            for (_, p, _), th in zip(out[vid], theta):
                p[k] = th
    return out


def read_bag(path, scenario_file=None):
    """A :class:`~coord_ros.timeseries.Run` built from a bag (and its scenario)."""
    from coord_ros.paths import find_scenario, scenario_hint
    path = Path(path)
    source = find_scenario(scenario_file) if scenario_file else path / SCENARIO
    if scenario_file and not source.is_file():
        raise CoordError(f'--scenario {scenario_file}: no such file{scenario_hint(scenario_file)}')
    if not source.is_file():
        raise CoordError(f'{path}: no {SCENARIO} in the bag folder; give the scenario with '
                         '--scenario FILE_OR_NAME')
    raw = read_yaml(source.read_text())
    scenario = parse_scenario(raw, source)
    task = scenario.task
    series = read_states(path, task)
    empty = [vid for vid, s in series.items() if not s]
    if empty:
        raise CoordError(f'{path}: no state messages with velocity from {", ".join(empty)}')
    common = set.intersection(*({s for s, _, _ in v} for v in series.values()))
    if len(common) >= 2:                                 # lock-step: one row per shared stamp
        stamps = sorted(common)
        rows = {vid: {s: (p, d) for s, p, d in v} for vid, v in series.items()}
        table = {vid: [rows[vid][s] for s in stamps] for vid in series}
        t0 = 0
    else:                                                # free-running: pace by the first vehicle
        first = task.ids[0]
        stamps = [s for s, _, _ in series[first]]
        table = {}
        for vid, msgs in series.items():
            times = np.array([s for s, _, _ in msgs])
            idx = np.clip(np.searchsorted(times, stamps, side='right') - 1, 0, len(msgs) - 1)
            table[vid] = [(msgs[i][1], msgs[i][2]) for i in idx]
        t0 = stamps[0]
    columns = {'t': (np.array(stamps, dtype=float) - t0) * 1e-9}
    for v in task.vehicles:
        P = np.array([p for p, _ in table[v.id]])
        D = np.array([d for _, d in table[v.id]])
        for k, name in enumerate(v.model.state_names):
            columns[f'{v.id}.{name}'] = P[:, k]
            columns[f'{v.id}.{name}_dot'] = D[:, k]
        U = np.array([v.model.inputs_from_velocity(p, d)[0] for p, d in table[v.id]])
        for k, name in enumerate(v.model.input_names):
            columns[f'{v.id}.input.{name}'] = U[:, k]
    for c in task.constraints:
        vals, refs = [], []
        for i, t in enumerate(columns['t']):
            states = {vid: table[vid][i][0] for vid in task.ids}
            if c.order == 0:
                vals.append(task.evaluate_states(c, states, t).value)
            else:
                vid = c.vehicles[0]
                vals.append(c.rate(states[vid], table[vid][i][1], t=t))
                refs.append(c.reference(t))
        vals = np.array(vals, dtype=float).reshape(len(columns['t']), c.n_rows)
        for k, name in enumerate(c.row_names):
            columns[f'value:{name}'] = vals[:, k]
            if refs:
                columns[f'reference:{name}'] = np.array(refs)[:, k]
    return Run(path, columns, {}, raw)


def read_command_bag(path, task):
    """The planner commands recorded in a bag (each commanded vehicle's ``nominal_cmd_vel``,
    TwistStamped) as a :class:`~coord_ros.core.commands.CommandLog`, timed from the run's
    start: the first recorded ``state`` stamp (0 in lock-step), else the first command's.
    Raises :class:`CoordError` when the bag holds none."""
    from rosbags.highlevel import AnyReader
    from coord_ros.core.commands import commanded, CommandLog
    wanted = [v.id for v in task.vehicles if commanded(v)]
    rows, first_state = [], None
    with AnyReader([Path(path)]) as reader:
        names = {c.topic for c in reader.connections}
        ns = next((t[:-len(f'/{wanted[0]}/nominal_cmd_vel')] for t in sorted(names)
                   if wanted and t.endswith(f'/{wanted[0]}/nominal_cmd_vel')), '')
        topics = {f'{ns}/{vid}/nominal_cmd_vel': vid for vid in wanted}
        states = {f'{ns}/{v.id}/state' for v in task.vehicles}
        conns = [c for c in reader.connections if c.topic in topics or c.topic in states]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            if conn.topic in states:
                first_state = stamp if first_state is None else min(first_state, stamp)
                continue
            t = msg.twist
            rows.append((stamp, topics[conn.topic], t.linear.x, t.linear.y, t.angular.z))
    if not rows:
        raise CoordError(f'{path}: no nominal_cmd_vel of a vehicle with nominal: topic in the '
                         f'bag (vehicles that take commands: {", ".join(wanted) or "none"})')
    origin = first_state if first_state is not None else min(r[0] for r in rows)
    return CommandLog([((s - origin) * 1e-9, vid, lx, ly, az) for s, vid, lx, ly, az in rows])


def read_commands(path, task):
    """A command log from a CSV file or a bag directory (:func:`read_command_bag`)."""
    if is_bag(path):
        return read_command_bag(path, task)
    from coord_ros.core.commands import read_command_log
    return read_command_log(path, task)
