"""``distributed_node``: one vehicle's own controller in the distributed filter.

No coordinator: each vehicle of an undirected task of inequalities (``controller:
{distributed: true}``) gets one of these, in its namespace (``/<id>/controller``). It reads
its own ``state`` and the ``state`` of the partners it must hear (:mod:`coord_ros.core.listening`:
all of them with ``listen_radius`` 0, its neighbours within a radius otherwise), solves its
own QP with its half of every pair row (:class:`coord_ros.core.distributed.VehicleController`,
the same numbers as ``coord sim --distributed`` for this vehicle), commands only its vehicle
(``cmd_vel`` for unicycle-type models, ``cmd_inputs`` otherwise) and reports on
``/diagnostics`` as ``coord_ros/<id>/controller``: OK optimal, WARN relaxed, STALE when its
own state or a partner it needs is older than ``neighbour_timeout`` (it then commands its
safe inputs ``clip(0, lb, ub)``: each side of a pair keeps its own half, so stopping alone is
safe), with its goal and whether a deadlock holds it.

Lock-step, it computes once its own state and every needed partner's state of the tick have
arrived. A lifecycle node like the others (configure, activate, ``autostart``).
"""
import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState

from coord_ros.core.commands import with_commands
from coord_ros.core.distributed import check_distributable, listen_floor, VehicleController
from coord_ros.core.errors import CoordError
from coord_ros.core.listening import listening
from coord_ros.core.prediction import HORIZON, predict
from coord_ros.core.pruning import speed_bound
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import ControlNode, LATEST_QOS, STATE_QOS
from coord_ros.nodes.commanded import (CommandInputs, declare_command_parameters,
                                       declare_nominal_source, GoalTopics)
from coord_ros.nodes.diagnostics import LEVELS, status_array
from coord_ros.nodes.entry import run_node
from coord_ros.nodes.params import declare, declare_robot_interface
from coord_ros.paths import load as load_scenario

#: diagnostics status of a vehicle whose own state or a needed partner's is too old
STALE = 'neighbour stale'


