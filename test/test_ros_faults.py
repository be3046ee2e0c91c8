"""Faults a follower survives: a silent leader, malformed messages.

Nodes run in this test's process on one executor (the LeanExecutor the node processes use;
the restart also on rclpy's single-threaded one), in a private domain, localhost only.
"""
import math
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.nodes.executor import make_executor  # noqa: E402
from ros_helpers import follower_graph, private_context, SCEN, within  # noqa: E402

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


@pytest.fixture()
def graph(request):
    context = private_context(7)
    follower, vehicle, probe, executor = follower_graph(context,
                                                        getattr(request, 'param', 'lean'))
    yield {'follower': follower, 'probe': probe, 'executor': executor}
    executor.shutdown()
    for node in (follower, vehicle, probe):
        try:
            node.destroy_node()
        except Exception:          # already destroyed by the test (a restarted vehicle)
            pass
    rclpy.shutdown(context=context)


def spin(g, seconds, every=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        g['executor'].spin_once(timeout_sec=0.005)
        if every:
            every()


def test_silent_leader_is_noticed_reported_and_recovered_from(graph):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState
    probe = graph['probe']
    leader = probe.create_publisher(JointState, '/leader/state', 10)
    cmds, diags = [], []
    probe.create_subscription(TwistStamped, '/follower1/cmd_vel',
                              lambda m: cmds.append((time.monotonic(), m.twist.linear.x,
                                                     m.twist.angular.z)), 100)
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: diags.extend((time.monotonic(), s) for s in m.status),
                              100)
    state = {'last': 0.0}

    def publish_leader():
        now = time.monotonic()
        if now - state['last'] >= 0.01:
            state['last'] = now
            msg = JointState()
            msg.header.stamp = probe.get_clock().now().to_msg()
            msg.name = ['x', 'y', 'theta']
            msg.position = [0.0, 0.0, 0.0]
            msg.velocity = [1.0, 0.0, 0.0]           # moving away along x
            leader.publish(msg)

    spin(graph, 2.0, publish_leader)                  # discovery and normal operation
    silent_from = time.monotonic()
    spin(graph, 1.0)                                  # the leader goes silent
    back_at = time.monotonic()
    spin(graph, 1.0, publish_leader)                  # and comes back

    levels = [(t, s.level) for t, s in diags if s.name == 'coord_ros/follower1/follower']
    # the onset of the stale episode the silence makes: the last change to STALE before the
    # leader is back (on a busy machine a leader message starved before the silence can
    # make an earlier, short episode, the leader then heard again)
    before = [(t, lv) for t, lv in levels if t < back_at]
    onsets = [t for k, (t, lv) in enumerate(before) if lv == DiagnosticStatus.STALE
              and (k == 0 or before[k - 1][1] != DiagnosticStatus.STALE)]
    assert onsets and onsets[-1] > silent_from - 0.5, levels[-5:]
    onset = onsets[-1]
    # within the timeout and a period; measured beside two busy processes: 0.094-0.105 s
    # (5 runs)
    assert within('stale after silence [s]', onset - silent_from, high=0.1 + 0.1)
    silent_cmds = [(v, w) for t, v, w in cmds if onset < t < back_at]
    assert silent_cmds and all(v == 0.0 and w == 0.0 for v, w in silent_cmds)
    resumed = [t for t, lv in levels if lv == DiagnosticStatus.OK and t > back_at]
    assert resumed, levels[-5:]
    moving = [(v, w) for t, v, w in cmds if t > resumed[0]]
    assert moving and any(v != 0.0 or w != 0.0 for v, w in moving)   # computed again


def test_nan_wrong_size_and_old_messages_are_rejected_and_counted(graph):
    from sensor_msgs.msg import JointState
    probe = graph['probe']
    leader = probe.create_publisher(JointState, '/leader/state', 10)
    follower = graph['follower']
    spin(graph, 1.5)
    bad = []
    for position, velocity, sec in (([math.nan, 0.0, 0.0], [1.0, 0, 0], 10),
                                    ([0.0, 0.0], [1.0, 0.0], 10),
                                    ([0.0, 0.0, 0.0], [math.inf, 0.0, 0.0], 10),
                                    ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 20),
                                    ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 5)):   # older stamp
        msg = JointState()
        msg.header.stamp.sec = sec
        msg.position, msg.velocity = position, velocity
        bad.append(msg)
    for msg in bad:
        leader.publish(msg)
        spin(graph, 0.1)
    spin(graph, 0.5)
    assert follower.rejected >= 4                     # NaN, wrong size, inf, older stamp
    assert follower.lead is not None and follower.lead[2] == 20 * 10**9


