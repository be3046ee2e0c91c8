"""Stand-ins written for the tests: robot bases (``nav_msgs/Odometry`` out, ``cmd_vel`` in)
and planners (velocity commands on ``nominal_cmd_vel`` straight at each robot's goal), the
robots and planners of users who put coord_ros between the two."""
import math
import time

import numpy as np

#: the planners' cruising speed [m/s]
SPEED = 0.4
RADIUS = 1.0


def head_on_doc(n=2):
    """``n`` single integrators on a circle of ``RADIUS``, each taking its planner's command."""
    limits = {'vx': [-0.5, 0.5], 'vy': [-0.5, 0.5]}
    angles = [2 * math.pi * k / n for k in range(n)]
    return {'name': 'under_a_planner', 'graph': 'undirected', 'dt': 0.05, 'duration': 0.0,
            'controller': {'distributed': True, 'deadlock': 'resolve'},
            'vehicles': [{'id': f'r{k}', 'model': 'single_integrator',
                          'initial': [round(-RADIUS * math.cos(a), 9),
                                      round(-RADIUS * math.sin(a), 9)],
                          'limits': limits, 'nominal': 'topic'}
                         for k, a in enumerate(angles)],
            'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}


def unicycle_doc(n=2):
    """``n`` unicycles on a circle, facing the centre, each under its planner."""
    doc = head_on_doc(n)
    for v in doc['vehicles']:
        x, y = v['initial']
        v['model'], v['initial'] = 'unicycle', [x, y, math.atan2(-y, -x)]
        v['limits'] = {'v': [-0.5, 0.5], 'omega': [-2.0, 2.0]}
    return doc


def straight_log(doc, speed=0.4, until=6.0, every=0.05):
    """What a straight-line planner sent: each vehicle at ``speed`` straight at the start
    opposite its own from t = 0, every ``every`` s until ``until``."""
    rows = []
    for v in doc['vehicles']:
        x, y = v['initial']
        d = math.hypot(x, y)
        for k in range(int(round(until / every)) + 1):
            rows.append((k * every, v['id'], -speed * x / d, -speed * y / d, 0.0))
    return rows


class Planner:
    """The robots' planners: each publishes at 20 Hz a twist straight at its goal at
    ``SPEED`` (slowing within 0.2 m), from the states its robot publishes; ``silent`` ones
    publish nothing."""

    def __init__(self, node, goals):
        from geometry_msgs.msg import TwistStamped
        from sensor_msgs.msg import JointState
        self.node, self.goals, self.xy, self.speed, self.silent = node, goals, {}, {}, set()
        self.speeds = {}                      # vid -> [(state stamp [s], planar speed)]
        self.sent = {}                        # vid -> stamp [s] of its last command
        self.track = []                       # {vid: (x, y)} as heard, one per state
        self.pubs = {v: node.create_publisher(TwistStamped, f'/{v}/nominal_cmd_vel', 10)
                     for v in goals}
        self.commanded = {}                   # vid -> [(stamp [s], |u|)] its controller sent
        for v in goals:
            node.create_subscription(JointState, f'/{v}/state',
                                     lambda msg, v=v: self.on_state(v, msg), 10)
            node.create_subscription(JointState, f'/{v}/cmd_inputs',
                                     lambda msg, v=v: self.on_inputs(v, msg), 10)
        node.create_timer(0.05, self.tick)

    def on_inputs(self, vid, msg):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.commanded.setdefault(vid, []).append((stamp, float(np.hypot(*msg.position))))

    def on_state(self, vid, msg):
        self.xy[vid] = (msg.position[0], msg.position[1])
        self.speed[vid] = math.hypot(msg.velocity[0], msg.velocity[1]) if msg.velocity else 0.0
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.speeds.setdefault(vid, []).append((stamp, self.speed[vid]))
        if len(self.xy) == len(self.pubs):
            self.track.append(dict(self.xy))

    def home(self):
        return len(self.xy) == len(self.goals) and all(
            math.dist(self.xy[v], g) <= 0.05 for v, g in self.goals.items())

    def tick(self):
        from geometry_msgs.msg import TwistStamped
        for vid, pub in self.pubs.items():
            if vid in self.silent or vid not in self.xy:
                continue
            e = np.subtract(self.goals[vid], self.xy[vid])
            d = float(np.hypot(*e))
            v = e / d * min(SPEED, d) if d > 1e-9 else np.zeros(2)
            msg = TwistStamped()
            now = self.node.get_clock().now()
            msg.header.stamp = now.to_msg()
            msg.twist.linear.x, msg.twist.linear.y = float(v[0]), float(v[1])
            pub.publish(msg)
            self.sent[vid] = now.nanoseconds * 1e-9


class Base:
    """A robot's base, written for the tests: a unicycle that integrates the newest ``cmd_vel``
    (TwistStamped) at 50 Hz over the time that really passed since its last tick (a busy
    executor ticks it late: a base counting 0.02 s a tick would then drive slower than
    commanded, and its partners' controllers, which predict it on the wall clock, would
    misplace it), stops on none for 0.2 s, and publishes ``nav_msgs/Odometry`` on ``odom``
    (pose in ``map``, twist in the body frame)."""

    def __init__(self, node, vid, pose):
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        self.node, self.vid, self.pose = node, vid, list(pose)
        self.cmd, self.heard, self.ticked = (0.0, 0.0), -1e9, None
        self.pub = node.create_publisher(Odometry, f'/{vid}/odom', 10)
        node.create_subscription(TwistStamped, f'/{vid}/cmd_vel', self.on_cmd, 10)
        node.create_timer(0.02, self.tick)

    def on_cmd(self, msg):
        self.cmd, self.heard = (msg.twist.linear.x, msg.twist.angular.z), time.monotonic()

    def tick(self):
        from nav_msgs.msg import Odometry
        now = time.monotonic()
        dt = 0.02 if self.ticked is None else min(now - self.ticked, 0.1)
        self.ticked = now
        v, w = self.cmd if now - self.heard < 0.2 else (0.0, 0.0)
        x, y, th = self.pose
        self.pose = [x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * w]
        msg = Odometry()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id, msg.child_frame_id = 'map', f'{self.vid}/base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = self.pose[0], self.pose[1]
        msg.pose.pose.orientation.z = math.sin(self.pose[2] / 2)
        msg.pose.pose.orientation.w = math.cos(self.pose[2] / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self.pub.publish(msg)


class UnicyclePlanner:
    """Turn-then-drive planners straight at each robot's goal (``TwistStamped`` on
    ``nominal_cmd_vel``, 20 Hz), reading the bases' poses."""

    def __init__(self, node, bases, goals):
        from geometry_msgs.msg import TwistStamped
        self.node, self.bases, self.goals = node, bases, goals
        self.pubs = {v: node.create_publisher(TwistStamped, f'/{v}/nominal_cmd_vel', 10)
                     for v in goals}
        node.create_timer(0.05, self.tick)

    def tick(self):
        from geometry_msgs.msg import TwistStamped
        for vid, pub in self.pubs.items():
            x, y, th = self.bases[vid].pose
            gx, gy = self.goals[vid]
            d = math.hypot(gx - x, gy - y)
            err = math.remainder(math.atan2(gy - y, gx - x) - th, 2 * math.pi)
            msg = TwistStamped()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.twist.linear.x = min(SPEED, d) * max(math.cos(err), 0.0) if d > 0.01 else 0.0
            msg.twist.angular.z = 2.0 * err if d > 0.01 else 0.0
            pub.publish(msg)
