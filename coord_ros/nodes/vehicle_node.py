"""``vehicle_node``: one simulated vehicle (any core model).

Integrates its kinematics under the newest command (zero-order hold, the core's RK4) and
publishes ``state`` (``sensor_msgs/JointState``: state + applied velocity) and ``odom``
(``nav_msgs/Odometry``). Takes commands on ``cmd_vel`` (``geometry_msgs/TwistStamped``, for
unicycle and constant-speed models) and ``cmd_inputs`` (``sensor_msgs/JointState``, any model).
A root vehicle with ``reference`` formulas drives itself: its inputs keep the reference
equalities (the same core step as the offline simulator's root).

Free-running (default): a wall-time timer at ``rate_hz`` integrates over the elapsed time.
Lock-step (``lockstep: true``, which implies ``use_sim_time: true``): each ``/clock`` tick of
one period ``dt`` advances the state by exactly ``dt`` with the command stamped for the previous
tick; the same tick again (re-sent a few nanoseconds later) re-publishes, so a lost message is
recovered. A follower's vehicle also announces the state of the next tick on
``lockstep/next_state`` as soon as its command arrives.
"""
import zlib

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from sensor_msgs.msg import JointState

from coord_ros.core.constraints import InputReference
from coord_ros.core.declarations import NUMBER
from coord_ros.core.errors import CoordError
from coord_ros.core.integrators import rk4_step
from coord_ros.core.leader_follower import make_follower_step
from coord_ros.core.models import make_model, REGISTRY as MODELS
from coord_ros.core.motion import MotionOptions
from coord_ros.core.task import LEADER_FOLLOWER, Task, Vehicle
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import ManagedNode, STATE_QOS
from coord_ros.nodes.diagnostics import status_array
from coord_ros.nodes.entry import run_node
from coord_ros.nodes.params import declare, frame

#: free-running, a vehicle without a fresh command for this many of its periods applies its
#: safe input: a controller that misses a few periods (late, starved by a loaded machine,
#: stopped, gone) does not leave it on its last command, which was computed for a state
#: that has moved on; a few periods ride out the scheduling jitter of a busy machine
#: (milliseconds: the DDS floor's p99 under load is 3-4 ms)
CMD_TIMEOUT_PERIODS = 5


