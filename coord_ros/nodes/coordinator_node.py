"""``coordinator_node``: the centralized controller of an undirected task (Theorems 1-2).

Reads every member's ``state`` (lock-step: ``lockstep/next_state``), decides every member's
motion with one QP through the core's controller interface
(:func:`coord_ros.core.controller.make_controller`, the same call ``coord sim`` makes:
``control(P, t)``) and commands each member (``cmd_vel`` for unicycle-type models,
``cmd_inputs`` otherwise). Reports each member on ``/diagnostics`` as
``coord_ros/<id>/coordinator`` (OK optimal, WARN relaxed, ERROR degraded/failed, STALE when a
member's state is older than ``member_timeout``: then every member gets its safe inputs
``clip(0, lb, ub)``, since one member's motion is decided with all the others'). Progress
and deadlocks (:mod:`coord_ros.core.deadlock`) go out as ``coord_ros/coordinator/progress``:
WARN while a deadlock holds vehicles (its vehicles, rows and start), OK otherwise, with the
goals reached, the deadlocks resolved and the vehicles the resolution is turning.

A lifecycle node like the others (configure, activate, ``autostart``).
"""
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
import numpy as np
from sensor_msgs.msg import JointState

from coord_ros.core.commands import with_goal
from coord_ros.core.controller import make_controller
from coord_ros.core.errors import CoordError
from coord_ros.core.progress import goal_distances, goal_line, goals_of, unreached_line
from coord_ros.core.task import LEADER_FOLLOWER
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import ControlNode, STATE_QOS
from coord_ros.nodes.commanded import CommandInputs, declare_command_parameters, GoalTopics
from coord_ros.nodes.diagnostics import LEVELS
from coord_ros.nodes.entry import run_node
from coord_ros.nodes.params import declare
from coord_ros.paths import load as load_scenario