def test_injected_drops_and_delays_reach_the_follower():
    """fault_drop drops leader states (counted), fault_delay holds them back."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.follower_node import FollowerNode
    context = private_context(9)
    try:
        follower = FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(THREE)), Parameter('fault_drop', value=0.5),
            Parameter('fault_delay', value=0.2), Parameter('fault_seed', value=1)])
        probe = rclpy.create_node('probe', context=context)
        pub = probe.create_publisher(JointState, '/leader/state', 10)
        executor = make_executor('lean', context)
        executor.add_node(follower)
        executor.add_node(probe)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        sent_at = time.monotonic()
        for k in range(40):
            msg = JointState()
            msg.header.stamp.sec = 100 + k
            msg.position, msg.velocity = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.01)
        first_release = None
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
            if first_release is None and follower.lead is not None:
                first_release = time.monotonic()
        # about half of 40; measured beside two busy processes: 26 dropped (seeded) and the
        # first release after 0.210-0.211 s (5 runs)
        assert within('dropped of 40', follower.dropped, 5, 35)
        assert first_release is not None
        assert within('first release after [s]', first_release - sent_at, low=0.2)
        executor.shutdown()
        follower.destroy_node()
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)


# not on rclpy 7.1.6's events executor: the new vehicle's timers never fire there (0 of 150
# ticks, bench/bench_executors.py --restart-only), which is why it is not the default
@pytest.mark.parametrize('graph', ['lean', 'single'], indirect=True)
def test_a_restarted_vehicle_is_picked_up_without_restarting_the_follower(graph):
    """The follower keeps running while its vehicle node is replaced by a new one, on the
    same executor."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.vehicle_node import VehicleNode
    probe, follower, executor = graph['probe'], graph['follower'], graph['executor']
    leader = probe.create_publisher(JointState, '/leader/state', 10)

    def publish_leader():
        msg = JointState()
        msg.header.stamp = probe.get_clock().now().to_msg()
        msg.position, msg.velocity = [0.0, 0.0, 0.0], [0.5, 0.0, 0.0]
        leader.publish(msg)
    spin(graph, 1.5, publish_leader)
    assert follower.own is not None and follower.status == 'optimal'
    old = [n for n in executor.get_nodes() if isinstance(n, VehicleNode)][0]
    executor.remove_node(old)
    old.destroy_node()
    new = VehicleNode(namespace='/follower1', context=follower.context, parameter_overrides=[
        Parameter('initial_state', value=[-1.2, -0.3, 0.2])])
    executor.add_node(new)
    try:
        spin(graph, 1.5, publish_leader)
        assert follower.own is not None
        # following the new vehicle; measured beside two busy processes: 0-0.0007 m (5 runs)
        assert within('own x - new x [m]', abs(follower.own[0][0] - new.p[0]), high=0.2)
        assert follower.status == 'optimal'
    finally:
        executor.remove_node(new)
        new.destroy_node()


