"""The supervisor of a ``coord bringup`` run (``/coord/supervisor``): lock-step clock, bag
recorder, summary collector. See :mod:`coord_ros.bringup`."""
import collections
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from coord_ros.core.commands import commanded, stale
from coord_ros.core.constraints import EQUALITY
from coord_ros.core.obstacles import obstacles_of
from coord_ros.core.task import LEADER_FOLLOWER
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import CoordNode, STATE_QOS
from coord_ros.nodes.diagnostics import status_array

#: a stalled lock-step tick is re-sent after 20 typical step times, within these bounds [s]
HEARTBEAT = 0.25
HEARTBEAT_MIN = 0.02
#: tick 0 is re-sent after 0.05 s: until discovery has matched every reader, the first messages
#: on a link can be lost (volatile durability); later ticks only stall if a message is lost
HEARTBEAT_FIRST = 0.05
#: each re-send of the same tick waits twice as long as the one before, up to this [s]. A
#: re-send makes every vehicle answer again (its state, its controller's command): on a machine
#: where one round of answers takes longer than the wait (twenty robot processes on one core
#: take 0.3-0.5 s), re-sending at a fixed rate queues rounds faster than they drain, and the
#: run stalls for good (measured: 265 re-sends for 11 steps in 70 s, then a node's heartbeat
#: starved for 30 s behind them)
HEARTBEAT_MAX = 2.0


#: a node of the run not heard from for this long is reported as gone [s]: every active node
#: reports its lifecycle state on /diagnostics once a second (its heartbeat), followers, the
#: coordinator and the monitor their statuses too (``diagnostics_period``), vehicles their
#: states through the monitor's ``state_age/<id>``
SILENCE = 3.0
#: lock-step: a node not heard from for this long is gone [s]. A lock-step run waits for a
#: slow node however long it takes (the clock advances only when every state of a step is
#: in), and a loaded machine can starve a process for seconds: only a node whose heartbeat
#: has stopped this long is taken for dead. A process that ``coord bringup`` started and that
#: ended is reported at once.
LOCKSTEP_SILENCE = 30.0
#: the status names of a run's own nodes (``coord_ros[/<ns>]/<this>/...``) beside its vehicles'
#: (``coord_ros[/<ns>]/<id>/...``)
RUN_STATUSES = ('vehicle', 'lifecycle', 'monitor', 'coordinator', 'supervisor')
#: lock-step: a clock that has not advanced for this long is reported, each time, as a run
#: waiting for slow nodes [s] (a warning, not a failure, while every node is heard)
STALL = 10.0


def coord_topics(task, lockstep, namespace=''):
    """Every topic a run (under ``namespace``) publishes, with its message class (what
    ``--record`` writes)."""
    ns = namespace
    topics = {}
    if lockstep:
        topics[f'{ns}/clock'] = Clock
    for v in task.vehicles:
        topics[f'{ns}/{v.id}/state'] = JointState
        topics[f'{ns}/{v.id}/odom'] = Odometry
        topics[f'{ns}/{v.id}/cmd_inputs'] = JointState
        if cv.has_twist_command(v.model):
            topics[f'{ns}/{v.id}/cmd_vel'] = TwistStamped
        if commanded(v):                # what its planner asked for (coord sim --commands)
            topics[f'{ns}/{v.id}/nominal_cmd_vel'] = TwistStamped
    topics[f'{ns}/coord/constraints'] = JointState
    topics[f'{ns}/coord/markers'] = MarkerArray
    if obstacles_of(task):
        topics[f'{ns}/coord/obstacles'] = MarkerArray
    topics['/diagnostics'] = DiagnosticArray
    return topics


def resend_wait(first, sent, typical):
    """Seconds without progress after which a lock-step tick is re-sent, after ``sent``
    re-sends of it: 20 ``typical`` step times (within ``HEARTBEAT_MIN`` and ``HEARTBEAT``;
    ``HEARTBEAT`` while none is known, ``HEARTBEAT_FIRST`` for the ``first`` tick) and never
    fewer than three, doubled for each re-send, up to ``HEARTBEAT_MAX`` (or three typical
    steps, if longer)."""
    typical = typical or 0.0
    if first:
        wait = HEARTBEAT_FIRST
    elif not typical:
        wait = HEARTBEAT
    else:
        wait = max(3.0 * typical, min(HEARTBEAT, max(HEARTBEAT_MIN, 20.0 * typical)))
    return min(max(HEARTBEAT_MAX, 3.0 * typical), wait * 2.0 ** min(sent, 32))