class VehicleNode(ManagedNode):
    """One vehicle: parameters in, ``state``/``odom`` out, commands in."""

    #: whether it publishes its own ``odom`` (a real base's adapter reads the base's instead)
    publishes_odom = True

    def __init__(self, vehicle_id=None, **kwargs):
        super().__init__('vehicle', **kwargs)
        ns_id = self.get_namespace().strip('/').split('/')[-1]
        self.vid = declare(self, 'vehicle_id', vehicle_id or ns_id or 'vehicle',
                           'id of this vehicle (default: the last namespace component)',
                           read_only=True)
        kind = declare(self, 'model', 'unicycle', f'model: {", ".join(MODELS)}', read_only=True)
        if kind not in MODELS:
            raise CoordError(f'unknown model {kind!r} (known: {", ".join(MODELS)})')
        # the model's declared number parameters (speed, wheelbase...), for that model only
        numbers = {}
        for p in MODELS[kind].params:
            if p.kind == NUMBER:
                unit = f' [{p.unit}]' if p.unit else ''
                numbers[p.name] = declare(
                    self, p.name, float(p.default), f'{kind}: {p.doc}{unit}',
                    low=None if p.low is None else p.low + (1e-9 if p.open_low else 0.0),
                    high=p.high, read_only=True)
        generic = {} if kind != 'generic' else {
            'states': declare(self, 'states', [], 'generic: state names', array_of=str,
                              read_only=True),
            'inputs': declare(self, 'inputs', [], 'generic: input names', array_of=str,
                              read_only=True),
            'fields': declare(self, 'fields', [], 'generic: F row by row (n*m formulas)',
                              array_of=str, read_only=True),
            'drift': declare(self, 'drift', [], 'generic: f0 (n formulas)', array_of=str,
                             read_only=True),
        }
        # the model first: it gives the array parameters below their typed defaults, so that
        # `ros2 param dump` writes values that load back (no null)
        self.model = self._make_model(kind, numbers, generic)
        n, m = self.model.n_states, self.model.n_inputs
        initial = declare(self, 'initial_state', [0.0] * n, "initial state in the model's "
                          f'order ({", ".join(self.model.state_names)})', array_of=float,
                          read_only=True)
        self.rate = declare(self, 'rate_hz', 100.0, 'integration and publish rate [Hz] '
                            '(free-running)', low=0.1, high=10000.0)
        self.frame_id = frame(declare(self, 'frame_id', 'map', 'fixed frame of state and odom'))
        self.child_frame_id = frame(declare(self, 'child_frame_id', self.body_frame(self.vid),
                                            'body frame of odom (default <id>/base_link, '
                                            "prefixed with the run's namespace if any)"),
                                    'child_frame_id')
        reference = declare(self, 'reference', [], 'root only: reference inputs as '
                            '"input=formula of t", e.g. "v=2*sin(t)"', array_of=str,
                            read_only=True)
        lower = declare(self, 'input_lower', [-np.inf] * m, 'input lower bounds '
                        f'({", ".join(self.model.input_names)}; -.inf: none)', array_of=float,
                        read_only=True)
        upper = declare(self, 'input_upper', [np.inf] * m, 'input upper bounds '
                        f'({", ".join(self.model.input_names)}; .inf: none)', array_of=float,
                        read_only=True)
        self.lockstep = declare(self, 'lockstep', False, 'advance on /clock ticks of dt (read '
                                'at configure; lock-step sets use_sim_time)')
        self.dt = declare(self, 'dt', 0.01, 'lock-step period [s] (read at configure)',
                          low=1e-6, high=10.0)
        self.time_origin = declare(self, 'time_origin', 0.0, 'free-running: ROS time [s] of '
                                   't = 0 for references, read at activation (0: the moment '
                                   'of activation)', low=0.0)
        self.cmd_timeout = declare(self, 'cmd_timeout', CMD_TIMEOUT_PERIODS / self.rate,
                                   'free-running: without a fresh command for this long [s] '
                                   'the vehicle applies its safe input (stop; a constant-speed '
                                   'vehicle steers straight) until the next command; 0 '
                                   f'disables. Default: {CMD_TIMEOUT_PERIODS} periods of '
                                   'rate_hz, so that a controller that is late, starved or '
                                   'gone leaves its vehicle on its last command for no longer '
                                   'than that', low=0.0, high=3600.0)
        self.at_configure({'lockstep': lambda v: setattr(self, 'lockstep', bool(v)),
                           'dt': lambda v: setattr(self, 'dt', float(v))})
        self.apply_live({
            'cmd_timeout': lambda v: setattr(self, 'cmd_timeout', float(v)),
            'frame_id': lambda v: setattr(self, 'frame_id', frame(v)),
            'child_frame_id': lambda v: setattr(self, 'child_frame_id',
                                                frame(v, 'child_frame_id')),
            'rate_hz': self._set_rate,
            'time_origin': lambda v: setattr(self, 'time_origin', float(v)),
        })
        self._declared = (initial, reference, lower, upper)
        self.timer = None
        self._tick_handle = None
        self.declare_more()
        self.maybe_autostart()

    def declare_more(self):
        """A subclass's own parameters, declared before an autostart configures it."""

    # lifecycle -----------------------------------------------------------------------------
    def setup(self):
        """Configure: the initial state, bounds, a root's reference step, the endpoints."""
        initial, reference, lower, upper = self._declared
        self.p = self.model.check_state(initial or np.zeros(self.model.n_states),
                                        'initial_state')
        lower = lower or [-np.inf] * self.model.n_inputs
        upper = upper or [np.inf] * self.model.n_inputs
        if len(lower) != self.model.n_inputs or len(upper) != self.model.n_inputs:
            raise CoordError(f'input_lower/input_upper need {self.model.n_inputs} values '
                             f'({", ".join(self.model.input_names)})')
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.root_step = self._reference_step(reference) if reference else None
        self.safe_u = np.clip(np.zeros(self.model.n_inputs), self.lower, self.upper)
        self.u = self.safe_u.copy()
        self.rejected = 0
        self.last_cmd_ns = None        # free-running: when the last command arrived
        self.timed_out = False
        self.timeouts = 0
        self.wrong_types = set()

        self.pub_state = self.create_publisher(JointState, 'state', STATE_QOS)
        self.pub_next = (self.create_publisher(JointState, 'lockstep/next_state', STATE_QOS)
                         if self.lockstep else None)
        self.pub_odom = (self.create_publisher(Odometry, 'odom', 10) if self.publishes_odom
                         else None)
        planar = {'x', 'y'} <= set(self.model.state_names)
        self.pub_pose = self.create_publisher(PoseStamped, 'pose', 10) if planar else None
        # /tf (map -> <id>/base_link) where tf2_msgs is importable (a sourced ROS install)
        self.pub_tf = (self.create_publisher(cv.TFMessage, '/tf', 100)
                       if planar and cv.TFMessage is not None else None)
        self.pub_diag = self.diagnostics_publisher()
        self.command_topics = {}       # a root drives by its reference: it takes no commands
        if self.root_step is None:
            self.create_subscription(JointState, 'cmd_inputs',
                                     lambda m: self.on_command(cv.read_inputs, m), STATE_QOS)
            self.command_topics['cmd_inputs'] = 'sensor_msgs/msg/JointState'
            if cv.has_twist_command(self.model):
                self.create_subscription(TwistStamped, 'cmd_vel',
                                         lambda m: self.on_command(cv.read_twist, m),
                                         STATE_QOS)
                self.command_topics['cmd_vel'] = 'geometry_msgs/msg/TwistStamped'
            # the default QoS-event handlers (incompatible type) were dropped for speed: a
            # 1 Hz look at the graph reports a publisher of another type on a command topic
            self.create_timer(1.0, self.check_command_publishers)
        if self.lockstep:
            self.k = 0
            self.u_k = None
            self.p_next = None
            self.u_early = None

    def start(self):
        """Activate: integrate and publish from the state held (the initial state after
        configure), on the free-running timer or on each /clock tick."""
        if self.lockstep:
            # the node's clock follows /clock (use_sim_time): each tick is a forward jump of
            # it, so no second /clock subscription is needed
            self._tick_handle = self.get_clock().create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None,
                              on_clock_change=False),
                post_callback=lambda jump: self.on_tick(self.get_clock().now().nanoseconds))
        else:
            self.t0_ns = None
            self.last_ns = None
            self.last_cmd_ns = None
            # vehicles activated together would all tick in phase, and their followers would
            # then compute in one burst: each starts at its own phase of the period (from its
            # id), which spreads the load as vehicles started one by one did
            phase = (zlib.crc32(self.vid.encode()) % 1000) / 1000.0 / self.rate

            def first():
                self.destroy_timer(self.timer)
                self.timer = self.rate_timer(None, self.rate, self.on_timer)
                self.on_timer()
            self.timer = self.create_timer(max(phase, 1e-4), first)

    def hold(self):
        """Deactivate: stop integrating where the vehicle is and drop the command; it stays
        there (and silent) until activated again."""
        if self._tick_handle is not None:
            self._tick_handle.unregister()
            self._tick_handle = None
        self.timer = self.stop_timer(self.timer)
        self.u = self.safe_u.copy()

    # construction ------------------------------------------------------------------------
    def _make_model(self, kind, numbers, generic):
        params = dict(numbers)
        if kind == 'generic':
            n, m = len(generic['states']), len(generic['inputs'])
            fields = list(generic['fields'])
            if len(fields) != n * m:
                raise CoordError(f'fields needs {n}*{m} formulas, got {len(fields)}')
            params = dict(states=generic['states'], inputs=generic['inputs'],
                          fields=[fields[r * m:(r + 1) * m] for r in range(n)],
                          drift=generic['drift'] or None)
        return make_model(kind, **params)

    def _reference_step(self, reference):
        formulas = {}
        for item in reference:
            name, sep, formula = item.partition('=')
            if not sep:
                raise CoordError(f'reference entry {item!r} is not "input=formula"')
            formulas[name.strip()] = formula.strip()
        vehicle = Vehicle(self.vid, self.model, tuple(self.p), tuple(self.lower),
                          tuple(self.upper))
        ref = InputReference(f'{self.vid}_reference', (self.vid,), (self.model,), formulas)
        task = Task([vehicle], [ref], LEADER_FOLLOWER)
        return make_follower_step(task, self.vid, MotionOptions())

    # commands ------------------------------------------------------------------------------
    def on_command(self, read, msg):
        """A ``cmd_inputs`` or ``cmd_vel`` message, read by ``read``; bad ones are counted."""
        try:
            u, stamp = read(msg, self.model)
        except cv.MessageRejected as exc:
            return self.reject('command', exc)
        self._command(u, stamp)

    def _command(self, u, stamp):
        if self.root_step is not None or not self.active:
            return                    # a root follows its reference; inactive: holds
        u = np.clip(u, self.lower, self.upper)
        if self.debug:
            self.get_logger().debug(f'command {np.round(u, 4).tolist()} (stamp {stamp})')
        if not self.lockstep:
            self.u = u
            self.last_cmd_ns = self.get_clock().now().nanoseconds
            if self.timed_out:
                self.timed_out = False
                self.get_logger().info('commands again: resuming', throttle_duration_sec=2.0)
                self._report(DiagnosticStatus.OK, 'commanded')
            return
        if self.u_k is None and stamp == self._stamp(self.k):
            self._commit(u)
        elif self.u_k is not None and stamp == self._stamp(self.k + 1):
            self.u_early = u           # the next tick's command overtook the tick itself

    def _commit(self, u):
        self.u_k = u
        self.p_next = rk4_step(self.model, self.p, u, self.dt)
        self._publish(self.k, self.p, u)

    def _publish_next(self, k, p):
        """Lock-step: the state this vehicle will have at tick ``k`` (position only), known as
        soon as the command of ``k - 1`` arrived, so that its follower is ready before the tick."""
        self.pub_next.publish(cv.state_message(self.model, p, None, self._stamp(k),
                                               self.frame_id))

    # stepping ------------------------------------------------------------------------------
    def _stamp(self, k):
        return int(round(k * self.dt * 1e9))

    def _publish(self, k, p, u, stamp=None, pdot=None):
        """``state`` and ``odom`` at step ``k`` (lock-step) or ``stamp``, under inputs ``u``
        (or moving at ``pdot``, measured: a real base's)."""
        if stamp is None:
            stamp = self._stamp(k)
        if pdot is None:
            pdot = self.model.velocity(p, u)
        self.pub_state.publish(cv.state_message(self.model, p, pdot, stamp, self.frame_id))
        if self.pub_odom is not None and self.pub_odom.get_subscription_count():
            # built only for a reader (RViz, a bag)
            self.pub_odom.publish(cv.odometry_message(self.model, p, pdot, stamp,
                                                      self.frame_id, self.child_frame_id))
        if self.pub_pose is not None and self.pub_pose.get_subscription_count():
            self.pub_pose.publish(cv.pose_message(self.model, p, stamp, self.frame_id))
        if self.pub_tf is not None and self.pub_tf.get_subscription_count():
            self.pub_tf.publish(cv.transform_message(self.model, p, stamp, self.frame_id,
                                                     self.child_frame_id))
        if self.lockstep and self.p_next is not None and self.root_step is None:
            self._publish_next(k + 1, self.p_next)

    def _root_inputs(self, t):
        return self.root_step({self.vid: self.p}, None, t).inputs

    def on_timer(self):
        now = self.get_clock().now().nanoseconds
        judged, elapsed = self._tick(now)
        if elapsed is not None:
            self.p = rk4_step(self.model, self.p, self.u, elapsed)
        self.choose_input(now, judged)
        self._publish(None, self.p, self.u, stamp=now)

    def _tick(self, now):
        """Free-running: ``(judged, elapsed)`` at a tick at ``now``: the previous tick, at
        which the command watchdog judges the command's age (the commands that had arrived
        by then have been taken since: timers run before subscriptions in an executor's
        round, so a process starved for a moment would otherwise time out on a command that
        is waiting in its queue), and the seconds since it (at most 5 periods; None at the
        first tick, which sets ``t = 0``)."""
        judged, elapsed = self.last_ns, None
        if judged is None:
            self.t0_ns = int(self.time_origin * 1e9) if self.time_origin > 0 else now
        else:
            elapsed = min(max((now - judged) * 1e-9, 0.0), 5.0 / self.rate)
        self.last_ns = now
        return judged, elapsed

    def choose_input(self, now, judged):
        """Free-running: the input to hold from ``now`` on, in ``self.u``: a root's reference
        at ``t``; else the last command, or the safe input once no command came for
        ``cmd_timeout`` by the tick ``judged`` (reported, and resumed at the next command)."""
        if self.root_step is not None:
            self.u = self._root_inputs((now - self.t0_ns) * 1e-9)
        elif (self.cmd_timeout > 0.0 and self.last_cmd_ns is not None and not self.timed_out
              and judged is not None and judged - self.last_cmd_ns > self.cmd_timeout * 1e9):
            self.timed_out = True
            self.timeouts += 1
            self.u = self.safe_u.copy()
            self.get_logger().warning(
                f'no command for {(now - self.last_cmd_ns) * 1e-9:.3f} s (cmd_timeout '
                f'{self.cmd_timeout:g} s): applying the safe input {self.safe_u.tolist()} '
                f'(timeout #{self.timeouts})', throttle_duration_sec=2.0)
            self._report(DiagnosticStatus.WARN, 'command timeout: safe input')

    # safety reports ----------------------------------------------------------------------
    def _report(self, level, message):
        self.pub_diag.publish(status_array(
            self.get_clock().now().nanoseconds, self.status_name('vehicle', self.vid),
            self.scoped(self.vid),
            level, message, {'cmd_timeout_s': self.cmd_timeout, 'timeouts': self.timeouts,
                             'rejected_commands': self.rejected,
                             'safe_input': self.safe_u.tolist()}))

    def check_command_publishers(self):
        """Report (once each) a publisher of another message type on a command topic."""
        for topic, expected in self.command_topics.items():
            name = self.resolve_topic_name(topic)
            for info in self.get_publishers_info_by_topic(name):
                key = (name, info.topic_type, info.node_namespace, info.node_name)
                if info.topic_type == expected or key in self.wrong_types:
                    continue
                self.wrong_types.add(key)
                message = (f'{info.node_namespace.rstrip("/")}/{info.node_name} publishes '
                           f'{info.topic_type} on {name}, which takes {expected}: ignored')
                self.get_logger().warning(message)
                self._report(DiagnosticStatus.WARN, message)

    def _set_rate(self, value):
        """``rate_hz`` live: the free-running timer at the new rate (it integrates the time
        that actually passed, so the motion does not depend on it)."""
        self.rate = float(value)
        self.timer = self.retime(self.timer, self.rate, self.on_timer)

    def on_tick(self, now_ns):
        """Lock-step: the clock reached ``now_ns``. A tick of ``k + 1`` advances (with the
        command of ``k``); a tick of ``k`` again (the supervisor re-sends a stalled tick a few
        nanoseconds later) re-publishes what this vehicle has for ``k``, so a lost message is
        recovered."""
        k = int(round(now_ns / (self.dt * 1e9)))
        if k == self.k + 1 and self.u_k is not None:
            self.p = self.p_next
            self.k, self.u_k, self.p_next = k, None, None
            if self.root_step is None:
                if self.u_early is not None:
                    u, self.u_early = self.u_early, None
                    self._commit(u)
                return                  # its next state went out with the command
        elif k != self.k:
            return                      # not ready (no command yet) or a stale tick
        if self.root_step is not None:
            if self.u_k is None:
                self.u_k = self._root_inputs(self.k * self.dt)
                self.p_next = rk4_step(self.model, self.p, self.u_k, self.dt)
            self._publish(self.k, self.p, self.u_k)
        elif self.u_k is not None:
            self._publish(self.k, self.p, self.u_k)      # a repeated tick: repeat
        else:
            self._publish_next(self.k, self.p)            # tick 0, or a repeat before the command


def main(args=None):
    return run_node(VehicleNode, 'vehicle_node', args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
