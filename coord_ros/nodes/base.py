"""What every coord node shares: the QoS of the step-critical topics and a node class whose
publishers and subscriptions carry no middleware-event handlers by default.

rclpy gives every publisher and subscription two event handlers (incompatible QoS, incompatible
type) that log a warning. Each handler is a waitable that every executor iteration adds to the
wait set and polls in Python; for the ~25 endpoints of a three-unicycle graph they took about a
third of a lock-step run's time (BENCHMARKS.md). Tools on the other end (``ros2 topic echo``,
``ros2 bag record``) still report an incompatible QoS on their side. Pass ``event_callbacks``
to get handlers for one endpoint.
"""
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.timer import Timer
# at load, not where first used: the feasibility checks' LP and the deadlock observation's
# NNLS import scipy.optimize (0.4-0.9 s) where they run; inside a follower's first
# free-running control step that import stalled the step, and its leader drove out of its
# visibility cone
import scipy.optimize  # noqa: F401

from coord_ros.core.errors import CoordError

#: seconds between an active node's lifecycle reports on /diagnostics: its heartbeat
HEARTBEAT_PERIOD = 1.0
#: state, command, clock and constraint topics: reliable, deep enough for a burst of steps
STATE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
#: free-running, a controller's view of a state stream: only the newest sample counts (a
#: process that was descheduled for a moment takes one message a partner, not the backlog
#: of every partner); best effort, so the writer waits on no acknowledgement from it
LATEST_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: a robot's odometry: best effort matches both reliable and best-effort publishers
SENSOR_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
#: what a viewer started late still wants (markers, constraint values and margins): transient
#: local, so that RViz or ``ros2 topic echo`` started later gets the newest at once; volatile
#: readers (the supervisor, the recorder) match it too
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: the constraint values: every one delivered (lock-step counts them), the newest latched
LATCHED_STATE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)


class _CoordEndpoints:
    """Endpoints without default event handlers; parameters read-only or live."""

    def apply_live(self, appliers):
        """Apply the parameters ``appliers`` names (name -> ``fn(value)``) when they are set
        (``ros2 param set``, the parameter services); their descriptors' ranges are checked
        by rclpy before."""
        if not hasattr(self, '_live'):
            self._live = {}
            self.add_on_set_parameters_callback(self._on_set_live)
        self._live.update(appliers)

    def _on_set_live(self, params):
        from rcl_interfaces.msg import SetParametersResult
        for param in params:
            apply = self._live.get(param.name)
            if apply is not None:
                try:
                    apply(param.value)
                except (ValueError, CoordError) as exc:     # refused: the value stays
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def accept_integers(self):
        """``ros2 param set /leader/vehicle rate_hz 50`` sends an integer: give a parameter
        declared as a double (or a double array) the integer's value as a double, before
        rclpy's type check refuses it (a pre-set callback, rclpy's hook for this)."""
        def widen(params):
            out = []
            for p in params:
                kind = self.get_parameter(p.name).type_ if self.has_parameter(p.name) else None
                if kind == Parameter.Type.DOUBLE and p.type_ == Parameter.Type.INTEGER:
                    p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                elif (kind == Parameter.Type.DOUBLE_ARRAY
                      and p.type_ == Parameter.Type.INTEGER_ARRAY):
                    p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in p.value])
                out.append(p)
            return out
        self.add_pre_set_parameters_callback(widen)

    @property
    def run_namespace(self):
        """The namespace of the run this node belongs to: its own namespace without the last
        part (``/fleetA/follower1`` -> ``/fleetA``, ``/coord`` -> ``''``). The vehicles of a
        run are siblings in it (``coord bringup --namespace``, ``namespace:=``)."""
        ns = self.get_namespace().rstrip('/')
        return ns.rsplit('/', 1)[0] if ns.count('/') > 1 else ''

    def peer(self, vid, topic):
        """A topic of vehicle ``vid`` of this run: ``<run namespace>/<vid>/<topic>``."""
        return f'{self.run_namespace}/{vid}/{topic}'

    def status_name(self, *parts):
        """A ``/diagnostics`` status name of this run (``coord_ros[/<namespace>]/...``), so
        that two runs in one domain do not mix their statuses."""
        return '/'.join(('coord_ros' + self.run_namespace, *parts))

    def scoped(self, name):
        """``name`` (a vehicle id, ``<id>/base_link``) within this run: prefixed with the
        run's namespace, without its leading slash (``fleetA/follower1/base_link``), as
        frames and ``hardware_id`` need it; unchanged without a namespace."""
        return f'{self.run_namespace.strip("/")}/{name}'.lstrip('/')

    def body_frame(self, vid):
        """Vehicle ``vid``'s body frame: ``<id>/base_link`` within this run (REP 105)."""
        return self.scoped(f'{vid}/base_link')

    def name_in_run(self):
        """This node's full name without the run's namespace (``/follower1/follower``)."""
        return self.get_fully_qualified_name()[len(self.run_namespace):]

    def rate_timer(self, timer, rate, callback):
        """A timer at ``rate`` [Hz] replacing ``timer`` (None: none before; rate 0: none)."""
        self.stop_timer(timer)
        return self.create_timer(1.0 / rate, callback) if rate > 0 else None

    def retime(self, timer, rate, callback):
        """``timer`` at a new ``rate`` if it runs (a node that is inactive or in lock-step has
        none, and keeps none): what a live ``rate_hz`` does."""
        return None if timer is None else self.rate_timer(timer, rate, callback)

    def stop_timer(self, timer):
        """Destroy ``timer`` (if any); returns None, for ``self.timer = stop_timer(...)``."""
        if timer is not None:
            self.destroy_timer(timer)
        return None

    def reject(self, what, exc):
        """Count a rejected message (``self.rejected``) and say why, at most every 2 s."""
        self.rejected += 1
        self.get_logger().warning(f'rejected {what} #{self.rejected}: {exc}',
                                  throttle_duration_sec=2.0)

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        return super().create_publisher(
            *args, event_callbacks=event_callbacks or PublisherEventCallbacks(
                use_default_callbacks=False), **kwargs)

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        return super().create_subscription(
            *args, event_callbacks=event_callbacks or SubscriptionEventCallbacks(
                use_default_callbacks=False), **kwargs)