class Supervisor(CoordNode):
    def __init__(self, scenario, lockstep, record, duration, namespace='', context=None,
                 commands=None, command_timeout=0.5):
        """``commands``: a :class:`~coord_ros.core.commands.CommandLog` played in lock-step,
        one ``nominal_cmd_vel`` per tick and commanded vehicle, stamped with the tick: its
        latest command at the tick, zero once older than ``command_timeout`` [s] (what
        ``coord sim --commands`` replays)."""
        super().__init__('supervisor', namespace=f'{namespace}/coord', context=context)
        self.ns = self.run_namespace    # the run's namespace ('' or '/fleetA')
        self._status_prefix = self.status_name('')     # its statuses' names start so
        self._lifecycle_prefix = self.status_name('lifecycle', '')
        self._monitor_status = self.status_name('monitor')
        self._progress_status = self.status_name('coordinator', 'progress')
        self.task = scenario.task
        self.dt = scenario.dt
        self.lockstep = lockstep
        self.duration = float(duration)
        # duration 0: run until stopped (the launch file's default)
        self.n_steps = (int(round(self.duration / self.dt)) if self.duration > 0
                        else sys.maxsize)
        self.k = 0
        self._advanced = time.monotonic()   # lock-step: when the clock last advanced
        self._watched = {}
        self._looked = 0.0                 # when gone() last looked
        self.steps = 0
        self.started = None
        self.stopped = False
        self.repeats = 0               # lock-step ticks after 0 re-sent (see heartbeat())
        self.first_done = None         # lock-step: when every node had answered tick 0
        self.lock = threading.Lock()
        self.last_clock = 0.0
        self.offset = 0                # ns added to the current tick's time (see _publish_clock)
        self.step_time = None          # lock-step: running mean of a step's wall time [s]
        self.evaluated = -1            # stamp of the newest /coord/constraints
        self.rows = [n for c in self.task.constraints for n in c.row_names]
        self.row_eq = np.array([c.kind == EQUALITY for c in self.task.constraints
                                for _ in c.row_names])
        #: per row, its largest violation the monitor reported; NaN until it reports one
        self._worst = np.full(len(self.rows), np.nan)
        self._largest = np.full(len(self.rows), np.nan)
        self.monitor_messages = 0
        self._monitor_at_start = 0
        self._statuses_at_start = {}
        self._statuses = {}
        self._latest = {}               # vid -> the status its newest diagnostics reported
        #: the coordinator's newest progress report (goals reached, deadlocks), as text
        self.progress = {}
        self._own_reports = {}          # vid -> its own controller's newest values (distributed)
        self._per_step = {}             # vid -> {status: steps}, since start
        # the vehicles a controller node commands: followers, or every member of an
        # undirected task (its coordinator)
        self._followers = [v.id for v in self.task.vehicles
                           if v.leader is not None or self.task.graph != LEADER_FOLLOWER]
        self._tallied = 0
        #: (when, steps) at the recent tallies: the steps since a gone node was last heard
        self._tally_times = collections.deque(maxlen=4096)
        self._lifecycle_clients = {}
        #: the nodes whose lifecycle services have been seen (a robot that never came on
        #: the graph is not asked to stop at the end)
        self.seen = set()
        self.commands, self.command_timeout = commands, float(command_timeout)
        self._command_pubs = {}
        if commands is not None:
            from geometry_msgs.msg import TwistStamped
            self._command_pubs = {v.id: self.create_publisher(
                TwistStamped, self.peer(v.id, 'nominal_cmd_vel'), STATE_QOS)
                for v in self.task.vehicles if commanded(v)}
        self._links = {}                # fqn -> {topic: matched readers}, while inactive
        self.lifecycle_states = {}      # fqn -> 'active' / 'inactive', as each last reported
        # a step is complete when the monitor has evaluated every vehicle's committed state
        # of it: one message a step instead of one per vehicle
        self.create_subscription(JointState, f'{self.ns}/coord/constraints', self.on_constraints,
                                 STATE_QOS)
        # deep: every node's heartbeat and status changes arrive in bursts (activation, a
        # crowd switching status together) while this process also runs the monitor; a report
        # dropped from a full queue would be a node taken for gone
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 1000)
        # why a node refused configure, as it logs it (/rosout): on another host its own log
        # is out of reach, and its service's answer does not carry the reason
        from rcl_interfaces.msg import Log
        self._errors = {}               # logger name ('uni1.vehicle') -> its newest refusal
        self.create_subscription(Log, '/rosout', self.on_rosout, 100)
        self.pub_clock = (self.create_publisher(Clock, f'{self.ns}/clock', STATE_QOS)
                          if lockstep else None)
        self.recorder = None
        if record:
            from coord_ros.nodes.recorder import BagRecorder
            self.recorder = BagRecorder(self, record, coord_topics(self.task, lockstep, self.ns),
                                        STATE_QOS, self._stamp_now,
                                        filters={'/diagnostics': self.own_statuses})

    def owns_status(self, name):
        """Whether ``/diagnostics`` status ``name`` belongs to this run: a coord_ros status of
        its namespace about one of its vehicles or its own nodes (two runs in one domain share
        ``/diagnostics``); statuses of other publishers than coord_ros (a robot's driver)
        belong to no run and are kept."""
        if not name.startswith('coord_ros'):
            return True
        if not name.startswith(self._status_prefix):
            return False
        first = name[len(self._status_prefix):].split('/', 1)[0]
        return first in self.task.by_id or first in RUN_STATUSES

    def own_statuses(self, msg):
        """``msg`` (a DiagnosticArray) with only this run's statuses (:meth:`owns_status`):
        itself if all are, None if none is."""
        kept = [s for s in msg.status if self.owns_status(s.name)]
        if len(kept) == len(msg.status):
            return msg
        if not kept:
            return None
        return DiagnosticArray(header=msg.header, status=kept)

    def _stamp_now(self):
        if self.lockstep:
            return int(round(self.k * self.dt * 1e9))
        return time.time_ns()

    # lifecycle -----------------------------------------------------------------------------
    def _client(self, srv_type, name):
        key = (srv_type, name)
        if key not in self._lifecycle_clients:
            self._lifecycle_clients[key] = self.create_client(srv_type, name)
        return self._lifecycle_clients[key]

    def services_up(self, specs):
        """Whether every node of ``specs`` offers its lifecycle ``change_state`` service."""
        return not self.services_missing(specs)

    def services_missing(self, specs):
        """The nodes of ``specs`` (their names) that do not offer it yet."""
        from lifecycle_msgs.srv import ChangeState
        missing = []
        for s in specs:
            if self._client(ChangeState, f'{s.fqn}/change_state').service_is_ready():
                self.seen.add(s.fqn)
            else:
                missing.append(s.fqn)
        return missing

    def drop_clients(self):
        """Destroy the lifecycle and parameter clients (needed only to start the graph)."""
        for client in self._lifecycle_clients.values():
            self.destroy_client(client)
        self._lifecycle_clients.clear()

    def _call_all(self, requests, timeout):
        """Send ``[(spec, client, request)]`` at once; ``{fqn: response or None}``."""
        futures = [(s, c.call_async(r)) for s, c, r in requests]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not all(f.done() for _, f in futures):
            time.sleep(0.002)
        return {s.fqn: (f.result() if f.done() else None) for s, f in futures}

    #: the state each lifecycle transition ends in when it succeeds
    GOAL_STATES = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
                   'cleanup': 'unconfigured'}

    def transition(self, specs, label, timeout=30.0):
        """Take every node of ``specs`` through the lifecycle transition ``label``
        (``configure``, ``activate``...), all at once; the names of those that failed.

        A response can be lost on a loaded machine (the node's server finds the reply
        reader not yet matched and logs "failed to send response"), while the transition
        itself ran: a node whose answer did not come is asked its state, and counts as
        done if it is in the transition's goal state."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState
        requests = []
        for spec in specs:
            req = ChangeState.Request(transition=Transition(label=label))
            requests.append((spec, self._client(ChangeState, f'{spec.fqn}/change_state'), req))
        answers = self._call_all(requests, timeout)
        lost = [s for s in specs if answers[s.fqn] is None]
        if lost and label in self.GOAL_STATES:
            states = self.states(lost, timeout)
            for spec in lost:
                if states.get(spec.fqn) == self.GOAL_STATES[label]:
                    answers[spec.fqn] = ChangeState.Response(success=True)
        return [fqn for fqn, resp in answers.items() if resp is None or not resp.success]

    def on_rosout(self, msg):
        from rcl_interfaces.msg import Log
        if msg.level >= Log.ERROR and msg.msg.startswith('configure failed: '):
            self._errors[msg.name] = msg.msg

    def refusals(self, fqns, wait=1.0):
        """``{fqn: why}``: each node's newest ``configure failed: ...`` logged on
        ``/rosout`` (its log travels apart from its service's answer: up to ``wait`` seconds
        for every one)."""
        names = {fqn: fqn.strip('/').replace('/', '.') for fqn in fqns}
        deadline = time.monotonic() + wait
        while (time.monotonic() < deadline
               and not all(n in self._errors for n in names.values())):
            time.sleep(0.01)
        return {fqn: self._errors[n] for fqn, n in names.items() if n in self._errors}

    def states(self, specs, timeout=10.0, attempt=2.0):
        """``{fqn: lifecycle state label}`` of the nodes of ``specs`` that answered
        ``get_state`` within ``timeout``; a node whose answer is lost is asked again every
        ``attempt`` seconds."""
        from lifecycle_msgs.srv import GetState
        deadline, found = time.monotonic() + timeout, {}
        while True:
            pending = [s for s in specs if s.fqn not in found]
            left = deadline - time.monotonic()
            if not pending or left <= 0:
                return found
            answers = self._call_all(
                [(s, self._client(GetState, f'{s.fqn}/get_state'), GetState.Request())
                 for s in pending], min(attempt, left))
            found.update({fqn: r.current_state.label for fqn, r in answers.items()
                          if r is not None})

    def set_parameter(self, specs, name, value, timeout=10.0, attempt=2.0):
        """Set one parameter on every node of ``specs``; the names of those that refused.
        Setting a value is idempotent, so a node whose answer is lost is asked again every
        ``attempt`` seconds until ``timeout``."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        msg = Parameter(name, value=value).to_parameter_msg()
        deadline, answers = time.monotonic() + timeout, {}
        while True:
            pending = [s for s in specs if answers.get(s.fqn) is None]
            left = deadline - time.monotonic()
            if not pending or left <= 0:
                break
            answers.update(self._call_all(
                [(s, self._client(SetParameters, f'{s.fqn}/set_parameters'),
                  SetParameters.Request(parameters=[msg])) for s in pending],
                min(attempt, left)))
        return [s.fqn for s in specs if answers.get(s.fqn) is None
                or not all(r.successful for r in answers[s.fqn].results)]

    # graph readiness ---------------------------------------------------------------------
    def ready(self, specs):
        names = {f'{ns.rstrip("/")}/{n}' for n, ns in self.get_node_names_and_namespaces()}
        if not all(s.fqn in names for s in specs):
            return False
        coordinator = any(s.kind in ('coordinator', 'distributed') for s in specs)
        hearers = self._hearers(specs)
        for v in self.task.vehicles:
            state = self.peer(v.id, 'state')
            if self.count_publishers(state) < 1:
                return False
            followers = sum(1 for w in self.task.vehicles if w.leader == v.id)
            # commanded by its own follower node, the coordinator or its own controller
            own = coordinator or any(s.kind == 'follower' and s.namespace == f'{self.ns}/{v.id}'
                                     for s in specs)
            expected = followers + 1 + (1 if self.recorder else 0)     # + monitor
            own_topic = self.peer(v.id, 'lockstep/next_state') if self.lockstep else state
            heard = hearers.get(v.id, 0)     # distributed: its partners' controllers
            if own and not self.lockstep:
                expected += 1 + heard
            if self.count_subscribers(state) < expected:
                return False
            if own and self.lockstep and self.count_subscribers(own_topic) < 1 + heard:
                return False
        # played commands: each commanded vehicle's is heard by at least its controller
        if any(self.count_subscribers(self.peer(vid, 'nominal_cmd_vel')) < 1
               for vid in self._command_pubs):
            return False
        # lock-step: every node's clock (use_sim_time) listens to /clock
        if self.lockstep and self.count_subscribers(f'{self.ns}/clock') < len(specs):
            return False
        if self.count_publishers(f'{self.ns}/coord/constraints') < 1:
            return False
        return self.matched(specs)

    def _hearers(self, specs):
        """Distributed: per vehicle, how many other vehicles' controllers subscribe to its
        state at configure (every partner's: :mod:`coord_ros.nodes.distributed_node`)."""
        own = {s.parameters.get('vehicle_id') for s in specs if s.kind == 'distributed'}
        if not own:
            return {}
        if getattr(self, '_hearers_of', None) is None:
            count = {}
            for c in self.task.constraints:
                if len(c.vehicles) == 2:
                    a, b = c.vehicles
                    count[a] = count.get(a, 0) + (b in own)
                    count[b] = count.get(b, 0) + (a in own)
            self._hearers_of = count
        return self._hearers_of

    def matched(self, specs):
        """Whether every configured node's writers have matched every reader of their topics
        that this process sees (from the links each reports while inactive, see
        :meth:`~coord_ros.nodes.base.ManagedNode.links`), and ``/clock`` every node."""
        return not self.unmatched(specs)

    def unmatched(self, specs):
        """What :meth:`matched` still waits for, one phrase each."""
        out = []
        for spec in specs:
            links = self._links.get(spec.fqn)
            if links is None:
                out.append(f'{spec.fqn}: no report while inactive')
                continue
            for topic, count in links.items():
                readers = self.count_subscribers(topic)
                if count < readers:
                    out.append(f'{spec.fqn}: {topic} matched {count} of {readers} readers')
        if self.lockstep and self.pub_clock.get_subscription_count() < len(specs):
            out.append(f'/clock matched {self.pub_clock.get_subscription_count()} of '
                       f'{len(specs)} nodes')
        return out

    # watching the run through the graph ---------------------------------------------------
    def watch(self, specs):
        """From now on, watch every node of ``specs`` whoever started it: a lifecycle
        transition out of *active* (``ros2 lifecycle set ... deactivate``) and a node not heard
        from for :data:`SILENCE` seconds (killed, crashed, its computer gone) are reported by
        :meth:`gone`, with a STALE status on /diagnostics on its behalf."""
        from lifecycle_msgs.msg import TransitionEvent
        now = time.monotonic()
        self._advanced = now            # lock-step: when the clock last advanced
        self._waiting_said = now        # and when a wait for slow nodes was last reported
        self._watched = {s.fqn: s for s in specs}
        self._heard = {s.fqn: now for s in specs}
        self._gone, self._reported = {}, set()
        self._by_status = {}           # diagnostics status name -> fqn of its node
        for spec in specs:
            vid = spec.namespace.rsplit('/', 1)[-1]
            if spec.kind == 'follower':
                self._by_status[self.status_name(vid, 'follower')] = spec.fqn
            elif spec.kind == 'monitor':
                self._by_status[self._monitor_status] = spec.fqn
            elif spec.kind == 'coordinator':
                for v in self.task.vehicles:
                    self._by_status[self.status_name(v.id, 'coordinator')] = spec.fqn
            elif spec.kind == 'distributed':
                self._by_status[self.status_name(vid, 'controller')] = spec.fqn
            elif spec.kind == 'vehicle':
                self._by_status[f'state_age/{vid}'] = spec.fqn
            self.create_subscription(
                TransitionEvent, f'{spec.fqn}/transition_event',
                lambda msg, fqn=spec.fqn: self._on_transition(fqn, msg), 10)
        self._pub_stale = self.create_publisher(DiagnosticArray, '/diagnostics', 10)

    def _on_transition(self, fqn, msg):
        label = msg.goal_state.label
        if self.started is not None and not self.stopped and label != 'active':
            self._gone.setdefault(fqn, f'left the active state during the run ({label})')

    def _heard_from(self, fqn, when):
        if fqn in self._heard:
            self._heard[fqn] = max(self._heard[fqn], when)

    def vanished(self):
        """The nodes found gone so far (names), reported or not."""
        return set(getattr(self, '_gone', {}))

    def gone(self):
        """The nodes of the run newly found gone, as ``problem:`` lines (each once); a STALE
        status for each on /diagnostics. Gone: deactivated, or not heard from (heartbeat,
        statuses) for :data:`SILENCE` seconds, :data:`LOCKSTEP_SILENCE` in lock-step, where a
        clock that waits for slow nodes is only reported (every :data:`STALL` seconds)."""
        if not self._watched or self.started is None or self.stopped:
            return []
        now = time.monotonic()
        if now - self._looked < 0.1:         # ten looks a second are enough (SILENCE 3 s)
            return []
        self._looked = now
        silence = LOCKSTEP_SILENCE if self.lockstep else SILENCE
        if self.lockstep and now - max(self._advanced, self._waiting_said) > STALL:
            self._waiting_said = now
            oldest = max(self._heard.items(), key=lambda item: now - item[1])
            self.get_logger().warning(
                f'lock-step: step {self.k} waiting for {now - self._advanced:.0f} s for slow '
                f'nodes; the longest silent, {oldest[0]}, was heard {now - oldest[1]:.1f} s '
                f'ago (gone after {silence:g} s)')
        for fqn, heard in self._heard.items():
            if now - heard > silence:
                self._gone.setdefault(fqn, f'not heard from for {now - heard:.1f} s '
                                      '(died or vanished)')
        lines = []
        for fqn, why in list(self._gone.items()):
            if fqn in self._reported:
                continue
            self._reported.add(fqn)
            lines.append(f'{fqn} {why}')
            spec = self._watched.get(fqn)
            if spec is not None and spec.kind == 'follower':
                self._count_gone(spec.namespace.rsplit('/', 1)[-1], self._heard[fqn])
            self._pub_stale.publish(status_array(
                self.get_clock().now().nanoseconds,
                self.status_name('supervisor') + fqn[len(self.ns):], fqn.lstrip('/'),
                DiagnosticStatus.STALE, f'{fqn} {why}', {'node': fqn}))
        return lines

    def _count_gone(self, vid, since):
        """The steps of ``vid`` since it was last heard from (``since``) and from now on
        count as ``gone``, not under the status it last reported."""
        self._tally()
        before = next((n for t, n in reversed(self._tally_times) if t <= since),
                      self._tally_times[0][1] if self._tally_times else 0)
        per = self._per_step.setdefault(vid, {})
        key = self._latest.get(vid, 'waiting').replace(' ', '_')
        moved = min(max(self.steps - before, 0), per.get(key, 0))
        if moved:
            per[key] -= moved
            per['gone'] = per.get('gone', 0) + moved
        self._latest[vid] = 'gone'

    # stepping ----------------------------------------------------------------------------
    def start(self):
        self.started = time.monotonic()
        # free-running nodes ran (and reported) before the run: count from here
        self._monitor_at_start = self.monitor_messages
        self._statuses_at_start = {vid: dict(c) for vid, c in self._statuses.items()}
        if self.lockstep:
            self._publish_clock()

    def _publish_clock(self, repeat=False):
        """Tick ``k`` at ``k dt``; a re-sent tick (and tick 0, after the clock's initial 0) one
        nanosecond later than the previous send, so that every node's clock sees it as a
        forward jump (what the vehicles step on) and sim time never runs backwards."""
        self.offset = self.offset + 1 if repeat else int(self.k == 0)
        self.repeats += repeat and self.k > 0
        self._play_commands(int(round(self.k * self.dt * 1e9)))
        ns = int(round(self.k * self.dt * 1e9)) + self.offset
        self.pub_clock.publish(Clock(clock=cv.ns_to_stamp(ns)))
        self.last_clock = time.monotonic()

    def _play_commands(self, stamp_ns):
        """The recorded commands of the tick at ``stamp_ns``, one per commanded vehicle."""
        if not self._command_pubs:
            return
        from geometry_msgs.msg import TwistStamped
        t = stamp_ns * 1e-9
        latest = self.commands.latest(t)
        for vid, pub in self._command_pubs.items():
            msg = TwistStamped()
            msg.header.stamp = cv.ns_to_stamp(stamp_ns)
            got = latest.get(vid)
            if not stale(got, t, self.command_timeout):    # else a zero twist, as replayed
                msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = got[0]
            pub.publish(msg)

    def stop(self):
        self.stopped = True

    def tick(self):
        """Advance the lock-step clock if every vehicle has committed the current step, or
        re-publish the current tick after :meth:`heartbeat` seconds without progress."""
        if self.started is None or self.stopped:
            return
        if not self.lockstep:
            self.steps = self.monitor_messages - self._monitor_at_start
            self._tally()
            return
        with self.lock:
            stamp = int(round(self.k * self.dt * 1e9))
            if self.evaluated == stamp:
                self.steps = self.k + 1
                self._tally()
                now = time.monotonic()
                if self.k == 0:
                    self.first_done = now
                if self.k >= self.n_steps:
                    return
                if self.k > 0:          # from the tick's first send, re-sends and all
                    took = now - self._advanced
                    self.step_time = took if self.step_time is None else (
                        0.9 * self.step_time + 0.1 * took)
                self.k += 1
                self._advanced = now
                self._publish_clock()
            elif time.monotonic() - self.last_clock > self.heartbeat():
                self._publish_clock(repeat=True)

    def heartbeat(self):
        """Seconds without progress after which the current tick is re-sent
        (:func:`resend_wait`)."""
        return resend_wait(self.k == 0, self.offset - int(self.k == 0), self.step_time)

    def done(self):
        if self.started is None:
            return False
        if self.lockstep:
            return self.steps >= self.n_steps + 1
        return 0 < self.duration <= time.monotonic() - self.started

    # collecting --------------------------------------------------------------------------
    def on_constraints(self, msg):
        if list(msg.name) != self.rows:
            return
        if self.lockstep:
            self.evaluated = cv.stamp_to_ns(msg.header.stamp)
        values = np.asarray(msg.position, dtype=float)
        viol = np.where(self.row_eq, np.abs(values), np.maximum(values, 0.0))
        self._worst = np.fmax(self._worst, np.nan_to_num(viol, nan=0.0))
        self._largest = np.fmax(self._largest, values)      # g / Phi itself, NaN ignored
        self.monitor_messages += 1
        if self.lockstep:
            self.tick()

    def on_diagnostics(self, msg):
        if self.stopped:                # shutting down: a follower outliving its leader's
            return                      # process would report it stale
        for status in msg.status:
            if status.name.startswith(self._lifecycle_prefix):
                fqn = self.ns + status.name[len(self._lifecycle_prefix) - 1:]
                self._links[fqn] = {kv.key: int(kv.value) for kv in status.values}
                self.lifecycle_states[fqn] = status.message.split(':', 1)[0]
                if self._watched:           # an active node's heartbeat
                    self._heard_from(fqn, time.monotonic())
                continue
            if self._watched:
                now = time.monotonic()
                fqn = self._by_status.get(status.name)
                if fqn is not None:
                    self._heard_from(fqn, now)
                if status.name == self._monitor_status:     # the vehicles, through it
                    for kv in status.values:
                        fqn = self._by_status.get(kv.key)
                        if fqn is not None:
                            self._heard_from(fqn, now - float(kv.value))
            if status.name == self._progress_status:
                self.progress = {kv.key: kv.value for kv in status.values}
                self.progress['message'] = status.message
                continue
            rest = status.name[len(self._status_prefix):].split('/')
            if not status.name.startswith(self._status_prefix) or len(rest) != 2 \
                    or rest[1] not in ('follower', 'coordinator', 'controller') \
                    or rest[0] not in self.task.by_id:
                continue                 # not a controller of this run (another run's, too)
            vid = rest[0]
            counts = {kv.key[6:]: int(kv.value) for kv in status.values
                      if kv.key.startswith('count_')}
            self._statuses[vid] = counts
            for kv in status.values:
                if kv.key == 'status':
                    self._latest[vid] = kv.value
            if rest[1] in ('controller', 'follower'):   # progress, vehicle by vehicle
                self._own_reports[vid] = {kv.key: kv.value for kv in status.values}
                self.progress = distributed_progress(self.task, self._own_reports)

    def worst(self):
        return dict(zip(self.rows, self._worst.tolist()))

    def largest(self):
        """Per row, the largest value ``g`` (``Phi``) the monitor reported (NaN: none)."""
        return dict(zip(self.rows, self._largest.tolist()))

    def _tally(self):
        """Count the steps done since the last tally under each follower's newest status, so
        that the per-step counts add up to the steps of the run."""
        new = self.steps - self._tallied
        if new <= 0:
            return
        self._tallied = self.steps
        self._tally_times.append((time.monotonic(), self.steps))
        for vid in self._followers:           # before its first diagnostics: waiting
            status = self._latest.get(vid, 'waiting')
            per = self._per_step.setdefault(vid, {})
            key = status.replace(' ', '_')
            per[key] = per.get(key, 0) + new

    def per_step_statuses(self):
        """``{vid: {status: steps}}``: each step of the run under its follower's status then
        (as its newest diagnostics said); the counts of a follower add up to the steps."""
        self._tally()
        return {vid: dict(c) for vid, c in self._per_step.items()}

    def statuses(self):
        """Follower status counts since :meth:`start` (from the followers' cumulative counts of
        their computations, which lag by up to one diagnostics period)."""
        out = {}
        for vid, counts in self._statuses.items():
            before = self._statuses_at_start.get(vid, {})
            out[vid] = {k: v - before.get(k, 0) for k, v in counts.items()}
        return out

    def recorded(self):
        return dict(self.recorder.counts) if self.recorder else {}

    def close(self):
        if self.recorder is not None:
            self.recorder.close()


