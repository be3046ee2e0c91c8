"""Safety on the vehicle side: a vehicle whose commands stop applies its safe
input and says so, resumes on the next command; a root takes no commands; a publisher of the
wrong type on a command topic is reported. Nodes run in this process on one LeanExecutor, in
a private domain, localhost only."""
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import in_process_rig, within  # noqa: E402


@pytest.fixture()
def rig():
    yield from in_process_rig(11)


def spin(executor, seconds, every=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
        if every:
            every()


def test_a_vehicle_without_commands_stops_reports_and_resumes(rig):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    add(VehicleNode(namespace='/rover', context=context, parameter_overrides=[
        Parameter('cmd_timeout', value=0.1), Parameter('rate_hz', value=100.0)]))
    probe = add(rclpy.create_node('probe', context=context))
    cmd = probe.create_publisher(JointState, '/rover/cmd_inputs', 10)
    states, diags = [], []
    probe.create_subscription(JointState, '/rover/state',
                              lambda m: states.append((time.monotonic(), m.velocity[0])), 10)
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: diags.extend(m.status), 10)
    spin(executor, 1.5)                                   # discovery
    last = [0.0]

    def send():
        if time.monotonic() - last[0] >= 0.02:
            last[0] = time.monotonic()
            cmd.publish(JointState(name=['v', 'omega'], position=[1.0, 0.0]))
    spin(executor, 0.6, send)
    driving = [v for _, v in states[-10:]]
    assert driving and min(driving) > 0.99               # commanded: 1 m/s along x
    stopped_at = time.monotonic()
    spin(executor, 0.5)
    after = [(t - stopped_at, v) for t, v in states if t > stopped_at]
    # stopped within the timeout and a period; measured beside two busy processes:
    # 0.080-0.100 s (5 runs)
    moving = [t for t, v in after if v != 0.0]
    assert after and within('last moving state after commands end [s]',
                            max(moving, default=0.0), high=0.1 + 0.05)
    assert all(v == 0.0 for t, v in after if t > 0.1 + 0.05)
    warn = [s for s in diags if s.level == DiagnosticStatus.WARN and 'timeout' in s.message]
    assert warn and warn[0].name == 'coord_ros/vehicle/rover'
    spin(executor, 0.3, send)                             # commands again
    assert states[-1][1] > 0.99
    assert any(s.level == DiagnosticStatus.OK and s.message == 'commanded' for s in diags)


def test_cmd_timeout_applies_live(rig):
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    vehicle = add(VehicleNode(namespace='/rover', context=context))
    probe = add(rclpy.create_node('probe', context=context))
    client = probe.create_client(SetParameters, '/rover/vehicle/set_parameters')
    assert client.wait_for_service(timeout_sec=5.0)
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.7)
    future = client.call_async(SetParameters.Request(
        parameters=[ParameterMsg(name='cmd_timeout', value=value)]))
    executor.spin_until_future_complete(future, timeout_sec=5.0)
    assert future.result().results[0].successful
    assert vehicle.cmd_timeout == 0.7


def test_a_root_takes_no_commands_and_a_wrong_type_is_reported(rig):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from rclpy.parameter import Parameter
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    root = add(VehicleNode(namespace='/lead', context=context, parameter_overrides=[
        Parameter('reference', value=['v=1', 'omega=0'])]))
    follower = add(VehicleNode(namespace='/fol', context=context))
    probe = add(rclpy.create_node('probe', context=context))
    diags = []
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: diags.extend(m.status), 10)
    # teleop's plain Twist, from another participant (one participant cannot hold two types)
    other = rclpy.context.Context()
    rclpy.init(context=other)
    teleop = rclpy.create_node('teleop', context=other)
    teleop.create_publisher(Twist, '/fol/cmd_vel', 10)
    try:
        spin(executor, 3.0)
    finally:
        teleop.destroy_node()
        rclpy.shutdown(context=other)
    assert root.command_topics == {}
    assert not root.get_subscriptions_info_by_topic('/lead/cmd_vel')
    assert not root.get_subscriptions_info_by_topic('/lead/cmd_inputs')
    assert follower.get_subscriptions_info_by_topic('/fol/cmd_vel')
    reports = [s.message for s in diags if 'geometry_msgs/msg/Twist ' in s.message]
    assert reports and 'takes geometry_msgs/msg/TwistStamped' in reports[0]
    assert len(reports) == 1                              # once, not every second


def test_a_spinning_vehicle_publishes_its_heading_wrapped(rig):
    """A vehicle turning on the spot publishes theta in (-pi, pi] (it had grown to
    -15.55), while it integrates the continuous angle; its odometry's yaw agrees."""
    import math
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.vehicle_node import VehicleNode
    context, add, executor = rig
    vehicle = add(VehicleNode(namespace='/spinner', context=context, parameter_overrides=[
        Parameter('cmd_timeout', value=0.0)]))
    probe = add(rclpy.create_node('probe', context=context))
    cmd = probe.create_publisher(JointState, '/spinner/cmd_inputs', 10)
    thetas, yaws = [], []
    probe.create_subscription(JointState, '/spinner/state',
                              lambda m: thetas.append(m.position[2]), 50)
    probe.create_subscription(Odometry, '/spinner/odom', lambda m: yaws.append(
        2.0 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w)), 50)
    spin(executor, 1.0)
    last = [0.0]

    def send():
        if time.monotonic() - last[0] >= 0.02:
            last[0] = time.monotonic()
            cmd.publish(JointState(name=['v', 'omega'], position=[0.0, 8.0]))
    spin(executor, 1.5, send)                      # about 12 rad
    assert abs(vehicle.p[2]) > 2 * math.pi         # the core's angle is continuous
    assert thetas and all(-math.pi < th <= math.pi for th in thetas)
    assert max(thetas) > 3.0 and min(thetas) < -3.0            # it went round
    wrapped = math.atan2(math.sin(vehicle.p[2]), math.cos(vehicle.p[2]))
    assert abs(math.remainder(yaws[-1] - wrapped, 2 * math.pi)) < 0.2
