"""Latched topics: a viewer started late (RViz, ``ros2 topic echo``) gets the
monitor's newest markers and constraint values at once, also after the monitor stopped
publishing. In-process nodes on one LeanExecutor, private domain."""
import math

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import in_process_rig, SCEN, spin  # noqa: E402

THREE = str(SCEN / 'three_unicycles_leader_follower.yaml')


@pytest.fixture()
def rig():
    yield from in_process_rig(18)


def test_a_late_viewer_gets_the_newest_markers_and_constraints(rig):
    from rclpy.parameter import Parameter
    from geometry_msgs.msg import PoseArray, PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray
    from coord_ros.nodes.monitor_node import MonitorNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    for vid, p in (('leader', [0.0, 0.0, 0.0]), ('follower1', [-1.5, 0.5, -0.3]),
                   ('follower2', [-1.5, -0.5, 0.3])):
        add(VehicleNode(namespace=f'/{vid}', context=context,
                        parameter_overrides=[Parameter('initial_state', value=p)]))
    monitor = add(MonitorNode(namespace='/coord', context=context, parameter_overrides=[
        Parameter('scenario_file', value=THREE), Parameter('markers_rate_hz', value=20.0)]))
    assert spin(executor, 10.0, lambda: monitor.last_msg is not None)
    spin(executor, 0.5)
    monitor.trigger_deactivate()                   # it publishes no more
    spin(executor, 0.3)
    last = list(monitor.last_msg.position)
    probe = add(rclpy.create_node('late_viewer', context=context))
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    markers, values, poses = [], [], []
    probe.create_subscription(MarkerArray, '/coord/markers', markers.append, latched)
    probe.create_subscription(JointState, '/coord/constraints', values.append, latched)
    probe.create_subscription(PoseArray, '/coord/poses', poses.append, latched)
    assert spin(executor, 5.0, lambda: markers and values and poses), (
        len(markers), len(values), len(poses))
    assert markers[-1].markers
    # the fleet's poses for RViz, in the scenario's order, where the vehicles stand
    assert [round(p.position.x, 6) for p in poses[-1].poses] == [0.0, -1.5, -1.5]
    assert poses[-1].header.frame_id == 'map'
    assert np.array_equal(values[-1].position, last, equal_nan=True)   # the newest one

    # each vehicle's PoseStamped, built for a reader only
    got = []
    probe.create_subscription(PoseStamped, '/follower1/pose', got.append, 10)
    assert spin(executor, 5.0, lambda: got)
    assert got[-1].pose.position.x == pytest.approx(-1.5)
    assert got[-1].pose.orientation.z == pytest.approx(math.sin(-0.3 / 2))


def test_tf_carries_each_vehicle_where_tf2_msgs_is_importable(rig):
    """``/tf`` (``map -> <id>/base_link``) from each planar vehicle, where ``tf2_msgs`` is
    importable (a sourced ROS 2 install; the PyPI wheels lack it, and then no /tf publisher
    exists)."""
    from rclpy.parameter import Parameter
    from coord_ros.nodes import conversions as cv
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    vehicle = add(VehicleNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('initial_state', value=[-1.5, 0.5, math.pi / 2])]))
    if cv.TFMessage is None:
        assert vehicle.pub_tf is None
        pytest.skip('tf2_msgs is not importable (no sourced ROS 2 install): no /tf')
    probe = add(rclpy.create_node('tf_viewer', context=context))
    got = []
    probe.create_subscription(cv.TFMessage, '/tf', got.append, 10)
    assert spin(executor, 5.0, lambda: got)
    (t,) = got[-1].transforms
    assert (t.header.frame_id, t.child_frame_id) == ('map', 'follower1/base_link')
    assert (t.transform.translation.x, t.transform.translation.y) == pytest.approx((-1.5, 0.5))
    assert t.transform.rotation.z == pytest.approx(math.sin(math.pi / 4))


def test_a_reference_row_is_evaluated_at_the_state_that_carried_the_velocity(rig):
    """Free-running, the monitor predicts every state to its own instant; a velocity-level row
    (the leader's reference) must use the state its velocity came with, not the predicted
    one: with every state 0.15 s old, the heading predicted ahead turned the reported
    velocity into a violation (0.016 here) of an exactly tracked reference; the later the
    monitor's timer, the larger (the demo's leader_reference.v reached 0.22 with the monitor
    beside the supervisor in one process)."""
    from rclpy.parameter import Parameter
    from coord_ros.nodes.monitor_node import MonitorNode
    context, add, executor = rig
    monitor = add(MonitorNode(namespace='/coord', context=context, parameter_overrides=[
        Parameter('scenario_file', value=THREE), Parameter('autostart', value=False)]))
    monitor.trigger_configure()
    now = monitor.get_clock().now().nanoseconds
    origin = now * 1e-9 - 10.0                   # t = 10 s at the monitor's instant
    monitor.time_origin = origin
    stamp = now - 150_000_000                    # every state 0.15 s old
    t = stamp * 1e-9 - origin
    v, omega, th = 2 * math.sin(t), 2 * math.cos(2 * t), 0.7     # the reference, exactly
    vel = np.array([v * math.cos(th), v * math.sin(th), omega])
    for vid, p in (('leader', [0.0, 0.0, th]), ('follower1', [-1.5, 0.5, -0.3]),
                   ('follower2', [-1.5, -0.5, 0.3])):
        monitor.latest[vid] = (np.array(p), vel if vid == 'leader' else np.zeros(3), stamp)
    monitor.evaluate()
    values = dict(zip(monitor.last_msg.name, monitor.last_msg.position))
    assert abs(values['leader_reference.v']) < 1e-9, values
    assert abs(values['leader_reference.omega']) < 1e-9, values