def test_infeasible_step_keeps_the_vehicle_safe_and_names_the_conflict(tmp_path):
    """A constant-speed follower on its band's edge cannot keep up with a leader running away:
    it reports WARN (relaxed) with the violated row, and its command stays finite."""
    import yaml
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.follower_node import FollowerNode
    doc = {'graph': 'leader_follower', 'dt': 0.01, 'duration': 1.0, 'vehicles': [
        {'id': 'lead', 'model': 'unicycle', 'initial': [0.0, 0.0, 0.0]},
        {'id': 'slow', 'model': 'constant_speed', 'speed': 1.0, 'leader': 'lead',
         'initial': [-1.999, 0.0, 0.0]}],
        'constraints': [{'type': 'distance_band', 'name': 'band', 'between': ['lead', 'slow'],
                         'lower': 1.0, 'upper': 2.0}]}
    path = tmp_path / 'chase.yaml'
    path.write_text(yaml.safe_dump(doc))
    context = private_context(10)
    try:
        follower = FollowerNode(namespace='/slow', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(path)),
            Parameter('diagnostics_period', value=0.0)])
        probe = rclpy.create_node('probe', context=context)
        lead = probe.create_publisher(JointState, '/lead/state', 10)
        own = probe.create_publisher(JointState, '/slow/state', 10)
        diags, cmds = [], []
        probe.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: diags.extend(m.status), 100)
        probe.create_subscription(TwistStamped, '/slow/cmd_vel', cmds.append, 100)
        executor = make_executor('lean', context)
        executor.add_node(follower)
        executor.add_node(probe)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            now = probe.get_clock().now().to_msg()
            for pub, pos, vel in ((own, [-1.999, 0.0, 0.0], [1.0, 0.0, 0.0]),
                                  (lead, [0.0, 0.0, 0.0], [3.0, 0.0, 0.0])):
                msg = JointState()
                msg.header.stamp = now
                msg.position, msg.velocity = pos, vel
                pub.publish(msg)
            executor.spin_once(timeout_sec=0.01)
        warn = [s for s in diags if s.name == 'coord_ros/slow/follower'
                and s.level == DiagnosticStatus.WARN]
        assert warn and 'band.upper' in warn[-1].message
        assert follower.status == 'relaxed'
        assert cmds and all(math.isfinite(c.twist.angular.z) for c in cmds)
        assert all(c.twist.linear.x == 1.0 for c in cmds)         # the constant speed
        executor.shutdown()
        follower.destroy_node()
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_a_silent_root_stops_its_follower_and_the_next_one_reacts_in_turn(tmp_path):
    """Chain lead -> f1 -> f2: when lead goes silent, f1 goes STALE and stops; f2 keeps
    computing against its (now stopped) leader and stays OK; a monitor keeps evaluating, also
    after f2's vehicle is replaced by a new node."""
    import yaml
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.nodes.monitor_node import MonitorNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    doc = {'graph': 'leader_follower', 'dt': 0.01, 'duration': 1.0, 'vehicles': [
        {'id': 'lead', 'model': 'unicycle', 'initial': [0.0, 0.0, 0.0]},
        {'id': 'f1', 'model': 'unicycle', 'leader': 'lead', 'initial': [-1.5, 0.0, 0.0]},
        {'id': 'f2', 'model': 'unicycle', 'leader': 'f1', 'initial': [-3.0, 0.0, 0.0]}],
        'constraints': [
            {'type': 'distance_band', 'name': 'b1', 'between': ['lead', 'f1'], 'lower': 1.0,
             'upper': 2.0},
            {'type': 'distance_band', 'name': 'b2', 'between': ['f1', 'f2'], 'lower': 1.0,
             'upper': 2.0}]}
    path = tmp_path / 'chain.yaml'
    path.write_text(yaml.safe_dump(doc))
    context = private_context(11)
    nodes = []
    try:
        scen = Parameter('scenario_file', value=str(path))
        for vid, initial in (('f1', [-1.5, 0.0, 0.0]), ('f2', [-3.0, 0.0, 0.0])):
            nodes.append(FollowerNode(namespace=f'/{vid}', context=context, parameter_overrides=[
                scen, Parameter('diagnostics_period', value=0.0)]))
            nodes.append(VehicleNode(namespace=f'/{vid}', context=context,
                                     parameter_overrides=[Parameter('initial_state',
                                                                    value=initial)]))
        monitor = MonitorNode(namespace='/coord', context=context, parameter_overrides=[scen])
        probe = rclpy.create_node('probe', context=context)
        nodes += [monitor, probe]
        lead = probe.create_publisher(JointState, '/lead/state', 10)
        diags, values = [], []
        probe.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: diags.extend((time.monotonic(), s)
                                                         for s in m.status), 200)
        probe.create_subscription(JointState, '/coord/constraints',
                                  lambda m: values.append(time.monotonic()), 200)
        executor = make_executor('lean', context)
        for node in nodes:
            executor.add_node(node)

        def run(seconds, leader_on):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                if leader_on:
                    msg = JointState()
                    msg.header.stamp = probe.get_clock().now().to_msg()
                    msg.position, msg.velocity = [0.0, 0.0, 0.0], [0.3, 0.0, 0.0]
                    lead.publish(msg)
                executor.spin_once(timeout_sec=0.005)
        run(2.0, True)
        silent = time.monotonic()
        run(1.0, False)

        def levels(name, after):
            return [s.level for t, s in diags if s.name == name and t > after + 0.3]
        assert DiagnosticStatus.STALE in levels('coord_ros/f1/follower', silent)
        f2 = levels('coord_ros/f2/follower', silent)
        assert f2 and all(lv == DiagnosticStatus.OK for lv in f2)
        # the monitor picks up a restarted vehicle without a restart of its own
        old = next(n for n in nodes if isinstance(n, VehicleNode) and n.vid == 'f2')
        executor.remove_node(old)
        old.destroy_node()
        nodes.remove(old)
        new = VehicleNode(namespace='/f2', context=context, parameter_overrides=[
            Parameter('initial_state', value=[-2.5, 0.1, 0.0])])
        nodes.append(new)
        executor.add_node(new)
        restarted = time.monotonic()
        run(1.0, True)
        # measured beside two busy processes: 24-25 values and 0-0.001 m
        # (5 runs)
        assert within('values after restart', sum(t > restarted + 0.5 for t in values), low=11)
        assert within('monitor x - new x [m]', abs(monitor.latest['f2'][0][0] - new.p[0]),
                      high=0.3)
        executor.shutdown()
    finally:
        for node in nodes:
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.shutdown(context=context)
