"""Undirected tasks on ROS: one coordinator node decides every member's motion
(Theorems 1-2) through the core's controller interface; in lock-step each shipped undirected
scenario equals ``coord sim`` to 1e-9, and a member that falls silent stops every member.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import re
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.nodes.executor import LeanExecutor  # noqa: E402
from ros_helpers import (  # noqa: E402
    assert_bag_equals_sim, finished, private_context, private_domain, SCEN, start_bringup,
    wait_no_processes, within)

DURATION = 4.0


@pytest.mark.parametrize('name, mode', [('two_unicycles', ()),
                                        ('unicycle_car', ('--composed',)),
                                        ('unicycle_constant_speed', ('--composed',))])
def test_lockstep_undirected_run_equals_coord_sim(tmp_path, name, mode):
    domain = private_domain(60 + len(name))
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(SCEN / f'{name}.yaml', domain, '--lockstep', *mode,
                                       '--duration', DURATION, '--record', bag))
    assert wait_no_processes(domain) == []
    assert code == 0, out
    scenario = load_scenario(SCEN / f'{name}.yaml')
    rec = simulate(scenario, duration=DURATION)
    n = int(round(DURATION / scenario.dt))
    assert_bag_equals_sim(bag, scenario, rec, steps=n, velocities=True)
    for vid in scenario.task.ids:     # every step optimal (the first may be tallied before
        # the coordinator's first diagnostics arrive: waiting)
        m = re.search(rf'{vid}: (waiting (\d+), )?optimal (\d+) \(of {n + 1} steps\)', out)
        assert m and int(m.group(2) or 0) <= 1, out


def test_free_running_undirected_run_keeps_its_constraints():
    domain = private_domain(70)
    code, out = finished(start_bringup(SCEN / 'two_unicycles.yaml', domain, '--duration', 3))
    assert wait_no_processes(domain) == []
    assert code == 0, out                  # within the free-running tolerance, no relaxed step
    for vid in ('uni1', 'uni2'):
        assert re.search(rf'{vid}: (waiting \d+, )?optimal \d+ \(of', out), out


def test_a_silent_member_stops_every_member():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.coordinator_node import CoordinatorNode
    context = private_context(17)
    executor = LeanExecutor(context=context)
    scenario = load_scenario(SCEN / 'two_unicycles.yaml')
    coordinator = CoordinatorNode(namespace='/coord', context=context, parameter_overrides=[
        Parameter('scenario_file', value=str(SCEN / 'two_unicycles.yaml')),
        Parameter('member_timeout', value=0.1)])
    probe = rclpy.create_node('probe', context=context)
    nodes = [coordinator, probe]
    try:
        for node in nodes:
            executor.add_node(node)
        pubs = {v.id: probe.create_publisher(JointState, f'/{v.id}/state', 10)
                for v in scenario.task.vehicles}
        cmds, diags = {v: [] for v in pubs}, []
        for vid in pubs:
            probe.create_subscription(TwistStamped, f'/{vid}/cmd_vel',
                                      lambda m, vid=vid: cmds[vid].append(m.twist.linear.x), 10)
        probe.create_subscription(DiagnosticArray, '/diagnostics',
                                  lambda m: diags.extend(m.status), 10)

        def run(seconds, talking):
            end = time.monotonic() + seconds
            last = 0.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.005)
                if time.monotonic() - last > 0.01:
                    last = time.monotonic()
                    for v in scenario.task.vehicles:
                        if v.id in talking:
                            pubs[v.id].publish(JointState(
                                name=list(v.model.state_names), position=list(v.initial),
                                velocity=[0.0] * v.model.n_states))
        run(2.0, {'uni1', 'uni2'})
        assert cmds['uni1'] and cmds['uni2']
        assert max(abs(x) for x in cmds['uni1'][-5:]) > 0.5        # both drive (nominal 1 m/s)
        n1, n2 = len(cmds['uni1']), len(cmds['uni2'])
        run(1.0, {'uni1'})                                       # uni2 falls silent
        assert all(x == 0.0 for x in cmds['uni1'][n1 + 20:])      # after the timeout: stopped
        assert all(x == 0.0 for x in cmds['uni2'][n2 + 20:])
        # 100 in 1 s at 100 Hz; measured beside two busy processes: 100-101 (5 runs)
        assert within('uni1 commands in 1 s', len(cmds['uni1']) - n1, low=31)
        stale = [s for s in diags if s.level == DiagnosticStatus.STALE
                 and 'uni2 silent' in s.message]
        assert {s.name for s in stale} == {'coord_ros/uni1/coordinator',
                                           'coord_ros/uni2/coordinator'}
        run(0.5, {'uni1', 'uni2'})                               # back: drives again
        assert max(abs(x) for x in cmds['uni1'][-5:]) > 0.5
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
