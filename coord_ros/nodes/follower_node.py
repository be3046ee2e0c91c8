"""``follower_node``: the decentralized feasibility controller of one follower (Theorem 3).

Subscribes to its leader's ``state`` and its own, solves the follower's mixed (in)equalities
with the core (:func:`coord_ros.core.leader_follower.make_follower_step`) on every new leader
state (or every timer period, ``trigger: timer``), commands its vehicle (``cmd_vel`` for
unicycle-type models, ``cmd_inputs`` otherwise) and reports on ``/diagnostics``: feasible (OK),
infeasible with the conflicting rows (WARN, relaxed), equalities unsatisfiable / singular
(ERROR, degraded), leader stale (STALE: no leader state for ``leader_timeout``; the follower
then commands the safe inputs ``clip(0, lb, ub)``).

Free-running, it computes with both states predicted to its control time from their stamps
and velocities (:func:`coord_ros.core.prediction.predict`, at most ``predict_horizon``
ahead): a late message costs a prediction error instead of the whole delay; when no new
leader state came for 1.5 periods, it computes on the timer with the prediction, and stops
only after ``leader_timeout``.

A tree's pair rows off its edges (``separation between: all``: siblings, other subtrees) name
*partners*: the follower hears each one's ``state`` too (lock-step: ``lockstep/next_state``
for a split row's partner, whose position alone it needs; ``state``, with the velocity, for a
partner that cannot give way). A needed partner silent for ``leader_timeout`` makes it
``partner stale``: it holds its safe inputs and names the partner (its own half of each row
then holds: stopped, it asks nothing of the pair).
"""
import collections
import math
import random
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState

from coord_ros.core.commands import with_commands, with_goal
from coord_ros.core.errors import CoordError
from coord_ros.core.leader_follower import FollowerWatch, make_follower_step, partner_floors
from coord_ros.core.listening import listening
from coord_ros.core.prediction import HORIZON, predict
from coord_ros.core.pruning import speed_bound
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import ControlNode, SENSOR_QOS, STATE_QOS
from coord_ros.nodes.commanded import (CommandInputs, declare_command_parameters,
                                       declare_nominal_source, GoalTopics)
from coord_ros.nodes.diagnostics import LEVELS, status_array
from coord_ros.nodes.entry import run_node
from coord_ros.nodes.params import declare, declare_robot_interface
from coord_ros.paths import load as load_scenario


#: the status of a follower a needed partner of its rows off the tree's edges is silent to
PARTNER_STALE = 'partner stale'


