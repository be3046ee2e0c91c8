"""Real robots: a follower node drives any robot that publishes
``nav_msgs/Odometry`` and takes ``cmd_vel``. Two stand-in robots written here (unicycle
integrators that publish only Odometry, best effort like many drivers, and take a plain
``geometry_msgs/Twist``; no coord_ros vehicle node) and one follower node with
``state_source: odometry`` and ``cmd_vel_stamped: false``: the band and the cone hold. A car
(whose steering angle Odometry cannot carry) is refused with the reason."""
import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import in_process_rig, SCEN, within  # noqa: E402

SCENARIO = str(SCEN / 'three_unicycles_leader_follower.yaml')


class StandInRobot:
    """A unicycle that integrates its ``cmd_vel`` (plain Twist) or drives by itself
    (``drive(t) -> (v, omega)``), publishing only ``odom`` (pose in ``odom``, body twist)."""

    def __init__(self, node, name, pose, drive=None, rate=100.0, skew=0.0):
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.qos import qos_profile_sensor_data
        self.node, self.name, self.drive = node, name, drive
        self.skew = int(round(skew * 1e9))    # its clock's offset [ns]: another host's clock
        self.p = np.array(pose, dtype=float)
        self.u = np.zeros(2)
        self.t0 = self.last = None
        self.pub = node.create_publisher(Odometry, f'/{name}/odom', qos_profile_sensor_data)
        node.create_subscription(Twist, f'/{name}/cmd_vel', self.on_cmd, 10)
        node.create_timer(1.0 / rate, self.tick)
        self.trace = []

    def on_cmd(self, msg):
        self.u = np.array([msg.linear.x, msg.angular.z])

    def tick(self):
        from nav_msgs.msg import Odometry
        from coord_ros.nodes import conversions as cv
        now = time.monotonic()
        if self.last is None:
            self.t0 = self.last = now
        dt, self.last = now - self.last, now
        if self.drive is not None:
            self.u = np.array(self.drive(now - self.t0))
        v, w = self.u
        x, y, th = self.p
        self.p = np.array([x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * w])
        msg = Odometry()
        msg.header.stamp = cv.ns_to_stamp(self.node.get_clock().now().nanoseconds + self.skew)
        msg.header.frame_id = 'odom'
        msg.child_frame_id = f'{self.name}/base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(self.p[0]), float(self.p[1])
        msg.pose.pose.orientation.z = math.sin(self.p[2] / 2)
        msg.pose.pose.orientation.w = math.cos(self.p[2] / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
        self.pub.publish(msg)
        self.trace.append(self.p.copy())


class Recording(StandInRobot):
    """A stand-in robot that keeps every command it receives, with its arrival time."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.received = []

    def on_cmd(self, msg):
        super().on_cmd(msg)
        self.received.append((time.monotonic(), np.array([msg.linear.x, msg.angular.z])))

    def moving(self):
        return bool(self.received) and np.abs(self.received[-1][1]).max() > 1e-3

    def after(self, t):
        return [u for when, u in self.received if when >= t]


@pytest.fixture()
def rig():
    yield from in_process_rig(19)


def _follow(rig, seconds, skew=0.0):
    """The case study's follower1 driving a stand-in robot behind a stand-in leader (its
    stamps ``skew`` seconds off) for ``seconds``: ``(scenario, leader, robot, follower)``."""
    from rclpy.parameter import Parameter
    from coord_ros.core.scenario import load_scenario
    from coord_ros.nodes.follower_node import FollowerNode
    context, add, executor = rig
    world = add(rclpy.create_node('robots', context=context))
    leader = StandInRobot(world, 'leader', [0.0, 0.0, 0.0], skew=skew,
                          drive=lambda t: (2 * math.sin(t), 2 * math.cos(2 * t)))
    robot = StandInRobot(world, 'follower1', [-1.5, 0.5, -0.32175])
    follower = add(FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('scenario_file', value=SCENARIO), Parameter('state_source', value='odometry'),
        Parameter('cmd_vel_stamped', value=False), Parameter('leader_timeout', value=0.2)]))
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
    return load_scenario(SCENARIO), leader, robot, follower


def test_a_follower_drives_odometry_robots_and_keeps_band_and_cone(rig):
    scenario, leader, robot, follower = _follow(rig, 8.0)
    n = min(len(leader.trace), len(robot.trace))
    # 8 s at 50 and 100 Hz; measured beside two busy processes: 800-802 (5 runs)
    assert within('robot poses in 8 s', n, low=301)
    assert within('optimal steps in 8 s', follower.counts['optimal'], low=301), follower.counts
    band = next(c for c in scenario.task.constraints if c.name == 'band_1')
    view = next(c for c in scenario.task.constraints if c.name == 'view_1')
    L, F = np.array(leader.trace[:n]), np.array(robot.trace[:n])
    d2 = np.sum((L[:, :2] - F[:, :2]) ** 2, axis=1)
    assert np.max(np.abs(F[-50:, :2] - F[-51:-1, :2])) > 0     # it was driven
    # tolerance 0.05 [m^2, m]: measured beside two busy processes the band went over by at
    # most 0.020 m^2 (-0.003 to 0.020 in 4 runs; -0.015 to 0.001 in 5 runs)
    # and the cone held (g from -0.0025 to -0.0022);
    # a full suite beside other work once read 0.157 m^2: a follower process
    # that is not scheduled leaves its robot on its last command
    assert within('band under [m^2]', band.lower ** 2 - d2.min(), high=0.05)
    assert within('band over [m^2]', d2.max() - band.upper ** 2, high=0.05)
    # cone: cos(angle) |a| <= <a, b> with a = leader - follower, b = follower's heading
    a = L[:, :2] - F[:, :2]
    b = np.stack([np.cos(F[:, 2]), np.sin(F[:, 2])], axis=1)
    g = math.cos(view.angle) * np.linalg.norm(a, axis=1) - np.sum(a * b, axis=1)
    assert within('cone [m]', g.max(), high=0.05)


@pytest.mark.parametrize('skew', [1.0, -1.0], ids=['ahead', 'behind'])
def test_a_leader_on_a_skewed_clock_is_never_stale_and_predicted_at_most_the_horizon(rig, skew):
    """The leader's stamps 1 s off the follower's clock (a host whose clock is off): its
    link is judged by when states arrive, so the follower never finds it stale and computes
    every step, and the band holds. Ahead, the leader's states look fresh and are used as
    they come; behind, each is predicted the whole ``predict_horizon`` (0.25 s) ahead, which
    here costs the band some of its margin (as the figures below show) but not the band."""
    scenario, leader, robot, follower = _follow(rig, 4.0, skew)
    assert follower.counts.get('leader stale', 0) == 0, follower.counts
    # beside two busy processes 400-401 of 400 (4 runs each way)
    assert within(f'optimal steps in 4 s, leader {skew:+g} s', follower.counts['optimal'],
                  low=150), follower.counts
    band = next(c for c in scenario.task.constraints if c.name == 'band_1')
    n = min(len(leader.trace), len(robot.trace))
    L, F = np.array(leader.trace[:n]), np.array(robot.trace[:n])
    d2 = np.sum((L[:, :2] - F[:, :2]) ** 2, axis=1)
    # the band's worse side [m^2] (negative: inside): beside two busy processes, ahead
    # -1.073 to -1.067, behind -0.920 to -0.873 (4 runs each)
    assert within(f'band off [m^2], leader {skew:+g} s',
                  max(band.lower ** 2 - d2.min(), d2.max() - band.upper ** 2), high=0.05)


def test_odometry_refuses_a_car_with_the_reason(rig, tmp_path):
    from rclpy.parameter import Parameter
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.core.errors import CoordError
    context, add, executor = rig
    with pytest.raises(CoordError, match='Odometry carries a planar pose'):
        FollowerNode(namespace='/follower', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(SCEN / 'car_unicycle_narrow.yaml')),
            Parameter('vehicle_id', value='follower'),
            Parameter('state_source', value='odometry')])
