"""The ROS 2 stack, free-running, as the ``ros2`` CLI would see it (graph API, parameter
services), and its constraints measured from the monitor's topic.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end.
"""
import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from ros_helpers import (  # noqa: E402
    private_domain, SCEN, start_bringup, stop, wait_no_processes, within)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'
#: Free-running tolerance on inequality rows [row units]; measured beside two busy processes:
#: -0.0020 to -0.0019, 5 runs (README: about 0.01 on a quiet machine).
FREE_RUNNING_TOL = 0.05


@pytest.fixture(scope='module')
def live():
    """A free-running three-unicycle stack (one process per robot) and a probe node."""
    domain = private_domain(1)
    proc = start_bringup(THREE, domain, '--duration', 300)
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('probe', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    expected = {('vehicle', '/leader'), ('vehicle', '/follower1'), ('vehicle', '/follower2'),
                ('follower', '/follower1'), ('follower', '/follower2'), ('monitor', '/coord'),
                ('supervisor', '/coord')}
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
        if expected <= set(node.get_node_names_and_namespaces()):
            break
    # the nodes are up unconfigured first; the run begins once bringup has activated them
    seen = []
    while time.monotonic() < deadline and proc.poll() is None:
        seen.append(proc.stdout.readline())
        if 'graph up and active' in seen[-1]:
            break
    assert 'graph up and active' in seen[-1], ''.join(seen)
    yield {'node': node, 'executor': executor, 'proc': proc, 'domain': domain,
           'expected': expected}
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    code, out = stop(proc)
    assert code == 130, out
    assert wait_no_processes(domain) == []


def spin_for(live, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        live['executor'].spin_once(timeout_sec=0.05)


def test_node_names_as_ros2_node_list_shows_them(live):
    assert live['expected'] <= set(live['node'].get_node_names_and_namespaces())


def test_each_robot_is_one_process_with_its_vehicle_and_follower(live):
    """A robot_node process per vehicle, holding its vehicle and its
    follower (the leader: its vehicle alone); the monitor runs in coord bringup's process.
    The processes counted are the bringup's own: a test of another module run on this
    worker meanwhile may start coord processes in the same domain (they inherit it)."""
    from processes import descendants
    from ros_helpers import node_processes
    commands = {}
    own = descendants(live['proc'].pid)
    for pid in node_processes(live['domain']):
        if pid not in own:
            continue
        argv = open(f'/proc/{pid}/cmdline').read().split('\0')
        commands[pid] = argv
    robots = sorted((a[a.index('robot_node') + 1:a.index('--ros-args')],
                     a[a.index('-r') + 1]) for a in commands.values() if 'robot_node' in a)
    assert robots == [(['vehicle'], '__ns:=/leader'),
                      (['vehicle', 'follower'], '__ns:=/follower1'),
                      (['vehicle', 'follower'], '__ns:=/follower2')], commands
    others = [a for a in commands.values() if 'robot_node' not in a]
    assert len(others) == 1 and 'bringup' in others[0], others     # (the monitor's host)


def test_topics_and_types_as_ros2_topic_list_shows_them(live):
    spin_for(live, 1.0)
    types = dict(live['node'].get_topic_names_and_types())
    want = {
        '/leader/state': 'sensor_msgs/msg/JointState',
        '/leader/odom': 'nav_msgs/msg/Odometry',
        '/follower1/state': 'sensor_msgs/msg/JointState',
        '/follower1/cmd_vel': 'geometry_msgs/msg/TwistStamped',
        '/follower2/cmd_vel': 'geometry_msgs/msg/TwistStamped',
        '/coord/constraints': 'sensor_msgs/msg/JointState',
        '/coord/markers': 'visualization_msgs/msg/MarkerArray',
        '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    }
    for topic, msgtype in want.items():
        assert msgtype in types.get(topic, []), (topic, types.get(topic))


def call(live, srv_type, name, request, timeout=10.0):
    client = live['node'].create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), name
    future = client.call_async(request)
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        live['executor'].spin_once(timeout_sec=0.05)
    live['node'].destroy_client(client)
    assert future.done(), name
    return future.result()


def test_every_parameter_can_be_listed_described_and_read(live):
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
    seen = {}
    for name, ns in sorted(live['expected']):
        fqn = f'{ns}/{name}'
        names = list(call(live, ListParameters, f'{fqn}/list_parameters',
                          ListParameters.Request()).result.names)
        assert names, fqn
        got = call(live, GetParameters, f'{fqn}/get_parameters',
                   GetParameters.Request(names=names)).values
        assert len(got) == len(names)
        desc = call(live, DescribeParameters, f'{fqn}/describe_parameters',
                    DescribeParameters.Request(names=names)).descriptors
        own = [d for d in desc if d.name not in ('use_sim_time', 'start_type_description_service')]
        if name != 'supervisor':
            assert own and all(d.description for d in own), fqn
        seen[fqn] = dict(zip(names, got))
    leader = seen['/leader/vehicle']
    assert leader['model'].string_value == 'unicycle'
    assert list(leader['initial_state'].double_array_value) == [0.0, 0.0, 0.0]
    assert list(leader['reference'].string_array_value) == ['v=2*sin(t)', 'omega=2*cos(2*t)']
    assert seen['/follower1/follower']['scenario_file'].string_value.endswith(THREE.name)


def test_free_running_keeps_every_constraint_measured_from_the_monitor(live):
    from sensor_msgs.msg import JointState
    got = []
    sub = live['node'].create_subscription(JointState, '/coord/constraints', got.append, 100)
    spin_for(live, 6.0)
    live['node'].destroy_subscription(sub)
    # ~50 Hz; measured beside two busy processes: 601 (5 runs)
    assert within('constraint messages in 6 s', len(got), low=101)
    names = list(got[-1].name)
    values = np.array([m.position for m in got if list(m.name) == names])
    scenario = load_scenario(THREE)
    ineq = [n for c in scenario.task.constraints if c.kind == 'inequality' for n in c.row_names]
    worst = {n: float(np.max(values[:, names.index(n)])) for n in ineq}
    assert within('largest inequality row', max(worst.values()), high=FREE_RUNNING_TOL), worst
    margins = np.array(got[-1].velocity)
    assert np.allclose(margins[[names.index(n) for n in ineq]],
                       -np.array(got[-1].position)[[names.index(n) for n in ineq]])


def test_runtime_parameter_changes_are_checked(live):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    def set_one(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                      double_value=value))
        return call(live, SetParameters, '/follower1/follower/set_parameters',
                    SetParameters.Request(parameters=[p])).results[0]
    out_of_range = set_one('rate_hz', -5.0)
    assert not out_of_range.successful and out_of_range.reason
    at_configure = set_one('dt', 0.5)           # the follower is active: refused
    assert not at_configure.successful and 'at configure' in at_configure.reason
    fine = set_one('leader_timeout', 0.2)
    assert fine.successful