def require_sim_time(node):
    """Lock-step nodes run on ``/clock``: turn ``use_sim_time`` on if it was not given."""
    if not node.get_parameter('use_sim_time').value:
        node.set_parameters([Parameter('use_sim_time', value=True)])
        node.get_logger().info('lockstep: use_sim_time set to true')


class CoordNode(_CoordEndpoints, Node):
    """An rclpy ``Node`` whose endpoints have no default event handlers, and whose parameters
    are either read-only or applied live (:meth:`apply_live`)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.accept_integers()


class ManagedNode(_CoordEndpoints, LifecycleNode):
    """A managed (lifecycle) coord node, the REP-2002 / ``rclpy.lifecycle`` state machine:

    * constructing it declares its parameters (``ros2 param`` works while unconfigured);
    * **configure** reads the scenario and parameters and creates its publishers and
      subscriptions (:meth:`setup`); a bad scenario or parameter fails the transition with
      the reason in the log, and the node stays unconfigured;
    * **activate** starts it (:meth:`start`: integrating, commanding, publishing);
    * **deactivate** holds it (:meth:`hold`); **cleanup** and **shutdown** release what
      configure created (:meth:`release`).

    With ``autostart: true`` (the default, for ``ros2 run``) the node configures and
    activates itself at once and a failed configure raises :class:`CoordError`;
    ``coord bringup`` and the launch file start it with ``autostart: false`` and drive the
    transitions themselves (``ros2 lifecycle set`` does the same by hand).
    """

    def __init__(self, name, **kwargs):
        super().__init__(name, **kwargs)
        self.accept_integers()
        from coord_ros.nodes.params import declare
        self.autostart = declare(
            self, 'autostart', True, 'configure and activate at start (ros2 run); false: wait '
            'unconfigured for ros2 lifecycle set / coord bringup / the launch file',
            read_only=True)
        self.active = False
        self.debug = False             # debug logging enabled (read at activation)
        self.was_active = False        # activated at least once since configure
        self.configure_error = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._owned = None             # the entities setup() created (released on cleanup)
        self._diag_pub = self._links_timer = None

    @property
    def configured(self):
        """Configured (inactive or active): it holds what :meth:`setup` created."""
        return self._owned is not None

    def at_configure(self, appliers):
        """Parameters (name -> ``fn(value)``) that take effect at the next configure, as
        ``lockstep`` and ``dt``: set while the node is unconfigured (``ros2 param set``, or
        ``coord run``, which chooses a run's mode for robots started without one), each is
        applied at once to what :meth:`setup` reads; set while it is configured, refused
        with the reason (the value stays)."""
        def guarded(name, apply):
            def set_(value):
                if self.configured:
                    raise ValueError(
                        f'{name} takes effect at configure: set it while the node is '
                        f'unconfigured (ros2 lifecycle set {self.get_fully_qualified_name()} '
                        'cleanup, first deactivate if it is active)')
                apply(value)
            return set_
        self.apply_live({name: guarded(name, apply) for name, apply in appliers.items()})

    def maybe_autostart(self):
        """Configure and activate now if ``autostart`` (call at the end of ``__init__``)."""
        if not self.autostart:
            self.get_logger().info('unconfigured: waiting for configure (autostart: false)')
            return
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise CoordError(self.configure_error or 'configure failed')
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            raise CoordError('activate failed')

    # what subclasses implement ------------------------------------------------------------
    def setup(self):
        """Configure: read the scenario, build the core objects, create the endpoints."""

    def start(self):
        """Activate: start timers, integrating, commanding."""

    def hold(self):
        """Deactivate: stop moving/commanding (the endpoints stay)."""

    def halt(self):
        """Send the vehicles this node commands their stop command, before its publishers go
        (cleanup, shutdown, a SIGINT or SIGTERM to its process): a node that commands nothing
        has nothing to send."""

    # lifecycle callbacks ------------------------------------------------------------------
    def on_configure(self, state):
        self._owned = []
        try:
            if getattr(self, 'lockstep', False):
                require_sim_time(self)
            self.setup()
        except Exception as exc:        # a bad scenario or parameter: report, stay unconfigured
            self.configure_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            self.release()
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        self.get_logger().debug(f'configured: {self.activity()}')
        if not self.autostart:
            self._report_links_while_inactive()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        self._stop_links()
        self.active = self.was_active = True
        # per-step detail is logged at debug level only, and only formatted when enabled
        self.debug = self.get_logger().is_enabled_for(LoggingSeverity.DEBUG)
        self.start()
        self._report_lifecycle(HEARTBEAT_PERIOD)
        self.get_logger().info(f'active: {self.activity()}')
        return TransitionCallbackReturn.SUCCESS

    def activity(self):
        """What this node runs, for the one line it logs on activation."""
        rate = getattr(self, 'rate', None)
        clock = ('lock-step on /clock' if getattr(self, 'lockstep', False)
                 else f'{rate:g} Hz' if rate else 'free-running')
        return f'{type(self).__name__} {self.get_fully_qualified_name()}, {clock}'

    def on_deactivate(self, state):
        self.active = False
        self._stop_links()
        self.hold()
        self._report_links_while_inactive()
        return TransitionCallbackReturn.SUCCESS

    # links: what a starter waits for ---------------------------------------------------------
    def links(self):
        """``{topic: matched subscriptions}`` of this node's publishers (the middleware's own
        count of readers each writer will deliver to)."""
        out = {}
        for pub in self.publishers:
            if not pub.topic_name.startswith(
                    ('/rosout', '/parameter_events')) and 'transition_event' not in pub.topic_name:
                out[pub.topic_name] = pub.get_subscription_count()
        return out

    def _report_links_while_inactive(self):
        """Inactive: publish :meth:`links` on ``/diagnostics`` at 5 Hz, so that a starter
        (``coord bringup``, the launch file's manager) activates the graph only once every
        writer has matched its readers; a graph that one process sees is not yet matched in
        another, and a vehicle's first states would be lost to a late reader."""
        self._report_lifecycle(0.2)

    def _report_lifecycle(self, period):
        """``coord_ros[/<ns>]/lifecycle/<node>`` on ``/diagnostics`` every ``period`` seconds
        of the steady clock (a lock-step node's own clock, /clock, stands still until the run
        and while it waits): the node's state with :meth:`links` as values. While active it
        is the node's heartbeat (once a second), by which a supervisor tells a node that is
        slow from one that is gone; deactivated after it ran, it is WARN (the node no longer
        does its part of the run)."""
        from diagnostic_msgs.msg import DiagnosticStatus
        from coord_ros.nodes.diagnostics import status_array
        pub = self.diagnostics_publisher()
        name = self.status_name('lifecycle') + self.name_in_run()
        if self.active:
            level, message = DiagnosticStatus.OK, 'active'
        elif self.was_active:
            level, message = (DiagnosticStatus.WARN, 'inactive: deactivated after running; '
                              'not computing or moving until activated again')
        else:
            level, message = DiagnosticStatus.OK, 'inactive: configured, waiting for activate'

        def report():
            pub.publish(status_array(
                self.get_clock().now().nanoseconds, name, self.get_fully_qualified_name()[1:],
                level, message, self.links()))
        report()
        self._links_timer = self.create_timer(period, report, clock=self._steady)

    def diagnostics_publisher(self):
        """This node's one ``/diagnostics`` publisher, created at configure and shared by the
        links report and the node's own statuses."""
        if self._diag_pub is None:
            from diagnostic_msgs.msg import DiagnosticArray
            self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        return self._diag_pub

    def _stop_links(self):
        self._links_timer = self.stop_timer(self._links_timer)

    def on_cleanup(self, state):
        self.release()
        self.was_active = False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        if self.active:
            self.active = False
            self.hold()
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        self.active = False
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def release(self):
        """Destroy every publisher, subscription and timer that :meth:`setup` (or
        :meth:`start`) created, the vehicles commanded to stop first (:meth:`halt`)."""
        if self._owned is not None and self.configure_error is None and self.context.ok():
            self.halt()                  # (not after a failed configure: nothing to command)
        for entity in reversed(self._owned or []):
            if isinstance(entity, Publisher):
                self.destroy_publisher(entity)
            elif isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            elif isinstance(entity, Timer):
                self.destroy_timer(entity)
        self._owned = None
        self._diag_pub = self._links_timer = None

    def _own(self, entity):
        if getattr(self, '_owned', None) is not None:
            self._owned.append(entity)
        return entity

    def create_publisher(self, *args, **kwargs):
        return self._own(super().create_publisher(*args, **kwargs))

    def create_subscription(self, *args, **kwargs):
        return self._own(super().create_subscription(*args, **kwargs))

    def create_timer(self, *args, **kwargs):
        return self._own(super().create_timer(*args, **kwargs))


class ControlNode(ManagedNode):
    """A managed node that computes and commands: at ``rate_hz`` free-running, once per
    ``/clock`` tick in lock-step (the follower, the coordinator, a vehicle's own controller).
    :meth:`declare_control` declares the parameters they share and applies the live ones;
    a subclass has ``on_timer`` (the free-running step) and keeps its timer in ``timer``."""

    def declare_control(self, time_origin_use=''):
        """``rate_hz``, ``diagnostics_period``, ``lockstep``, ``dt`` and ``time_origin``
        (``time_origin_use``: what ``t = 0`` is for, in its description)."""
        from coord_ros.nodes.params import declare
        self.rate = declare(self, 'rate_hz', 100.0, 'control rate [Hz] (free-running)',
                            low=0.1, high=10000.0)
        self.diag_period = declare(self, 'diagnostics_period', 1.0, 'seconds between '
                                   'diagnostics (and on every status change)', low=0.0)
        self.lockstep = declare(self, 'lockstep', False, 'compute once per /clock tick (read '
                                'at configure; lock-step sets use_sim_time)')
        self.dt = declare(self, 'dt', 0.0, "lock-step period [s] (0: the scenario's dt; read "
                          'at configure)', low=0.0, high=10.0)
        self.at_configure({'lockstep': lambda v: setattr(self, 'lockstep', bool(v)),
                           'dt': lambda v: setattr(self, 'dt', float(v))})
        self.time_origin = declare(self, 'time_origin', 0.0, 'free-running: ROS time [s] of '
                                   f't = 0{time_origin_use}, read at activation (0: the '
                                   'moment of activation)', low=0.0)
        self.timer = None
        self.apply_live({
            'rate_hz': self._set_rate,
            'diagnostics_period': lambda v: setattr(self, 'diag_period', float(v)),
            'time_origin': lambda v: setattr(self, 'time_origin', float(v)),
        })

    def _set_rate(self, value):
        self.rate = float(value)
        self.timer = self.retime(self.timer, self.rate, self.on_timer)

    def _command_came(self):
        """Lock-step: a planner's command of a tick came (:mod:`coord_ros.nodes.commanded`);
        compute the tick if everything else of it is here (the subclass's
        ``_lockstep_try``)."""
        if self.active:
            self._lockstep_try()

    def send_safe(self, stamp):
        """Command every vehicle of this node its safe inputs ``clip(0, lb, ub)`` (stop; a
        constant-speed vehicle steers straight), stamped ``stamp``."""
        raise NotImplementedError

    def halt(self):
        """The stop command (:meth:`send_safe`), each command publisher then given up to
        0.2 s for its reliable readers to acknowledge it, so that it is delivered before the
        publisher (or the whole process) goes."""
        from rclpy.duration import Duration
        self.send_safe(self.get_clock().now().nanoseconds)
        for entity in self._owned or ():
            if isinstance(entity, Publisher) and entity.topic_name.endswith(
                    ('/cmd_vel', '/cmd_inputs')):
                entity.wait_for_all_acked(Duration(seconds=0.2))
        self.get_logger().info('stopping: the safe inputs commanded')
