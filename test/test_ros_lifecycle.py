"""Managed start: vehicle, follower and monitor are lifecycle nodes; nothing
moves or commands before activation; a bad configure leaves the node unconfigured and says
why; ``coord bringup`` activates the graph together so the first recorded state of every
vehicle is its initial state, also beside two busy processes. In-process nodes run on one
LeanExecutor in a private domain, localhost only."""
import multiprocessing
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import (finished, in_process_rig, private_domain, SCEN,  # noqa
                         spin, start_bringup, wait_no_processes, within)

SCENARIO = str(SCEN / 'three_unicycles_leader_follower.yaml')


@pytest.fixture()
def rig():
    yield from in_process_rig(13)


def change(executor, probe, fqn, label):
    """``ros2 lifecycle set fqn label`` through the node's change_state service."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    client = probe.create_client(ChangeState, f'{fqn}/change_state')
    assert spin(executor, 10.0, client.service_is_ready)
    future = client.call_async(ChangeState.Request(transition=Transition(label=label)))
    assert spin(executor, 10.0, future.done)
    getter = probe.create_client(GetState, f'{fqn}/get_state')
    assert spin(executor, 10.0, getter.service_is_ready)
    state = getter.call_async(GetState.Request())
    assert spin(executor, 10.0, state.done)
    return future.result().success, state.result().current_state.label


def test_a_vehicle_moves_only_while_active(rig):
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    vehicle = add(VehicleNode(namespace='/rover', context=context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('initial_state', value=[1.0, 2.0, 0.5]),
        Parameter('cmd_timeout', value=0.0)]))
    probe = add(rclpy.create_node('probe', context=context))
    states = []
    probe.create_subscription(JointState, '/rover/state',
                              lambda m: states.append(np.array(m.position)), 10)
    cmd = probe.create_publisher(JointState, '/rover/cmd_inputs', 10)
    spin(executor, 1.0)
    assert states == [] and probe.count_publishers('/rover/state') == 0   # unconfigured
    assert change(executor, probe, '/rover/vehicle', 'configure') == (True, 'inactive')
    assert spin(executor, 5.0, lambda: probe.count_publishers('/rover/state') == 1)
    for _ in range(5):
        cmd.publish(JointState(name=['v', 'omega'], position=[1.0, 0.0]))
    spin(executor, 0.5)
    assert states == []                              # inactive: silent, takes no command
    assert change(executor, probe, '/rover/vehicle', 'activate') == (True, 'active')
    assert spin(executor, 5.0, lambda: len(states) > 3)
    assert np.allclose(states[0], [1.0, 2.0, 0.5])    # the first state is the initial state
    assert np.allclose(states[-1], states[0])         # no command yet: it stays
    for _ in range(30):
        cmd.publish(JointState(name=['v', 'omega'], position=[1.0, 0.0]))
        spin(executor, 0.01)
    spin(executor, 0.2)
    moved = states[-1].copy()
    # commanded along x (1 m/s for about 0.5 s); measured beside two busy processes:
    # 1.500-1.527 m (5 runs)
    assert within('x after commands [m]', moved[0], low=1.1)
    assert change(executor, probe, '/rover/vehicle', 'deactivate') == (True, 'inactive')
    n = len(states)
    spin(executor, 0.5)
    assert len(states) <= n + 1                       # at most one in flight, then silent
    assert change(executor, probe, '/rover/vehicle', 'activate') == (True, 'active')
    assert spin(executor, 5.0, lambda: len(states) > n + 3)
    # held where it was, and the paused time was not integrated (no command since)
    assert abs(states[-1][0] - states[n][0]) < 1e-9
    assert change(executor, probe, '/rover/vehicle', 'deactivate')[1] == 'inactive'
    assert change(executor, probe, '/rover/vehicle', 'cleanup') == (True, 'unconfigured')
    assert spin(executor, 5.0, lambda: probe.count_publishers('/rover/state') == 0)
    assert vehicle.active is False


def test_a_bad_scenario_fails_configure_and_says_why(rig):
    from rclpy.parameter import Parameter
    from coord_ros.nodes.follower_node import FollowerNode
    context, add, executor = rig
    node = add(FollowerNode(namespace='/ghost', context=context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('scenario_file', value=SCENARIO)]))
    probe = add(rclpy.create_node('probe', context=context))
    assert change(executor, probe, '/ghost/follower', 'configure') == (False, 'unconfigured')
    assert "'ghost' is not in" in node.configure_error
    assert probe.count_publishers('/ghost/cmd_vel') == 0


def test_autostart_false_waits_and_activation_reads_time_origin(rig):
    from rclpy.parameter import Parameter
    from coord_ros.nodes.monitor_node import MonitorNode
    context, add, executor = rig
    monitor = add(MonitorNode(namespace='/coord', context=context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('scenario_file', value=SCENARIO)]))
    probe = add(rclpy.create_node('probe', context=context))
    assert change(executor, probe, '/coord/monitor', 'configure') == (True, 'inactive')
    assert monitor.timer is None                      # configured, not evaluating
    monitor.set_parameters([Parameter('time_origin', value=123.5)])
    assert change(executor, probe, '/coord/monitor', 'activate') == (True, 'active')
    assert monitor.timer is not None and monitor.time_origin == 123.5


def _busy(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


@pytest.mark.parametrize('hogs', [0, 2])
def test_bringup_records_every_vehicle_from_its_initial_state(tmp_path, hogs):
    from coord_ros.bag import read_states
    from coord_ros.paths import load
    scenario = load(SCENARIO)
    domain = private_domain(40 + hogs)
    bag = tmp_path / 'bag'
    procs = [multiprocessing.Process(target=_busy, args=(60.0,)) for _ in range(hogs)]
    for p in procs:
        p.start()
    try:
        proc = start_bringup(SCENARIO, domain, '--duration', '2', '--record', bag)
        code, out = finished(proc)
    finally:
        for p in procs:
            p.terminate()
            p.join()
    assert code in (0, 1) and 'Traceback' not in out, out
    assert wait_no_processes(domain) == []
    states = read_states(bag, scenario.task)
    for v in scenario.task.vehicles:
        first = states[v.id][0]
        assert np.allclose(first[1], v.initial, atol=1e-12), (v.id, first[1], out)
    # activated together: the vehicles' first states are within a few periods of each other
    firsts = [states[v.id][0][0] for v in scenario.task.vehicles]
    # measured beside two busy processes: 3-5 ms apart, also with two more
    # busy processes started by the test (5 runs)
    assert within(f'first states apart, {hogs} hogs [s]', (max(firsts) - min(firsts)) * 1e-9,
                  high=0.25), out


def test_the_lifecycle_status_says_when_a_node_was_deactivated_after_running(rig):
    """Configured and waiting: OK. Deactivated after it ran (``ros2 lifecycle set ...
    deactivate`` during a run): WARN, since it no longer does its part of the run."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter
    from coord_ros.nodes.follower_node import FollowerNode
    context, add, executor = rig
    add(FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('scenario_file', value=SCENARIO), Parameter('autostart', value=False)]))
    probe = add(rclpy.create_node('probe', context=context))
    seen = []
    probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend(
        s for s in m.status if s.name == 'coord_ros/lifecycle/follower1/follower'), 10)
    fqn = '/follower1/follower'
    assert change(executor, probe, fqn, 'configure') == (True, 'inactive')
    assert spin(executor, 5.0, lambda: seen)
    assert seen[-1].level == DiagnosticStatus.OK and 'waiting for activate' in seen[-1].message
    assert seen[-1].hardware_id == 'follower1/follower'
    assert change(executor, probe, fqn, 'activate') == (True, 'active')
    assert change(executor, probe, fqn, 'deactivate') == (True, 'inactive')
    seen.clear()
    assert spin(executor, 5.0, lambda: seen)
    assert seen[-1].level == DiagnosticStatus.WARN, seen[-1]
    assert 'deactivated after running' in seen[-1].message
    assert change(executor, probe, fqn, 'cleanup') == (True, 'unconfigured')
    assert change(executor, probe, fqn, 'configure') == (True, 'inactive')
    seen.clear()
    assert spin(executor, 5.0, lambda: seen)
    assert seen[-1].level == DiagnosticStatus.OK          # a fresh configure: waiting again


def test_a_graph_slower_than_the_startup_timeout_names_the_nodes_it_waited_for():
    """A start-up timeout too short for the robot processes to start: the run fails in one
    problem line that names the nodes not up yet and the flag that gives them longer, exit 1,
    and every process it started is ended."""
    domain = private_domain(46)
    code, out = finished(start_bringup(SCENARIO, domain, '--startup-timeout', 0.2))
    problems = [line.strip() for line in out.splitlines() if 'problem:' in line]
    assert code == 1 and 'Traceback' not in out, out
    assert len(problems) == 1, out
    assert problems[0].startswith('problem: the nodes did not offer their lifecycle services '
                                  'within the start-up timeout ('), problems
    assert ' missing: /' in problems[0] and '--startup-timeout S or' in problems[0], problems
    assert problems[0].endswith('startup_timeout:=S)'), problems
    assert wait_no_processes(domain) == []
