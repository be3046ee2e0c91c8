"""The distributed filter on ROS: no coordinator, one controller node per
vehicle (``/<id>/controller``) hearing its partners' states and commanding only its vehicle.

Lock-step, the 16-vehicle mixed swap equals ``coord sim`` (distributed) to 1e-9, composed and
as one process per robot; free-running (two platoons of four passing on interleaved lanes:
sixteen robot processes saturate two cores), every pair stays apart (the monitor) and every
vehicle arrives; a controller whose partner falls silent holds its safe inputs and says whom it
misses; with a listen radius it stops hearing far partners.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import re
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.distributed import listen_floor  # noqa: E402
from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.nodes.executor import LeanExecutor  # noqa: E402
from coord_ros.orchestration.graph import node_specs, robot_processes  # noqa: E402
from ros_helpers import (  # noqa: E402
    assert_bag_equals_sim, finished, private_context, private_domain, SCEN, spin, start_bringup,
    wait_no_processes, within)

SWAP = SCEN / 'swap_sixteen_mixed.yaml'
#: free-running, a fleet that fits two cores (sixteen robot processes at 25 Hz saturate them:
#: a saturated machine stalls a process for 0.4 s at a time, which no controller rides out)
LANES = SCEN / 'lanes_eight_mixed.yaml'
DURATION = 4.0                  # 100 steps: the crowd's rows bind from about 2 s on


def test_a_distributed_scenario_gets_a_controller_per_vehicle_and_no_coordinator():
    scenario = load_scenario(SWAP)
    specs = node_specs(scenario, SWAP)
    kinds = [s.kind for s in specs]
    assert 'coordinator' not in kinds and kinds.count('distributed') == 16
    robots, central = robot_processes(specs)
    assert len(robots) == 16 and all(r.kinds == ('vehicle', 'distributed') for r in robots)
    assert central.kinds == ('monitor',)
    assert {s.fqn for s in specs if s.kind == 'distributed'} == {
        f'/{v}/controller' for v in scenario.task.ids}
    # and a scenario without it runs distributed when asked (coord bringup --distributed)
    two = load_scenario(SCEN / 'swap_twenty.yaml')
    assert 'distributed' in {s.kind for s in node_specs(two, SCEN / 'swap_twenty.yaml',
                                                        distributed=True)}


@pytest.mark.parametrize('mode', [('--composed',), ()], ids=['composed', 'processes'])
def test_lockstep_distributed_run_equals_coord_sim(tmp_path, mode):
    domain = private_domain(40 + len(mode))
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(SWAP, domain, '--lockstep', *mode, '--duration',
                                       DURATION, '--record', bag), timeout=400)
    assert wait_no_processes(domain) == []
    scenario = load_scenario(SWAP)
    n = int(round(DURATION / scenario.dt))
    assert 'goals: 0 of 16 reached' in out          # 4 s of a swap that takes 11 s:
    assert code == 1, out                           # judged a failure, and so exit 1
    assert len(re.findall(r'problem: ', out)) == 1, out
    rec = simulate(scenario, duration=DURATION)
    assert_bag_equals_sim(bag, scenario, rec, steps=n, velocities=True)
    for vid in scenario.task.ids:     # no step other than optimal (the first ones may be
        # tallied before the controller's first diagnostics arrive, among sixteen: waiting;
        # composed beside two busy processes, up to 55 of the 101, while the bag above
        # shows every step computed as coord sim computes it)
        m = re.search(rf'{vid}: (waiting (\d+), )?optimal (\d+) \(of {n + 1} steps\)', out)
        assert m and int(m.group(3)) >= 1, out
    # the rows bound: some pair came within 0.35 m in these 4 s (not a run of far pairs)
    task = scenario.task
    xy = np.stack([rec.states[:, task.state_slices[v]][:, :2] for v in task.ids], axis=1)
    i, j = np.triu_indices(len(task.ids), 1)
    assert np.hypot(*(xy[:, i] - xy[:, j]).transpose(2, 0, 1)).min() < 0.35


def test_free_running_distributed_lanes_keep_every_pair_apart_and_arrive():
    """One process per robot at the scenario's 25 Hz: the monitor finds no pair beyond the
    free-running tolerance, no vehicle relaxed, and every vehicle at its goal (exit 0); the
    pair rows bound (some pair came within 0.4 m: the platoons did pass close)."""
    domain = private_domain(43)
    code, out = finished(start_bringup(LANES, domain), timeout=400)
    assert wait_no_processes(domain) == []
    assert code == 0, out
    assert 'goals: 8 of 8 reached' in out, out
    m = re.search(r'sep +inequality max violation (\S+) m\^2 .* min distance (\S+) m', out)
    assert m, out
    # the monitor samples free-running states (0.3 m required; 0.05 m^2 the tolerance)
    assert within('free-running distributed min distance [m]', float(m.group(2)), low=0.25,
                  high=0.4)


def _states(node, scenario, xy=None):
    """A state publisher per vehicle on ``node`` and a function publishing all (``xy``
    overrides positions by id)."""
    from sensor_msgs.msg import JointState
    pubs = {v.id: node.create_publisher(JointState, f'/{v.id}/state', 10)
            for v in scenario.task.vehicles}

    def publish(talking, stamp_ns, moved=None):
        from coord_ros.nodes.conversions import ns_to_stamp
        for v in scenario.task.vehicles:
            if v.id not in talking:
                continue
            p = list(v.initial)
            if moved and v.id in moved:
                p[0], p[1] = moved[v.id]
            msg = JointState(name=list(v.model.state_names), position=p,
                             velocity=[0.0] * v.model.n_states)
            msg.header.stamp = ns_to_stamp(stamp_ns)
            pubs[v.id].publish(msg)
    return publish


def test_a_silent_partner_stops_the_vehicle_and_a_listen_radius_drops_far_partners():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TwistStamped
    from rcl_interfaces.msg import Parameter as ParamMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from coord_ros.nodes.distributed_node import DistributedNode
    context = private_context(44)
    executor = LeanExecutor(context=context)
    scenario = load_scenario(SWAP)
    floor = listen_floor(scenario.task, 'u00', scenario.options)
    node = DistributedNode(namespace='/u00', context=context, parameter_overrides=[
        Parameter('scenario_file', value=str(SWAP)), Parameter('neighbour_timeout', value=0.2),
        Parameter('diagnostics_period', value=0.0), Parameter('rate_hz', value=50.0)])
    probe = rclpy.create_node('probe', context=context)
    nodes = [node, probe]
    try:
        for n in nodes:
            executor.add_node(n)
        cmds, diags = [], []
        probe.create_subscription(TwistStamped, '/u00/cmd_vel',
                                  lambda m: cmds.append(m.twist.linear.x), 10)
        probe.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: diags.extend(s for s in m.status if s.name ==
                                                         'coord_ros/u00/controller'), 10)
        publish = _states(probe, scenario)
        everyone = set(scenario.task.ids)

        def run(seconds, talking):
            end = time.monotonic() + seconds
            last = 0.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.005)
                if time.monotonic() - last > 0.02:
                    last = time.monotonic()
                    publish(talking, probe.get_clock().now().nanoseconds)
        run(1.5, everyone)
        assert cmds and max(cmds[-5:]) > 0.5           # drives toward its goal (1 m/s)
        assert diags[-1].level == DiagnosticStatus.OK
        n = len(cmds)
        run(1.0, everyone - {'s05'})                   # one partner falls silent
        assert all(x == 0.0 for x in cmds[n + 15:]), cmds[n:]
        assert diags[-1].level == DiagnosticStatus.STALE and 's05 silent' in diags[-1].message
        run(0.5, everyone)                             # back: drives again
        assert max(cmds[-5:]) > 0.5 and diags[-1].level == DiagnosticStatus.OK
        # a NaN in a partner's state is rejected (counted), never a NaN command
        from sensor_msgs.msg import JointState
        bad = probe.create_publisher(JointState, '/s01/state', 10)
        for _ in range(3):
            bad.publish(JointState(name=['x', 'y'], position=[float('nan'), 0.0],
                                   velocity=[0.0, 0.0]))
            run(0.1, everyone)
        values = {kv.key: kv.value for kv in diags[-1].values}
        assert int(values['rejected_messages']) >= 1, values
        assert all(np.isfinite(cmds)) and diags[-1].level == DiagnosticStatus.OK

        # a listen radius: the far partners (the circle's other side, 4-6 m) are dropped
        client = probe.create_client(SetParameters, '/u00/controller/set_parameters')
        assert client.wait_for_service(timeout_sec=5.0)

        def set_radius(value):
            future = client.call_async(SetParameters.Request(parameters=[ParamMsg(
                name='listen_radius', value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))]))
            spin(executor, 5.0, until=future.done)
            return future.result().results[0]
        below = set_radius(floor * 0.5)
        assert not below.successful and 'below the reach' in below.reason
        assert set_radius(floor + 0.2).successful
        run(1.0, everyone)
        values = {kv.key: kv.value for kv in diags[-1].values}
        assert int(values['partners']) == 15 and int(values['heard']) < 15, values
        far = [v for v in scenario.task.ids if v != 'u00'
               and probe.count_subscribers(f'/{v}/state') == 0]
        assert far and diags[-1].level == DiagnosticStatus.OK
    finally:
        executor.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown(context=context)


def test_a_listen_radius_keeps_every_qp_exact_in_lockstep(tmp_path):
    """``coord bringup --listen-radius``: each controller hears only the partners that can
    come within 1.2 m (its rows reach about 0.95 m). With the deadlock resolution only
    reporting (it alone looks farther, over its 2 s horizon), lock-step still equals ``coord
    sim`` to 1e-9 (composed: the hearing is each node's own, as in a process of its own),
    although the controllers stopped hearing far partners and heard them again as the crowd
    crossed."""
    import yaml
    from rosbags.highlevel import AnyReader
    raw = yaml.safe_load(SWAP.read_text())
    raw['controller']['deadlock'] = {'mode': 'report'}
    path = tmp_path / 'swap_report.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    scenario = load_scenario(path)
    assert max(listen_floor(scenario.task, v, scenario.options)
               for v in scenario.task.ids) < 1.2
    domain = private_domain(45)
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(path, domain, '--lockstep', '--composed',
                                       '--listen-radius', 1.2, '--duration', DURATION,
                                       '--record', bag), timeout=400)
    assert wait_no_processes(domain) == []
    assert 's wall time' in out and 'Traceback' not in out, out
    rec = simulate(scenario, duration=DURATION)
    assert_bag_equals_sim(bag, scenario, rec, steps=int(round(DURATION / scenario.dt)))
    heard = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, data in reader.messages(connections=conns):
            for status in reader.deserialize(data, conn.msgtype).status:
                if re.fullmatch(r'coord_ros/\w+/controller', status.name):
                    values = {kv.key: kv.value for kv in status.values}
                    heard.setdefault(status.name, []).append(int(values['heard']))
    assert len(heard) == 16
    assert min(min(h) for h in heard.values()) < 15       # far partners dropped ...
    assert all(max(h) == 15 for h in heard.values())      # ... after hearing every one


def test_a_distributed_runs_progress_comes_from_each_vehicles_own_report():
    """What the supervisor makes of the controllers' reports: goals reached (and by when,
    once all are), and the vehicles a deadlock holds with their rows, which fail the run."""
    from coord_ros.nodes.supervisor import distributed_progress
    from coord_ros.orchestration.judging import judge, RunResult
    scenario = load_scenario(SWAP)
    ids = scenario.task.ids
    home = {v: {'goal_reached_at': '9.5', 'deadlock_start': ''} for v in ids}
    home[ids[3]]['goal_reached_at'] = '11.25'
    progress = distributed_progress(scenario.task, home)
    assert progress['goals_reached'] == progress['goals_total'] == '16'
    assert progress['last_time_reached'] == '11.25' and progress['deadlocks_open'] == '0'
    assert judge(scenario, RunResult(0, steps=1, progress=progress), True) == []
    stuck = {**home, 'u00': {'goal_reached_at': '', 'deadlock_start': '4.00',
                             'deadlock_rows': 'sep_u00_s01 sep_u00_s15'},
             's01': {'goal_reached_at': '', 'deadlock_start': '4.20',
                     'deadlock_rows': 'sep_u00_s01'}}
    progress = distributed_progress(scenario.task, stuck)
    assert progress['goals_reached'] == '14' and progress['last_time_reached'] == ''
    assert progress['deadlock_vehicles'] == 's01 u00' and progress['deadlock_start'] == '4.0'
    assert progress['deadlock_rows'] == 'sep_u00_s01 sep_u00_s15'
    problems = judge(scenario, RunResult(0, steps=1, progress=progress), True)
    assert any('deadlock unresolved' in p and 'sep_u00_s15' in p for p in problems)
    assert any('goals: 14 of 16' in p for p in problems)