class DistributedNode(ControlNode):
    """One vehicle's own QP: its state and its partners' in, its command out."""

    def __init__(self, vehicle_id=None, scenario_file=None, **kwargs):
        super().__init__('controller', **kwargs)
        ns_id = self.get_namespace().strip('/').split('/')[-1]
        self.scenario_file = declare(self, 'scenario_file', scenario_file or '',
                                     'scenario YAML of an undirected task of inequalities',
                                     read_only=True)
        self.vid = declare(self, 'vehicle_id', vehicle_id or ns_id,
                           'the vehicle this node controls (default: the namespace)',
                           read_only=True)
        self.declare_control()
        self.timeout = declare(self, 'neighbour_timeout', 0.1, 'free-running: its own state '
                               'or a needed partner state older than this [s] is stale: the '
                               'vehicle holds its safe inputs', low=1e-3)
        self.radius = declare(self, 'listen_radius', 0.0, 'hear the partners that can be '
                              'within this distance [m] (0: every partner, exactly coord '
                              "sim's run; otherwise at least the pair rows' reach radius)",
                              low=0.0)
        self.horizon = declare(self, 'predict_horizon', HORIZON, 'free-running: every state '
                               'is predicted to the control time from its stamp and velocity, '
                               'at most this far ahead [s] (0: off)', low=0.0, high=10.0)
        self.lead = declare(self, 'listen_lead', 0.5, 'start hearing a partner this long [s] '
                            'before it can come within listen_radius', low=0.0, high=60.0,
                            read_only=True)
        self.state_source, self.cmd_vel_stamped = declare_robot_interface(self)
        self.nominal_timeout, self.nominal_stamped = declare_command_parameters(self)
        self.nominal_source = declare_nominal_source(self)
        self.apply_live({
            'nominal_timeout': lambda v: setattr(self, 'nominal_timeout', float(v)),
            'neighbour_timeout': lambda v: setattr(self, 'timeout', float(v)),
            'listen_radius': self._set_radius,
            'predict_horizon': lambda v: setattr(self, 'horizon', float(v)),
        })
        self.maybe_autostart()

    # lifecycle -----------------------------------------------------------------------------
    def setup(self):
        """Configure: the scenario, this vehicle's share of the distributed step, its own
        subscription and command publisher, and one subscription per partner (every partner
        is heard until first heard)."""
        if not self.scenario_file:
            raise CoordError('parameter scenario_file is required')
        scenario = load_scenario(self.scenario_file)
        task = scenario.task
        check_distributable(task)
        if self.vid not in task.by_id:
            raise CoordError(f'vehicle {self.vid!r} is not in {self.scenario_file} '
                             f'(vehicles: {", ".join(task.ids)})')
        self.dt = self.dt or scenario.dt
        if self.nominal_source:
            task = with_commands(task, self.vid)
        self.own = VehicleController(task, self.vid, scenario.options)
        local = self.own.task
        self.local, self.vehicle = local, task.by_id[self.vid]
        self.floor = listen_floor(task, self.vid, scenario.options)
        self._set_radius(self.radius)
        self.P = local.initial_state().astype(float)
        self.V = np.zeros_like(self.P)         # the velocities that came with the states
        self.members = local.ids
        # per member: the stamp of its state in P [ns] (lock-step: of the tick computed last)
        # and, free-running, when that state arrived (monotonic)
        self.placed = dict.fromkeys(self.members)
        self.received = dict.fromkeys(self.members)
        self.partners = self.own.partners
        # per partner: where its x, y sit in P, its speed bound, whether it is heard
        self._xy = np.array([[local.state_slices[v].start + local.by_id[v].model.index(s)
                              if local.by_id[v].model.has_states('x', 'y') else -1
                              for s in ('x', 'y')] for v in self.partners],
                            dtype=int).reshape(-1, 2)
        self._speed = np.array([speed_bound(local.by_id[v]) for v in self.partners])
        self._own_speed = speed_bound(self.vehicle)
        model = self.vehicle.model
        sl = local.state_slices[self.vid]
        self._own_xy = (sl.start + model.index('x'), sl.start + model.index('y')) \
            if model.has_states('x', 'y') else None
        self._subs = {}                 # partner -> its state subscription while heard
        self._ticks = {}                # lock-step: stamp -> {vid: state} of that tick
        self.need = np.ones(len(self.partners), dtype=bool)
        self.safe_u = np.clip(np.zeros(model.n_inputs), self.vehicle.input_lower,
                              self.vehicle.input_upper)
        self.last_u, self.commanded_stamp, self.t0_ns = None, None, None
        self.goal = self.vehicle.nominal.get('goal') if 'goal' in dict(self.vehicle.nominal) \
            else None
        self.goal_tolerance, self.reached_at = scenario.goal_tolerance, None
        self.counts = dict.fromkeys(LEVELS, 0)
        self.counts[STALE] = 0
        self.status, self.reason, self.rejected, self.last_diag = 'waiting', '', 0, -1e18
        self.deadlock = self.deadlock_rows = ''
        self.odometry = self.state_source == 'odometry'
        if self.odometry:
            if self.lockstep:
                raise CoordError('state_source odometry runs free (a robot does not step on '
                                 '/clock): lockstep needs the vehicles of coord_ros')
            for v in local.vehicles:
                cv.check_odometry_model(v.model, v.id)
        self._read = cv.read_odometry if self.odometry else cv.read_state
        self._state_type = Odometry if self.odometry else JointState
        self.create_subscription(self._state_type,
                                 'odom' if self.odometry else self._topic(self.vid),
                                 lambda msg: self.on_state(self.vid, msg), self._state_qos())
        self.cmd_frame = self.body_frame(self.vid)
        if cv.has_twist_command(model):
            pub = self.create_publisher(TwistStamped if self.cmd_vel_stamped else Twist,
                                        'cmd_vel', STATE_QOS)
            self._send = lambda u, stamp: pub.publish(
                cv.twist_message(model, u, stamp, self.cmd_frame, self.cmd_vel_stamped))
        else:
            pub = self.create_publisher(JointState, 'cmd_inputs', STATE_QOS)
            self._send = lambda u, stamp: pub.publish(cv.inputs_message(model, u, stamp))
        for vid in self.partners:       # every partner is heard until first heard
            self._hear(vid)
        # commands from outside (nominal: topic): its own, and its partners' so that the
        # deadlock rules know what each intends as the bulk step does
        self.commands = CommandInputs(self, local, self.vid, self.nominal_stamped,
                                      self.lockstep, self._command_came)
        # a goal set during the run on its own goal_pose (a partner's live goal is not heard:
        # that would be a subscription per partner on every robot; its deadlock rules read
        # the partner's scenario nominal, and no row depends on it)
        self.goals = GoalTopics(self, (self.vid,), self._set_goal, (self.vid,), self.vid)
        self.pub_diag = self.diagnostics_publisher()

    def _set_goal(self, vid, goal):
        """Drive ``vid`` to ``goal`` from now on (the go-to-point law; CoordError if none
        can reach it)."""
        self.own.set_goal(vid, goal, self.goal_tolerance)
        self.local = self.own.task
        if vid == self.vid:
            self.goal, self.reached_at = (float(goal[0]), float(goal[1])), None

    def _state_qos(self):
        """Lock-step needs every state of every tick (reliable, a queue); free-running only
        the newest of each (:data:`~coord_ros.nodes.base.LATEST_QOS`; best effort, which a
        robot's odometry, reliable or not, matches)."""
        return STATE_QOS if self.lockstep else LATEST_QOS

    def _topic(self, vid):
        if self.odometry:
            return self.peer(vid, 'odom')
        return self.peer(vid, 'lockstep/next_state' if self.lockstep else 'state')

    def start(self):
        self.t0_ns = None
        self.received = dict.fromkeys(self.members)
        for vid in self.partners:       # after a deactivation: every partner heard again
            self._hear(vid)
        if not self.lockstep:
            self.timer = self.rate_timer(None, self.rate, self.on_timer)

    def hold(self):
        self.timer = self.stop_timer(self.timer)
        self.send_safe(self.get_clock().now().nanoseconds)
        self._report('inactive', 'deactivated: commanding the safe inputs',
                     self.get_clock().now().nanoseconds)

    def send_safe(self, stamp):
        self._send(self.safe_u, stamp)

    def _set_radius(self, value):
        value = float(value)
        if value > 0.0 and hasattr(self, 'floor') and value < self.floor:
            raise CoordError(f'listen_radius {value:g} m is below the reach of '
                             f"{self.vid}'s pair rows, {self.floor:.3g} m: a partner "
                             'unheard there could bind its QP')
        self.radius = value

    # hearing partners ----------------------------------------------------------------------
    def _hear(self, vid):
        if vid not in self._subs:
            self._subs[vid] = self.create_subscription(
                self._state_type, self._topic(vid), lambda msg, v=vid: self.on_state(v, msg),
                self._state_qos())

    def _stop_hearing(self, vid):
        sub = self._subs.pop(vid, None)
        if sub is not None:
            self.destroy_subscription(sub)
            if self._owned is not None and sub in self._owned:
                self._owned.remove(sub)

    def _listen(self, now_ns):
        """Update whom this vehicle hears and needs at ROS time ``now_ns``
        (:func:`coord_ros.core.listening.listening`)."""
        radius = math.inf if self.radius <= 0.0 else self.radius
        if not self.partners:
            return
        if not math.isfinite(radius) or self._own_xy is None:
            self.need[:] = True
            return
        stamps = np.array([np.nan if self.placed[v] is None else self.placed[v]
                           for v in self.partners], dtype=float)
        age = np.where(np.isnan(stamps), np.inf, (now_ns - stamps) * 1e-9)
        xy = np.where(self._xy >= 0, self.P[np.maximum(self._xy, 0)], np.nan)
        heard = np.array([v in self._subs for v in self.partners])
        own = self.P[list(self._own_xy)]
        need, want = listening(own, self._own_speed, xy, age, self._speed, radius, self.lead,
                               hold=1.0, heard=heard)
        need |= np.isnan(stamps)         # never heard: where it is, is not known
        want |= need
        self.need = need
        for vid, w, h in zip(self.partners, want.tolist(), heard.tolist()):
            if w and not h:
                self._hear(vid)
            elif h and not w:
                self._stop_hearing(vid)
            if w != h and self.debug:
                self.get_logger().debug(f'{"hearing" if w else "no longer hearing"} {vid}')

    # inputs --------------------------------------------------------------------------------
    def on_state(self, vid, msg):
        try:
            p, pdot, stamp = self._read(msg, self.local.by_id[vid].model)
        except cv.MessageRejected as exc:
            return self.reject(f'state of {vid}', exc)
        if self.lockstep:
            # by tick: a partner whose controller is a step ahead announces its state of the
            # next tick before this vehicle has computed the current one
            if self.commanded_stamp is None or stamp >= self.commanded_stamp:
                self._ticks.setdefault(stamp, {})[vid] = p
            if self.active:
                self._lockstep_try()
            return
        old = self.placed[vid]
        if old is not None and stamp < old:
            return
        sl = self.local.state_slices[vid]
        self.P[sl] = p
        self.V[sl] = 0.0 if pdot is None else pdot
        self.placed[vid], self.received[vid] = stamp, time.monotonic()

    # control -------------------------------------------------------------------------------
    def _needed(self):
        return [v for v, n in zip(self.partners, self.need.tolist()) if n]

    def _lockstep_try(self):
        """Compute the oldest tick that has this vehicle's state and every needed
        partner's; the tick already commanded (re-sent) gets its command again."""
        while True:
            mine = [s for s, states in self._ticks.items() if self.vid in states]
            if not mine:
                return
            stamp = min(mine)
            states = self._ticks[stamp]
            if stamp == self.commanded_stamp:
                self._send(self.last_u, stamp)      # a repeated tick: repeat the command
                del self._ticks[stamp]
                continue
            if any(v not in states for v in self._needed()) or not self.commands.ready(stamp):
                return                    # not every needed state (or command) is here yet
            for vid, p in states.items():
                self.P[self.local.state_slices[vid]] = p
                self.placed[vid] = stamp
            for s in [s for s in self._ticks if s <= stamp]:
                del self._ticks[s]
            self._control(stamp, round(stamp / (self.dt * 1e9)) * self.dt)
            self._listen(stamp)

    def on_timer(self):
        now = self.get_clock().now().nanoseconds
        self._listen(now)
        members = [self.vid, *self._needed()]
        missing = [v for v in members if self.received[v] is None]
        if missing:
            return self._report('waiting', f'no state yet from {", ".join(missing[:4])}'
                                f'{" ..." if len(missing) > 4 else ""}', now)
        clock = time.monotonic()
        stale = [(v, clock - self.received[v]) for v in members
                 if clock - self.received[v] > self.timeout]
        if stale:
            self.last_u = self.safe_u
            self._send(self.safe_u, now)
            return self._report(STALE, ', '.join(f'{v} silent for {a:.2f} s'
                                                 for v, a in stale[:4]) + '; safe inputs', now)
        if self.t0_ns is None:
            self.t0_ns = int(self.time_origin * 1e9) if self.time_origin > 0 else now
        self._control(now, (now - self.t0_ns) * 1e-9, self._predicted(now, members))

    def _predicted(self, now, members):
        """``P`` with each heard member's state predicted to ``now`` from its stamp and
        velocity (:func:`coord_ros.core.prediction.predict`, at most ``predict_horizon``): a
        late message costs a prediction error instead of the whole delay."""
        if self.horizon <= 0.0:
            return self.P
        P = self.P.copy()
        for vid in members:
            sl = self.local.state_slices[vid]
            P[sl] = predict(self.local.by_id[vid].model, self.P[sl], self.V[sl],
                            (now - self.placed[vid]) * 1e-9, self.horizon)[0]
        return P

    def _control(self, stamp, t, P=None):
        P = self.P if P is None else P
        nominal = None
        if self.commands:
            nominal = self.commands.nominal(self.own.controller.nominal_inputs(P, t),
                                            self.own.task, P, stamp, self.nominal_timeout)
        u, status, reason, _ = self.own.step(P, t, nominal)
        if self.vid in self.commands.stale and status == 'optimal':
            status = 'no command'
            reason = (f'no nominal command within {self.nominal_timeout:g} s: commanded '
                      'zero (stopping)')
        self.last_u, self.commanded_stamp = u, stamp
        if self.debug:
            self.get_logger().debug(f't {t:.3f} s: {status}, u = {np.round(u, 4).tolist()}, '
                                    f'{int(self.need.sum())} of {len(self.partners)} '
                                    'partners needed')
        self._send(u, stamp)
        if status != 'optimal':
            self.get_logger().warning(f'{status}: {reason}', throttle_duration_sec=2.0)
        if self.goal is not None and self._own_xy is not None:
            at = math.hypot(P[self._own_xy[0]] - self.goal[0],
                            P[self._own_xy[1]] - self.goal[1]) <= self.goal_tolerance
            if at and self.reached_at is None:
                self.goals.arrived(self.vid)
            self.reached_at = (self.reached_at if self.reached_at is not None else t) \
                if at else None
        handler = self.own.controller.deadlock
        mine = [d for d in handler.log() if d.end is None and self.vid in d.vehicles]
        self.deadlock = f'{mine[0].start:.2f}' if mine else ''
        self.deadlock_rows = ' '.join(mine[0].rows[:6]) if mine else ''
        self._report(status, reason, stamp, t)

    def _report(self, status, reason, stamp, t=None):
        if status not in ('waiting', 'inactive'):
            self.counts[status] = self.counts.get(status, 0) + 1
        changed = status != self.status
        # (partners stopped first at the end of a run: no log once this context is down)
        if changed and status == STALE and self.context.ok():
            self.get_logger().warning(f'{status}: {reason}')
        self.status, self.reason = status, reason
        now = time.monotonic()
        if not changed and now - self.last_diag < self.diag_period:
            return
        self.last_diag = now
        level = DiagnosticStatus.STALE if status == STALE else LEVELS[status]
        values = {'status': status, 'rejected_messages': self.rejected,
                  'heard': len(self._subs), 'needed': int(self.need.sum()),
                  'partners': len(self.partners),
                  'goal': '' if self.goal is None else 'yes',
                  'goal_reached_at': '' if self.reached_at is None else f'{self.reached_at:.3f}',
                  'deadlock_start': self.deadlock, 'deadlock_rows': self.deadlock_rows,
                  **{f'count_{k.replace(" ", "_")}': n for k, n in self.counts.items()}}
        self.pub_diag.publish(status_array(stamp, self.status_name(self.vid, 'controller'),
                                           self.scoped(self.vid), level, reason or status,
                                           values))


def main(args=None):
    return run_node(DistributedNode, 'distributed_node', args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
