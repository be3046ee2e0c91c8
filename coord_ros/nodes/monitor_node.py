"""``monitor_node``: evaluates every constraint of the scenario from every vehicle's state.

Publishes ``/coord/constraints`` (``sensor_msgs/JointState``, one entry per constraint row:
``name`` = row name, ``position`` = value ``g`` or ``Phi`` in the row's units, ``velocity`` =
margin (``-g`` for an inequality, ``-|Phi|`` for an equality: >= 0 holds), ``effort`` = how many
evaluations violated the row so far), ``/coord/markers`` (``visualization_msgs/MarkerArray``:
distance bands as circles around the first vehicle, visibility cones from the observer),
``/coord/obstacles`` (``visualization_msgs/MarkerArray``, latched: each obstacle grey, a
circle as a cylinder, a polygon as its outline, and dashed-grey the boundary its clearance
keeps vehicles outside of; republished with the markers, moving obstacles where they are) and
a summary on ``/diagnostics``. Velocity-level rows (references) are evaluated as the tracking
residual of the motion the vehicle reports.

Free-running, the vehicles' newest states carry different stamps (up to a period apart): each
evaluation predicts every state to one instant from its stamp and velocity
(:func:`coord_ros.core.prediction.predict`, at most 0.25 s), so that a row never mixes
positions of different times (that mix alone read as cone violations of 0.003-0.005 m on the
three-unicycle case). Lock-step evaluates the committed states of one tick, exactly.
"""
import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point, Pose, PoseArray
import numpy as np
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from coord_ros.core.constraints import EQUALITY
from coord_ros.core.errors import CoordError
from coord_ros.core.layout import RowLayout
from coord_ros.core.obstacles import obstacles_of
from coord_ros.core.prediction import HORIZON, predict
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import (LATCHED_QOS, LATCHED_STATE_QOS, ManagedNode,
                                  STATE_QOS)
from coord_ros.nodes.diagnostics import status_array
from coord_ros.nodes.entry import run_node
from coord_ros.nodes.params import declare, frame
from coord_ros.paths import load as load_scenario