class FollowerNode(ControlNode):
    """One follower's controller: leader state + own state in, command out."""

    def __init__(self, vehicle_id=None, scenario_file=None, **kwargs):
        super().__init__('follower', **kwargs)
        ns_id = self.get_namespace().strip('/').split('/')[-1]
        path = declare(self, 'scenario_file', scenario_file or '',
                       'scenario YAML with this follower, its leader and their constraints',
                       read_only=True)
        self.vid = declare(self, 'vehicle_id', vehicle_id or ns_id,
                           'the follower this node controls (default: the namespace)',
                           read_only=True)
        self.declare_control(' for time-varying constraints')
        self.leader_timeout = declare(self, 'leader_timeout', 0.5, 'free-running: after this '
                                      'long [s] without a leader state the leader is stale: '
                                      'the follower commands its safe inputs', low=1e-3)
        self.horizon = declare(self, 'predict_horizon', HORIZON, "free-running: the leader's "
                               '(and own) state is predicted to the control time from its '
                               'stamp and velocity, at most this far ahead [s] (0: off); a '
                               'late leader is tracked on the prediction until leader_timeout',
                               low=0.0, high=10.0)
        self.trigger = declare(self, 'trigger', 'leader', 'free-running: compute on each new '
                               'leader state (leader: lowest latency) or on the timer (timer)',
                               read_only=True)
        if self.trigger not in ('leader', 'timer'):
            raise CoordError(f"parameter trigger must be 'leader' or 'timer', got "
                             f'{self.trigger!r}')
        # fault injection on the leader link (free-running): drop, delay, jitter
        self.fault_drop = declare(self, 'fault_drop', 0.0, 'fault injection: fraction of '
                                  'leader states dropped', low=0.0, high=1.0, read_only=True)
        self.fault_delay = declare(self, 'fault_delay', 0.0, 'fault injection: delay added to '
                                   'leader states [s] (released at control ticks)', low=0.0,
                                   read_only=True)
        self.fault_jitter = declare(self, 'fault_jitter', 0.0, 'fault injection: extra uniform '
                                    'random delay up to this [s]', low=0.0, read_only=True)
        self._rng = random.Random(declare(self, 'fault_seed', 0, 'fault injection seed',
                                          read_only=True))
        self.state_source, self.cmd_vel_stamped = declare_robot_interface(
            self, "its leader's /<leader>/odom")
        self.radius = declare(self, 'listen_radius', 0.0, 'need the partners of the rows off '
                              "the tree's edges only while they can be within this distance "
                              "[m] (0: every partner, exactly coord sim's run; otherwise at "
                              "least those rows' reach radius)", low=0.0, read_only=True)
        self._delayed = collections.deque()
        self.dropped = 0
        self.scenario_file = path
        self.nominal_timeout, self.nominal_stamped = declare_command_parameters(self)
        self.nominal_source = declare_nominal_source(self)
        self.apply_live({
            'leader_timeout': lambda v: setattr(self, 'leader_timeout', float(v)),
            'predict_horizon': lambda v: setattr(self, 'horizon', float(v)),
            'nominal_timeout': lambda v: setattr(self, 'nominal_timeout', float(v)),
        })
        self.maybe_autostart()

    # lifecycle -----------------------------------------------------------------------------
    def setup(self):
        """Configure: the scenario, this follower's step (Theorem 3), the endpoints."""
        path = self.scenario_file
        if not path:
            raise CoordError('parameter scenario_file is required')
        scenario = load_scenario(path)
        self.dt = self.dt or scenario.dt
        task = scenario.task
        if self.vid not in task.by_id:
            raise CoordError(f'vehicle {self.vid!r} is not in {path} '
                             f'(vehicles: {", ".join(task.ids)})')
        if self.nominal_source:
            task = with_commands(task, self.vid)
        vehicle = task.by_id[self.vid]
        if vehicle.leader is None:
            raise CoordError(f'{self.vid} has no leader in {path}: a root needs no follower '
                             'node (its vehicle_node follows its reference)')
        self.task, self.vehicle = task, vehicle
        self.leader = vehicle.leader
        self.model, self.leader_model = vehicle.model, task.by_id[self.leader].model
        odometry = self.state_source == 'odometry'
        if odometry:
            if self.lockstep:
                raise CoordError('state_source odometry runs free (a robot does not step on '
                                 '/clock): lockstep needs the vehicles of coord_ros')
            cv.check_odometry_model(self.model, self.vid)
            cv.check_odometry_model(self.leader_model, self.leader)
        self._read = cv.read_odometry if odometry else cv.read_state
        self.step = make_follower_step(task, self.vid, scenario.options, scenario.gains)
        self._options, self._gains = scenario.options, scenario.gains
        self.goal_tolerance, self.reached_at = scenario.goal_tolerance, None
        self.goal = (tuple(float(g) for g in vehicle.nominal['goal'])
                     if 'goal' in dict(vehicle.nominal) else None)
        #: the partners of its rows off the tree's edges, and those whose motion it needs
        self.partners, self.whole = self.step.partners, self.step.whole
        self.heard = {}                # partner -> {stamp: (p, pdot)} (the last few)
        self.heard_at = {}             # partner -> monotonic time of its last state
        #: deadlock detection for this follower (the core's, on its own rows)
        self.watch = FollowerWatch(task, self.step, scenario.options)
        # listening: whom it needs (coord_ros.core.listening), from where each partner was
        # last heard and how fast it can move
        self.need = dict.fromkeys(self.partners, True)
        if self.partners:
            floor = partner_floors(task, scenario.options)[self.vid]
            if 0.0 < self.radius < floor:
                raise CoordError(f'listen_radius {self.radius:g} m is below the reach of '
                                 f"{self.vid}'s pair rows, {floor:.3g} m: a partner unheard "
                                 'there could bind its QP')
            self._xy_of = {v: ((task.by_id[v].model.index('x'), task.by_id[v].model.index('y'))
                               if task.by_id[v].model.has_states('x', 'y') else None)
                           for v in self.partners}
            self._speeds = np.array([speed_bound(task.by_id[v]) for v in self.partners])
            self._own_speed = speed_bound(vehicle)
        self.deadlock = self.deadlock_rows = self._reported_deadlock = ''
        self.safe_u = np.clip(np.zeros(self.model.n_inputs), vehicle.input_lower,
                              vehicle.input_upper)
        self.t0_ns = None
        self.own = None                # (p, pdot, stamp)
        self.lead = None               # (p, pdot, stamp, receive time)
        self.commanded_stamp = None
        self.last_u = None
        self.predicted = 0             # steps computed on the timer for a late leader
        self.lead_age = 0.0            # age of the leader state at the last control [s]
        self.counts = {s: 0 for s in LEVELS}
        self.rejected = 0
        self.status, self.reason = 'waiting', 'no leader state yet'
        self.last_diag = -1e18
        faults = self.fault_drop > 0 or self.fault_delay > 0 or self.fault_jitter > 0
        kind, lead, own = ((Odometry, self.peer(self.leader, 'odom'), 'odom') if odometry else
                           (JointState, self.peer(self.leader, 'state'),
                            'lockstep/next_state' if self.lockstep else 'state'))
        # a robot's odometry comes with the sensor-data convention (best effort) as often as
        # reliable: a best-effort reader matches both
        qos = SENSOR_QOS if odometry else STATE_QOS
        self.create_subscription(kind, lead, self.on_leader_link if faults and not self.lockstep
                                 else self.on_leader, qos)
        self.create_subscription(kind, own, self.on_own, qos)
        for pid in self.partners:
            topic = (self.peer(pid, 'odom') if odometry else self.peer(
                pid, 'lockstep/next_state' if self.lockstep and pid not in self.whole
                else 'state'))
            self.create_subscription(kind, topic, lambda msg, v=pid: self.on_partner(v, msg),
                                     qos)
        # the conventional command where one exists (cmd_vel), the generic one otherwise;
        # stamped in the body frame (REP 105)
        self.cmd_frame = self.body_frame(self.vid)
        self.pub_twist = (self.create_publisher(
            TwistStamped if self.cmd_vel_stamped else Twist, 'cmd_vel', STATE_QOS)
            if cv.has_twist_command(self.model) else None)
        self.pub_inputs = (None if self.pub_twist is not None else
                           self.create_publisher(JointState, 'cmd_inputs', STATE_QOS))
        # its planner's commands (nominal: topic): its nominal instead of the pursuit
        self.commands = CommandInputs(self, task, self.vid, self.nominal_stamped,
                                      self.lockstep, self._command_came, only=(self.vid,))
        # a goal set during the run on its goal_pose: the go-to-point law instead
        self.goal_topics = GoalTopics(self, (self.vid,), self._set_goal, (self.vid,),
                                      self.vid)
        self.pub_diag = self.diagnostics_publisher()

    def start(self):
        """Activate: compute and command (free-running: the timer watches the leader)."""
        self.t0_ns = None
        self.lead = None               # what arrived while inactive is old
        self.heard, self.heard_at = {}, {}
        self.watch.handler.reset()
        self.deadlock = self.deadlock_rows = self._reported_deadlock = ''
        if not self.lockstep:
            self.timer = self.rate_timer(None, self.rate, self.on_timer)

    def hold(self):
        """Deactivate: stop computing, command the safe inputs once (the vehicle holds them
        until its own cmd_timeout)."""
        self.timer = self.stop_timer(self.timer)
        self.send_safe(self.get_clock().now().nanoseconds)
        self._report('inactive', 'deactivated: commanding the safe inputs',
                     self.get_clock().now().nanoseconds)

    # inputs ------------------------------------------------------------------------------
    def on_leader_link(self, msg):
        """The leader's state as it arrives, through the injected faults (if any)."""
        if self.fault_drop > 0.0 and self._rng.random() < self.fault_drop:
            self.dropped += 1
            return
        delay = self.fault_delay + (self._rng.uniform(0.0, self.fault_jitter)
                                    if self.fault_jitter > 0.0 else 0.0)
        if delay <= 0.0:
            return self.on_leader(msg)
        self._delayed.append((time.monotonic() + delay, msg))

    def _release_delayed(self):
        now = time.monotonic()
        due = sorted((item for item in self._delayed if item[0] <= now), key=lambda i: i[0])
        if due:
            self._delayed = collections.deque(i for i in self._delayed if i[0] > now)
            for _, msg in due:
                self.on_leader(msg)

    def on_leader(self, msg):
        try:
            p, pdot, stamp = self._read(msg, self.leader_model)
        except cv.MessageRejected as exc:
            return self.reject('leader state', exc)
        if pdot is None:
            return self.reject('leader state', 'state without velocity')
        if self.lead is not None and stamp <= self.lead[2]:
            if self.lockstep:          # a repeated tick
                return self._lockstep_try() if stamp == self.lead[2] else None
            return self.reject('leader state', f'out-of-order stamp {stamp} <= {self.lead[2]}')
        self.lead = (p, pdot, stamp, time.monotonic())
        if not self.active:
            return
        if self.lockstep:
            self._lockstep_try()
        elif self.trigger == 'leader' and self.own is not None:
            self._free_running_control()

    def on_own(self, msg):
        try:
            p, pdot, stamp = self._read(msg, self.model)
        except cv.MessageRejected as exc:
            return self.reject('own state', exc)
        if self.own is not None and stamp <= self.own[2]:
            if self.lockstep:
                return None
            return self.reject('own state', f'out-of-order stamp {stamp} <= {self.own[2]}')
        self.own = (p, pdot, stamp)
        if self.lockstep and self.active:
            self._lockstep_try()

    #: how many of a partner's latest states are kept (lock-step: a partner a tick ahead)
    KEEP = 4

    def on_partner(self, vid, msg):
        model = self.task.by_id[vid].model
        try:
            p, pdot, stamp = self._read(msg, model)
        except cv.MessageRejected as exc:
            return self.reject(f'state of {vid}', exc)
        if vid in self.whole and pdot is None:
            return self.reject(f'state of {vid}', 'state without velocity')
        states = self.heard.setdefault(vid, {})
        if states and not self.lockstep and stamp <= max(states):
            return self.reject(f'state of {vid}', f'out-of-order stamp {stamp}')
        states[stamp] = (p, pdot)
        while len(states) > self.KEEP:
            del states[min(states)]
        self.heard_at[vid] = time.monotonic()
        if self.lockstep and self.active:
            self._lockstep_try()

    def _listen(self, stamp):
        """Which partners it needs at ``stamp`` (:func:`coord_ros.core.listening.listening`:
        those that can be within ``listen_radius`` now; every one with radius 0, and one
        never heard or without a position or speed bound)."""
        if self.radius <= 0.0 or self.own is None or not self.model.has_states('x', 'y'):
            return
        own = self.own[0]
        own_xy = (own[self.model.index('x')], own[self.model.index('y')])
        last, age, known = [], [], []
        for vid in self.partners:
            heard, xy = self.heard.get(vid), self._xy_of[vid]
            if not heard or xy is None:
                last.append((np.nan, np.nan))
                age.append(np.inf)
                known.append(False)
                continue
            at = max(heard)
            last.append((heard[at][0][xy[0]], heard[at][0][xy[1]]))
            age.append(max((stamp - at) * 1e-9, 0.0))
            known.append(True)
        need, _ = listening(np.array(own_xy), self._own_speed, np.array(last, dtype=float),
                            np.array(age), self._speeds, self.radius, 0.0, 0.0,
                            np.ones(len(self.partners), dtype=bool))
        self.need = {v: bool(n) or not k for v, n, k in zip(self.partners, need, known)}

    def _partner_states(self, stamp):
        """``({id: p}, {id: p'})`` of every partner at ``stamp`` (lock-step: exactly that
        tick for a needed partner, or None while one is missing; free-running, and a partner
        not needed: its newest, predicted to ``stamp``)."""
        states, velocities = {}, {}
        for vid in self.partners:
            heard = self.heard.get(vid)
            if not heard:
                return None
            if self.lockstep and self.need[vid]:
                if stamp not in heard:
                    return None
                p, pdot = heard[stamp]
            elif self.lockstep:           # far: its newest state up to this tick
                older = [s for s in heard if s <= stamp]
                p, pdot = heard[max(older) if older else min(heard)]
            else:
                at = max(heard)
                p, pdot = heard[at]
                if self.horizon > 0.0 and pdot is not None:
                    p, pdot = predict(self.task.by_id[vid].model, p, pdot,
                                      (stamp - at) * 1e-9, self.horizon)
            states[vid] = p
            if vid in self.whole:
                velocities[vid] = pdot
        return states, velocities

    def _silent_partners(self):
        """The needed partners not heard yet (age None) or not for ``leader_timeout``."""
        now = time.monotonic()
        return [(v, now - self.heard_at[v] if v in self.heard_at else None)
                for v in self.partners if self.need[v] and (
                    v not in self.heard_at or now - self.heard_at[v] > self.leader_timeout)]

    # control -----------------------------------------------------------------------------
    def _lockstep_try(self):
        if self.own is None or self.lead is None:
            return
        stamp = self.own[2]
        if self.lead[2] != stamp:
            return
        if self.partners and self.commanded_stamp != stamp:
            self._listen(stamp)
            if self._partner_states(stamp) is None:
                return                 # a needed partner's state of this tick is not here yet
        if self.commanded_stamp == stamp:
            self._send(self.last_u, stamp)      # a repeated tick: repeat the command
            return
        if not self.commands.ready(stamp):
            return                     # its planner's command of this tick is not here yet
        self._control(stamp, round(stamp / (self.dt * 1e9)) * self.dt)

    def _set_goal(self, vid, goal):
        """Drive this follower to ``goal`` (the go-to-point law, its rows with its leader
        kept) instead of its nominal; CoordError if no motion can reach it."""
        self.task = with_goal(self.task, vid, goal, self.goal_tolerance)
        self.vehicle = self.task.by_id[vid]
        self.step = make_follower_step(self.task, vid, self._options, self._gains)
        self.watch.step = self.step
        self.goal, self.reached_at = (float(goal[0]), float(goal[1])), None

    def on_timer(self):
        """Free-running: release delayed messages, watch the leader's age, and (with
        ``trigger: timer``) compute."""
        if self._delayed:
            self._release_delayed()
        if self.own is None or self.lead is None:
            return self._report('waiting', 'no state yet' if self.own is None
                                else 'no leader state yet', self.get_clock().now().nanoseconds)
        age = time.monotonic() - self.lead[3]
        if age > self.leader_timeout:
            now = self.get_clock().now().nanoseconds
            self.last_u = self.safe_u
            self._send(self.safe_u, now)
            return self._report('leader stale', f'no state from {self.leader} for {age:.2f} s;'
                                ' holding the safe inputs', now)
        if self._hold_for_partners():
            return
        if self.trigger == 'timer':
            self._free_running_control(partners_checked=True)
        elif age > 1.5 / self.rate:
            # the leader is late: track its prediction on every tick until leader_timeout
            self.predicted += 1
            self._free_running_control(partners_checked=True)

    def _hold_for_partners(self):
        """Free-running: hold the safe inputs (and say why) while a partner it needs has
        not been heard yet or not for ``leader_timeout``; True when holding."""
        if not self.partners:
            return False
        self._listen(self.get_clock().now().nanoseconds)
        silent = self._silent_partners()
        if not silent:
            return False
        now = self.get_clock().now().nanoseconds
        self.last_u = self.safe_u
        self._send(self.safe_u, now)
        unheard = [v for v, a in silent if a is None]
        if unheard:
            self._report('waiting', f'no state from {", ".join(unheard[:4])} yet; holding '
                         'the safe inputs', now)
        else:
            self._report(PARTNER_STALE, ', '.join(f'{v} silent for {a:.2f} s'
                                                  for v, a in silent[:4]) +
                         '; holding the safe inputs', now)
        return True

    def _free_running_control(self, partners_checked=False):
        """Compute now (free-running); ``partners_checked``: the caller has just found every
        needed partner heard (:meth:`_hold_for_partners`), so it is not looked at twice."""
        if not partners_checked and self._hold_for_partners():
            return
        now = self.get_clock().now().nanoseconds
        if self.t0_ns is None:
            self.t0_ns = int(self.time_origin * 1e9) if self.time_origin > 0 else now
        self._control(now, (now - self.t0_ns) * 1e-9)

    def _control(self, stamp, t):
        own, (lead, lead_v) = self.own[0], self.lead[:2]
        if not self.lockstep and self.horizon > 0.0:
            # both states at the control time (Theorem 3 needs the leader's state and
            # motion now); stamps are ROS time on one clock (synchronise robots' clocks)
            self.lead_age = (stamp - self.lead[2]) * 1e-9
            lead, lead_v = predict(self.leader_model, lead, lead_v, self.lead_age,
                                   self.horizon)
            if self.own[1] is not None:
                own = predict(self.model, own, self.own[1], (stamp - self.own[2]) * 1e-9,
                              self.horizon)[0]
        states, partner_v = {self.vid: own, self.leader: lead}, None
        if self.partners:
            heard = self._partner_states(stamp)
            states.update(heard[0])
            partner_v = heard[1]
        commanded = self.commands.inputs_of(self.vehicle, own, stamp, self.nominal_timeout) \
            if self.commands else None
        motion = self.step(states, lead_v, t, commanded, partner_v)
        self.last_u, self.commanded_stamp = motion.inputs, stamp
        held = self.watch.observe(t, states, motion, lead_v, partner_v)
        if held and not self.deadlock:
            self.get_logger().warning(f'held by a deadlock since t = '
                                      f'{min(d.start for d in held):.2f} s against '
                                      f'{", ".join(sorted({r for d in held for r in d.rows}))}')
        self.deadlock = f'{min(d.start for d in held):.2f}' if held else ''
        self.deadlock_rows = ' '.join(sorted({r for d in held for r in d.rows})[:6])
        if self.debug:
            self.get_logger().debug(
                f't {t:.3f} s: {motion.status}, u = {np.round(motion.inputs, 4).tolist()}, '
                f'leader age {self.lead_age * 1e3:.1f} ms, imposed {",".join(motion.imposed)}')
        self._send(motion.inputs, stamp)
        reason = motion.reason
        if motion.slack:
            slack = ', '.join(f'{k}={v:.3g}' for k, v in motion.slack.items())
            reason += f' (slack: {slack})'
        if self.goal is not None:
            at = math.dist((own[self.model.index('x')], own[self.model.index('y')]),
                           self.goal) <= self.goal_tolerance
            if at and self.reached_at is None:
                self.goal_topics.arrived(self.vid)
            self.reached_at = (self.reached_at if self.reached_at is not None else t) \
                if at else None
        status = motion.status
        if status == 'optimal' and self.vid in self.commands.stale:
            status = 'no command'
            reason = (f'no nominal command within {self.nominal_timeout:g} s: commanded '
                      'zero (stopping)')
        if status != 'optimal':
            self.get_logger().warning(f'{status}: {reason}', throttle_duration_sec=2.0)
        self._report(status, reason, stamp, motion)

    def send_safe(self, stamp):
        self._send(self.safe_u, stamp)

    def _send(self, u, stamp):
        if self.pub_twist is not None:
            self.pub_twist.publish(cv.twist_message(self.model, u, stamp, self.cmd_frame,
                                                    self.cmd_vel_stamped))
        else:
            self.pub_inputs.publish(cv.inputs_message(self.model, u, stamp))

    def _report(self, status, reason, stamp, motion=None):
        counted = status not in ('waiting', 'inactive')
        self.counts[status] = self.counts.get(status, 0) + counted
        changed = status != self.status
        if changed and status in ('leader stale', PARTNER_STALE):
            self.get_logger().warning(f'{status}: {reason}')
        elif changed and self.status == 'leader stale':
            self.get_logger().info(f'leader {self.leader} heard again: {status}')
        self.status, self.reason = status, reason
        now = time.monotonic()
        if self.deadlock != self._reported_deadlock:    # a deadlock began or ended: say so
            changed, self._reported_deadlock = True, self.deadlock
        if not changed and now - self.last_diag < self.diag_period:
            return
        self.last_diag = now
        values = {'status': status, 'leader': self.leader, 'rejected_messages': self.rejected,
                  'dropped_messages': self.dropped, 'predicted_steps': self.predicted,
                  'leader_age_ms': f'{self.lead_age * 1e3:.2f}',
                  'deadlock_start': self.deadlock, 'deadlock_rows': self.deadlock_rows,
                  'partners': len(self.partners),
                  'needed': sum(1 for v in self.partners if self.need[v]),
                  'goal': '' if self.goal is None else 'yes',
                  'goal_reached_at': '' if self.reached_at is None else f'{self.reached_at:.3f}'}
        values.update({f'count_{k.replace(" ", "_")}': v for k, v in self.counts.items()})
        if motion is not None:
            values.update(solve_time_us=f'{motion.solve_time * 1e6:.1f}',
                          imposed=','.join(motion.imposed), solver=motion.solver)
        level = LEVELS[status]
        if self.deadlock and level == DiagnosticStatus.OK:    # every row kept, going nowhere
            level = DiagnosticStatus.WARN
            reason = (f'held by a deadlock since t = {self.deadlock} s against '
                      f'{self.deadlock_rows}')
        self.pub_diag.publish(status_array(stamp, self.status_name(self.vid, 'follower'),
                                           self.scoped(self.vid), level, reason, values))


def main(args=None):
    return run_node(FollowerNode, 'follower_node', args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