def distributed_progress(task, reports):
    """The progress of a run without a coordinator (distributed controllers, a tree's
    followers; what a coordinator's ``progress`` status says), from each vehicle's own
    controller's newest report: the goals reached (the scenario's, and those set during the
    run, which a controller reports as ``goal: yes``), the vehicles a deadlock holds
    (``reports``: vid -> its diagnostics values)."""
    from coord_ros.core.progress import goal_line, goals_of
    goals = set(goals_of(task)) | {v for v, r in reports.items() if r.get('goal') == 'yes'}
    reached = {v: float(r['goal_reached_at']) for v, r in reports.items()
               if v in goals and r.get('goal_reached_at')}
    held = {v: float(r['deadlock_start']) for v, r in reports.items()
            if r.get('deadlock_start')}
    rows = sorted({row for v in held for row in reports[v].get('deadlock_rows', '').split()})
    last = max(reached.values()) if len(reached) == len(goals) and reached else None
    deadlocks = [{'vehicles': sorted(held), 'rows': rows, 'start': min(held.values()),
                  'end': None}] if held else []
    message = goal_line({'total': len(goals), 'reached': len(reached),
                         'last_time_reached': last}, deadlocks) or 'no goals, no deadlock'
    return {'goals_reached': str(len(reached)), 'goals_total': str(len(goals)),
            'deadlocks_open': str(len(deadlocks)), 'deadlocks_resolved': '0',
            'last_time_reached': '' if last is None else str(last),
            'deadlock_vehicles': ' '.join(sorted(held)), 'deadlock_rows': ' '.join(rows),
            'deadlock_start': str(min(held.values())) if held else '', 'message': message}