class MonitorNode(ManagedNode):
    """Every constraint's value and margin, from every vehicle's ``state``."""

    def __init__(self, scenario_file=None, **kwargs):
        super().__init__('monitor', **kwargs)
        path = declare(self, 'scenario_file', scenario_file or '', 'scenario YAML',
                       read_only=True)
        self.rate = declare(self, 'rate_hz', 50.0, 'publish rate [Hz] (free-running)',
                            low=0.1, high=10000.0)
        self.marker_rate = declare(self, 'markers_rate_hz', 5.0, 'marker rate [Hz]', low=0.0)
        self.eq_tol = declare(self, 'equality_tolerance', 2e-3, '|Phi| above this counts as '
                              'a violation [row units]', low=0.0)
        self.ineq_tol = declare(self, 'inequality_tolerance', 1e-9, 'g above this counts as a '
                                'violation [row units]', low=0.0)
        self.lockstep = declare(self, 'lockstep', False, 'evaluate once per complete set of '
                                'states with one stamp (read at configure; lock-step sets '
                                'use_sim_time)')
        self.at_configure({'lockstep': lambda v: setattr(self, 'lockstep', bool(v))})
        self.frame_id = frame(declare(self, 'frame_id', 'map', 'frame of the markers'))
        self.time_origin = declare(self, 'time_origin', 0.0, 'free-running: ROS time [s] of '
                                   't = 0 (as given to the vehicles), read at activation',
                                   low=0.0)
        self.scenario_file = path
        self.timer = self.marker_timer = None
        self.apply_live({
            'rate_hz': self._set_rate,
            'markers_rate_hz': self._set_marker_rate,
            'equality_tolerance': lambda v: setattr(self, 'eq_tol', float(v)),
            'inequality_tolerance': lambda v: setattr(self, 'ineq_tol', float(v)),
            'frame_id': lambda v: setattr(self, 'frame_id', frame(v)),
            'time_origin': lambda v: setattr(self, 'time_origin', float(v)),
        })
        self.maybe_autostart()

    # lifecycle -----------------------------------------------------------------------------
    def setup(self):
        """Configure: the scenario's compiled row layout and the endpoints."""
        path = self.scenario_file
        if not path:
            raise CoordError('parameter scenario_file is required')
        self.scenario = load_scenario(path)
        self.task = self.scenario.task
        self.rows = [(c, n) for c in self.task.constraints for n in c.row_names]
        self.names = [n for _, n in self.rows]
        # the compiled row layout (every vehicle's state known): values of all rows at once
        self.layout = RowLayout(self.task, decide=(), known=self.task.ids, inputs=False)
        self.rate_rows = []            # velocity-level constraints and their first column
        col = 0
        for c in self.task.constraints:
            if c.order != 0:
                self.rate_rows.append((c, col))
            col += c.n_rows
        self.is_eq = np.array([c.kind == EQUALITY for c, _ in self.rows])
        self.violations = np.zeros(len(self.rows), dtype=int)
        self.worst = np.zeros(len(self.rows))
        self.evaluations = 0
        self.latest = {}               # id -> (p, pdot, stamp)
        self.rejected = 0
        self.last_stamp = None
        self.pending = {}              # lock-step: stamp -> {id: committed state}
        self.repeated = set()          # lock-step: ids that re-sent the last evaluated stamp
        self.last_msg = None
        self.last_diag = 0.0
        for v in self.task.vehicles:
            self.create_subscription(JointState, self.peer(v.id, 'state'),
                                     lambda msg, vid=v.id: self.on_state(vid, msg), STATE_QOS)
        self.pub = self.create_publisher(JointState, 'constraints', LATCHED_STATE_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', LATCHED_QOS)
        self.pub_poses = self.create_publisher(PoseArray, 'poses', LATCHED_QOS)
        self.obstacles = obstacles_of(self.task)
        self.pub_obstacles = (self.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
                              if self.obstacles else None)
        self.pub_diag = self.diagnostics_publisher()

    def start(self):
        """Activate: evaluate (free-running: on the timer) and draw markers."""
        if not self.lockstep:
            self.timer = self.rate_timer(None, self.rate, self.evaluate)
        self.marker_timer = self.rate_timer(None, self.marker_rate, self.publish_markers)

    def hold(self):
        """Deactivate: stop evaluating and drawing."""
        self.timer = self.stop_timer(self.timer)
        self.marker_timer = self.stop_timer(self.marker_timer)

    def _set_rate(self, value):
        self.rate = float(value)
        self.timer = self.retime(self.timer, self.rate, self.evaluate)

    def _set_marker_rate(self, value):
        self.marker_rate = float(value)
        if self.active:
            self.marker_timer = self.rate_timer(self.marker_timer, self.marker_rate,
                                                self.publish_markers)

    def on_state(self, vid, msg):
        try:
            p, pdot, stamp = cv.read_state(msg, self.task.by_id[vid].model)
        except cv.MessageRejected as exc:
            return self.reject(f'state of {vid}', exc)
        if pdot is None:
            self.rejected += 1
            return
        self.latest[vid] = (p, pdot, stamp)
        if self.lockstep:
            # one evaluation per step, once every vehicle committed that step
            if self.last_stamp is not None and stamp <= self.last_stamp:
                if stamp == self.last_stamp:        # a re-sent tick: answer it once more
                    self.repeated.add(vid)
                    if len(self.repeated) == len(self.task.ids) and self.last_msg is not None:
                        self.repeated.clear()
                        self.pub.publish(self.last_msg)
                return
            group = self.pending.setdefault(stamp, {})
            group[vid] = (p, pdot, stamp)
            if len(group) == len(self.task.ids):
                self.latest.update(group)
                for s in [s for s in self.pending if s <= stamp]:
                    del self.pending[s]
                self.last_stamp = stamp
                self.repeated.clear()
                self.evaluate(stamp)

    def evaluate(self, stamp=None):
        if len(self.latest) < len(self.task.ids):
            return
        states = {vid: v[0] for vid, v in self.latest.items()}
        vel = {vid: v[1] for vid, v in self.latest.items()}
        if stamp is None:
            # free-running: the vehicles' newest states carry different stamps; evaluate them
            # all at one instant, each predicted from its stamp and velocity (what it does
            # under its held command), else a row mixes positions up to a period apart
            stamp = self.get_clock().now().nanoseconds
            states = {vid: predict(self.task.by_id[vid].model, p, vel[vid],
                                   (stamp - self.latest[vid][2]) * 1e-9, HORIZON)[0]
                      for vid, p in states.items()}
        t = stamp * 1e-9 - (0.0 if self.lockstep else self.time_origin)
        values = self.layout.evaluate(self.layout.stack(states), t)
        for c, col in self.rate_rows:
            vid = c.vehicles[0]
            if vel[vid] is None or (not self.lockstep and self.time_origin <= 0.0):
                values[col:col + c.n_rows] = np.nan     # no common time base
            else:
                # a velocity-level row, evaluated at the state that carried the velocity and
                # at its time (the predicted state turned the heading under the velocity)
                p, _, stamp_v = self.latest[vid]
                tv = stamp_v * 1e-9 - (0.0 if self.lockstep else self.time_origin)
                values[col:col + c.n_rows] = c.rate(p, vel[vid], t=tv)
        viol = np.where(self.is_eq, np.abs(values), np.maximum(values, 0.0))
        viol = np.nan_to_num(viol, nan=0.0)
        tol = np.where(self.is_eq, self.eq_tol, self.ineq_tol)
        self.violations += viol > tol
        self.worst = np.maximum(self.worst, viol)
        self.evaluations += 1
        msg = JointState()
        msg.header.stamp = cv.ns_to_stamp(stamp)
        msg.name = self.names
        msg.position = [float(v) for v in values]
        msg.velocity = [float(v) for v in np.where(self.is_eq, -np.abs(values), -values)]
        msg.effort = [float(v) for v in self.violations]
        self.pub.publish(msg)
        self.last_msg = msg
        now = time.monotonic()
        if now - self.last_diag >= 1.0:
            self.last_diag = now
            level = (DiagnosticStatus.WARN if np.any(self.violations) else DiagnosticStatus.OK)
            worst = {f'max_violation/{n}': f'{w:.3g}' for n, w in zip(self.names, self.worst)}
            if not self.lockstep:        # how old each vehicle's newest state is [s]: the
                # supervisor hears the vehicles through this (SILENCE)
                worst.update({f'state_age/{vid}': f'{(stamp - v[2]) * 1e-9:.3f}'
                              for vid, v in self.latest.items()})
            self.pub_diag.publish(status_array(
                stamp, self.status_name('monitor'), self.scoped('monitor'), level,
                f'{int(np.sum(self.violations > 0))} of {len(self.names)} rows violated so far',
                {'evaluations': self.evaluations, 'rejected_messages': self.rejected, **worst}))

    def publish_obstacles(self, stamp, t):
        """The obstacles at time ``t`` [s] on ``obstacles`` (module docstring)."""
        array = MarkerArray()
        for k, (ob, clearance) in enumerate(self.obstacles):
            ns = f'obstacle/{ob.name}'
            if ob.shape == 'circle':
                (cx, cy), _ = ob.center_at(t)
                m = Marker()
                m.header.frame_id, m.header.stamp = self.frame_id, stamp
                m.ns, m.id, m.type, m.action = ns, 0, Marker.CYLINDER, Marker.ADD
                m.pose.position.x, m.pose.position.y = float(cx), float(cy)
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = 2.0 * ob.radius
                m.scale.z = 0.05
                m.color.r = m.color.g = m.color.b = 0.5
                m.color.a = 0.6
                array.markers.append(m)
                ring = ob.radius + clearance
                pts = [(cx + ring * math.cos(a), cy + ring * math.sin(a))
                       for a in np.linspace(0, 2 * math.pi, 49)]
            else:
                v = [tuple(map(float, p)) for p in ob.vertices]
                array.markers.append(self._line(0, ns, stamp, v + v[:1], (0.5, 0.5, 0.5)))
                pts = ob.grown_outline(clearance)
            if pts:
                array.markers.append(self._line(1, ns, stamp, pts, (0.35, 0.35, 0.35)))
        self.pub_obstacles.publish(array)

    def publish_markers(self):
        stamp = cv.ns_to_stamp(self.get_clock().now().nanoseconds)
        if self.pub_obstacles is not None:
            self.publish_obstacles(stamp, self.get_clock().now().nanoseconds * 1e-9)
        if len(self.latest) < len(self.task.ids):
            return
        array = MarkerArray()
        for k, c in enumerate(self.task.constraints):
            if c.type_name not in ('distance', 'distance_band', 'visibility'):
                continue
            pi = self.latest[c.vehicles[0]][0]
            pj = self.latest[c.vehicles[1]][0]
            mi, mj = (self.task.by_id[v].model for v in c.vehicles)
            if c.type_name == 'visibility':
                ox, oy = pj[mj.index('x')], pj[mj.index('y')]
                th = pj[mj.index('theta')]
                r = max(math.hypot(pi[mi.index('x')] - ox, pi[mi.index('y')] - oy), 0.5) * 1.2
                pts = [(ox + r * math.cos(th - c.angle), oy + r * math.sin(th - c.angle)),
                       (ox, oy),
                       (ox + r * math.cos(th + c.angle), oy + r * math.sin(th + c.angle))]
                array.markers.append(self._line(k, c.name, stamp, pts, (0.1, 0.4, 1.0)))
                continue
            cx, cy = pi[mi.index('x')], pi[mi.index('y')]
            radii = ([c.lower, c.upper] if c.type_name == 'distance_band' else [c.distance])
            for q, r in enumerate(radii):
                pts = [(cx + r * math.cos(a), cy + r * math.sin(a))
                       for a in np.linspace(0, 2 * math.pi, 49)]
                array.markers.append(self._line(k * 2 + q + 1000, c.name, stamp, pts,
                                                (1.0, 0.5, 0.0)))
        self.pub_markers.publish(array)
        poses = PoseArray()
        poses.header.frame_id, poses.header.stamp = self.frame_id, stamp
        for v in self.task.vehicles:              # the fleet, in the scenario's order
            if {'x', 'y'} <= set(v.model.state_names):
                pose = Pose()
                cv.planar_pose(v.model, self.latest[v.id][0], pose)
                poses.poses.append(pose)
        self.pub_poses.publish(poses)

    def _line(self, mid, ns, stamp, pts, rgb):
        m = Marker()
        m.header.frame_id = self.frame_id
        m.header.stamp = stamp
        m.ns, m.id, m.type, m.action = ns, mid, Marker.LINE_STRIP, Marker.ADD
        m.scale.x = 0.02
        m.color.r, m.color.g, m.color.b, m.color.a = (*rgb, 0.8)
        m.pose.orientation.w = 1.0
        m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in pts]
        return m


def main(args=None):
    return run_node(MonitorNode, 'monitor_node', args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