class CoordinatorNode(ControlNode):
    """Every member's state in, every member's command out (one QP a step)."""

    def __init__(self, scenario_file=None, **kwargs):
        super().__init__('coordinator', **kwargs)
        self.scenario_file = declare(self, 'scenario_file', scenario_file or '',
                                     'scenario YAML of an undirected task', read_only=True)
        self.declare_control()
        self.member_timeout = declare(self, 'member_timeout', 0.1, 'a member state older '
                                      'than this [s] is stale: every member gets its safe '
                                      'inputs', low=1e-3)
        self.nominal_timeout, self.nominal_stamped = declare_command_parameters(self)
        self.apply_live({
            'member_timeout': lambda v: setattr(self, 'member_timeout', float(v)),
            'nominal_timeout': lambda v: setattr(self, 'nominal_timeout', float(v)),
        })
        self.maybe_autostart()

    # lifecycle -----------------------------------------------------------------------------
    def setup(self):
        """Configure: the scenario, its controller, one subscription and one command
        publisher per member."""
        if not self.scenario_file:
            raise CoordError('parameter scenario_file is required')
        scenario = load_scenario(self.scenario_file)
        task = scenario.task
        if task.graph == LEADER_FOLLOWER:
            raise CoordError(f'{self.scenario_file}: a leader-follower tree is controlled by '
                             'one follower_node per follower, not by a coordinator')
        self.task = task
        self.dt = self.dt or scenario.dt
        self.controller = make_controller(task, scenario.options, scenario.gains)
        self.P = task.initial_state().astype(float)
        self.stamps = dict.fromkeys(task.ids)           # newest state stamp per member
        self.received = dict.fromkeys(task.ids)         # and its arrival (monotonic)
        self.safe = np.concatenate([np.clip(np.zeros(v.model.n_inputs), v.input_lower,
                                            v.input_upper) for v in task.vehicles])
        self.last_u, self.commanded_stamp, self.t0_ns = None, None, None
        self.goals, self.goal_tolerance = goals_of(task), scenario.goal_tolerance
        self.progress, self._last_progress = {}, None
        self.counts = {vid: dict.fromkeys(LEVELS, 0) for vid in task.ids}
        self.status = dict.fromkeys(task.ids, 'waiting')
        self.rejected, self.last_diag = 0, -1e18
        self.senders = []
        for v in task.vehicles:
            topic = self.peer(v.id, 'lockstep/next_state' if self.lockstep else 'state')
            self.create_subscription(JointState, topic,
                                     lambda msg, vid=v.id: self.on_state(vid, msg), STATE_QOS)
            sl = self.task.input_slices[v.id]
            if cv.has_twist_command(v.model):
                pub = self.create_publisher(TwistStamped, self.peer(v.id, 'cmd_vel'), STATE_QOS)
                frame = self.body_frame(v.id)
                self.senders.append(lambda u, stamp, m=v.model, p=pub, sl=sl, f=frame:
                                    p.publish(cv.twist_message(m, u[sl], stamp, f)))
            else:
                pub = self.create_publisher(JointState, self.peer(v.id, 'cmd_inputs'),
                                            STATE_QOS)
                self.senders.append(lambda u, stamp, m=v.model, p=pub, sl=sl:
                                    p.publish(cv.inputs_message(m, u[sl], stamp)))
        # planners' commands (nominal: topic), each on its vehicle's nominal_cmd_vel
        self.commands = CommandInputs(self, task, None, self.nominal_stamped, self.lockstep,
                                      self._command_came)
        # goals set during the run, each on its vehicle's goal_pose
        self.goal_topics = GoalTopics(self, task.ids, self._set_goal, task.ids)
        self.pub_diag = self.diagnostics_publisher()

    def start(self):
        self.t0_ns = None
        self.received = dict.fromkeys(self.task.ids)
        if not self.lockstep:
            self.timer = self.rate_timer(None, self.rate, self.on_timer)

    def hold(self):
        self.timer = self.stop_timer(self.timer)
        self.send_safe(self.get_clock().now().nanoseconds)

    def send_safe(self, stamp):
        self._send(self.safe, stamp)

    # inputs --------------------------------------------------------------------------------
    def on_state(self, vid, msg):
        try:
            p, _, stamp = cv.read_state(msg, self.task.by_id[vid].model)
        except cv.MessageRejected as exc:
            return self.reject(f'state of {vid}', exc)
        old = self.stamps[vid]
        if old is not None and stamp < old:
            return
        self.P[self.task.state_slices[vid]] = p
        self.stamps[vid], self.received[vid] = stamp, time.monotonic()
        if self.lockstep and self.active:
            self._lockstep_try()

    # control -------------------------------------------------------------------------------
    def _set_goal(self, vid, goal):
        """Drive ``vid`` to ``goal`` from now on (CoordError if no motion can reach it)."""
        self.task = with_goal(self.task, vid, goal, self.goal_tolerance)
        self.controller.set_nominals(self.task)
        self.goals = goals_of(self.task)
        self.progress.get('since', {}).pop(vid, None)

    def _lockstep_try(self):
        stamps = set(self.stamps.values())
        if len(stamps) != 1 or None in stamps:
            return                       # not every member has reported this tick yet
        stamp = stamps.pop()
        if self.commanded_stamp != stamp and not self.commands.ready(stamp):
            return                       # a commanded vehicle's command has not come yet
        if self.commanded_stamp == stamp:
            self._send(self.last_u, stamp)      # a repeated tick: repeat the commands
            return
        self._control(stamp, round(stamp / (self.dt * 1e9)) * self.dt)

    def on_timer(self):
        now = self.get_clock().now().nanoseconds
        missing = [vid for vid, r in self.received.items() if r is None]
        if missing:
            return self._report(dict.fromkeys(self.task.ids, 'waiting'),
                                {vid: 'no state yet' for vid in missing}, now)
        ages = {vid: time.monotonic() - r for vid, r in self.received.items()}
        stale = {vid: a for vid, a in ages.items() if a > self.member_timeout}
        if stale:
            self.last_u = self.safe
            self._send(self.safe, now)
            reason = ', '.join(f'{vid} silent for {a:.2f} s' for vid, a in stale.items())
            return self._report(dict.fromkeys(self.task.ids, 'leader stale'),
                                dict.fromkeys(self.task.ids, f'{reason}; safe inputs'), now)
        if self.t0_ns is None:
            self.t0_ns = int(self.time_origin * 1e9) if self.time_origin > 0 else now
        self._control(now, (now - self.t0_ns) * 1e-9)

    def _control(self, stamp, t):
        nominal = None
        if self.commands:
            nominal = self.commands.nominal(self.controller.nominal_inputs(self.P, t),
                                            self.task, self.P, stamp, self.nominal_timeout)
        step = self.controller.control(self.P, t, nominal)
        self.last_u, self.commanded_stamp = step.inputs, stamp
        if self.debug:
            counts = {s: step.status.count(s) for s in set(step.status)}
            self.get_logger().debug(f't {t:.3f} s: {counts}, {len(step.deadlocks)} '
                                    'deadlocks open')
        self._send(step.inputs, stamp)
        statuses = dict(zip(self.task.ids, step.status))
        reasons = {vid: step.reasons.get(vid, 'admissible motion found')
                   for vid in self.task.ids}
        for vid in self.commands.stale if self.commands else ():
            if statuses[vid] == 'optimal':
                statuses[vid] = 'no command'
                reasons[vid] = (f'no nominal command within {self.nominal_timeout:g} s: '
                                'commanded zero (stopping)')
        for vid, status in statuses.items():
            if status != 'optimal':
                self.get_logger().warning(f'{vid}: {status}: {reasons[vid]}',
                                          throttle_duration_sec=2.0)
        self._progress(t, step.deadlocks)
        self._report(statuses, reasons, stamp)

    def _progress(self, t, open_deadlocks):
        """Goals reached at ``(P, t)`` and the deadlocks of the controller so far."""
        dist = goal_distances(self.task, self.P[None, :])[0]
        inside = dist <= self.goal_tolerance
        since = self.progress.get('since', {})
        since = {vid: since.get(vid, t) for vid, ok in zip(self.goals, inside) if ok}
        for vid in since.keys() - self.progress.get('since', {}).keys():
            self.goal_topics.arrived(vid)
        log = self.controller.deadlock_log()
        if open_deadlocks and not self.progress.get('open'):
            d = open_deadlocks[0]
            self.get_logger().warning(f'deadlock from t = {d.start:.2f} s: '
                                      f'{", ".join(d.vehicles)} ({", ".join(d.rows[:6])})')
        self.progress = {
            'since': since, 'open': [d.to_dict() for d in open_deadlocks],
            'resolved': sum(d.end is not None for d in log),
            'turning': int(np.sum(self.controller.deadlock.beta > 0.01)),
            'distance': {vid: float(d) for vid, d in zip(self.goals, dist)}}

    def _send(self, u, stamp):
        if u is None:
            return
        for send in self.senders:
            send(u, stamp)

    def _report(self, statuses, reasons, stamp):
        for vid, status in statuses.items():
            if status not in ('waiting', 'inactive'):
                self.counts[vid][status] = self.counts[vid].get(status, 0) + 1
        progress = self._progress_status()
        signature = None if progress is None else (progress.level, progress.message)
        changed = statuses != self.status or signature != self._last_progress
        self.status = dict(statuses)
        now = time.monotonic()
        if not changed and now - self.last_diag < self.diag_period:
            return
        self.last_diag = now
        array = DiagnosticArray()
        array.header.stamp = cv.ns_to_stamp(stamp)
        for vid, status in statuses.items():
            values = {'status': status, 'rejected_messages': self.rejected,
                      **{f'count_{k.replace(" ", "_")}': n for k, n in self.counts[vid].items()}}
            array.status.append(DiagnosticStatus(
                level=LEVELS[status], name=self.status_name(vid, 'coordinator'),
                hardware_id=self.scoped(vid),
                message=reasons.get(vid, ''),
                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()]))
        if progress is not None:
            array.status.append(progress)
            self._last_progress = signature
        self.pub_diag.publish(array)

    def _progress_status(self):
        """``coord_ros/coordinator/progress``: goals reached and deadlocks (WARN while one
        holds its vehicles); ``None`` before the first step."""
        if not self.progress:
            return None
        since, opened = self.progress['since'], self.progress['open']
        goals = {'total': len(self.goals), 'reached': len(since),
                 'last_time_reached': max(since.values()) if since else None}
        deadlocks = opened + [{'end': 0.0}] * self.progress['resolved']
        message = goal_line(goals, deadlocks) or 'no goals, no deadlock'
        # how close the others are changes every step: a value, not the message (which is
        # published when it changes)
        rest = unreached_line(dict(goals, vehicles={
            vid: {'reached': vid in since, 'final_distance': d}
            for vid, d in self.progress['distance'].items()})) or ''
        values = {'goals_reached': len(since), 'goals_total': len(self.goals),
                  'deadlocks_open': len(opened), 'deadlocks_resolved': self.progress['resolved'],
                  'turning': self.progress['turning'],
                  'last_time_reached': goals['last_time_reached'] or '',
                  'goals_rest': rest,
                  'deadlock_vehicles': ' '.join(v for d in opened for v in d['vehicles']),
                  'deadlock_rows': ' '.join(r for d in opened for r in d['rows']),
                  'deadlock_start': min((d['start'] for d in opened), default='')}
        return DiagnosticStatus(
            level=DiagnosticStatus.WARN if opened else DiagnosticStatus.OK,
            name=self.status_name('coordinator', 'progress'),
            hardware_id=self.scoped('coordinator'),
            message=message,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def main(args=None):
    return run_node(CoordinatorNode, 'coordinator_node', args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
