"""The planner commands a controller node hears: for every vehicle of its task whose nominal is
``nominal: topic``, the newest twist on that vehicle's ``nominal_cmd_vel``
(:mod:`coord_ros.core.commands`), kept with the time it arrived on the node's clock. The
distributed per-vehicle controller and the coordinator read them the same way."""
import math

from geometry_msgs.msg import Twist, TwistStamped

from coord_ros.core.commands import command_inputs, commanded, overlay
from coord_ros.nodes.base import LATEST_QOS, STATE_QOS
from coord_ros.nodes.conversions import MessageRejected, stamp_to_ns


def declare_command_parameters(node):
    """Declare ``nominal_timeout`` and ``nominal_stamped`` on a controller node; returns
    their values."""
    from coord_ros.nodes.params import declare
    timeout = declare(node, 'nominal_timeout', 0.5, 'a vehicle with nominal: topic whose '
                      'latest command is older than this [s] counts as commanded zero: its '
                      'robot stops', low=1e-3)
    stamped = declare(node, 'nominal_stamped', True, 'nominal_cmd_vel is a '
                      "geometry_msgs/TwistStamped (Jazzy's convention, Nav2's default); "
                      'false: a plain Twist (teleops)', read_only=True)
    return timeout, stamped


def declare_nominal_source(node):
    """Declare ``nominal_source`` on the node that controls a vehicle; its value, checked:
    ``topic`` makes the vehicle take its planner's commands whatever the scenario says
    (:func:`~coord_ros.core.commands.with_commands`, applied at configure), '' keeps the
    scenario's nominal."""
    from coord_ros.core.commands import TOPIC
    from coord_ros.core.errors import CoordError
    from coord_ros.nodes.params import declare
    source = declare(node, 'nominal_source', '', "'topic': this vehicle's nominal is its "
                     "planner's twist on nominal_cmd_vel, whatever the scenario says; '': the "
                     "scenario's (its partners' controllers read the scenario)", read_only=True)
    if source not in ('', TOPIC):
        raise CoordError(f"parameter nominal_source must be '' or '{TOPIC}', got {source!r}")
    return source


class CommandInputs:
    """Subscriptions to the ``nominal_cmd_vel`` of each commanded vehicle of ``task`` on
    ``node``: ``own`` (a vehicle id) on the node's relative ``nominal_cmd_vel`` (remappable,
    e.g. onto Nav2's ``cmd_vel_nav``), the others where each publishes it;
    ``stamped``: TwistStamped, else Twist."""

    def __init__(self, node, task, own=None, stamped=True, lockstep=False, on_tick=None,
                 only=None):
        """``lockstep``: a command is the one stamped with the tick (a player of recorded
        commands, ``coord bringup --lockstep --commands``, sends one per tick and vehicle),
        and a tick is computed only once every commanded vehicle's has come
        (:meth:`ready`); ``on_tick()`` is called when one comes. ``only``: hear these
        vehicles alone."""
        self.node, self.commands, self.lockstep, self.on_tick = node, {}, lockstep, on_tick
        self.vehicles = [v.id for v in task.vehicles
                         if commanded(v) and (only is None or v.id in only)]
        self.stale, self._ticks = [], {}
        if lockstep and not stamped and self.vehicles:
            from coord_ros.core.errors import CoordError
            raise CoordError('lock-step takes nominal_cmd_vel as TwistStamped (the stamp says '
                             'which tick a command is for): nominal_stamped must be true')
        kind = TwistStamped if stamped else Twist
        for vid in self.vehicles:
            name = 'nominal_cmd_vel' if vid == own else node.peer(vid, 'nominal_cmd_vel')
            node.create_subscription(kind, name, lambda msg, v=vid: self.on_command(v, msg),
                                     STATE_QOS if lockstep else LATEST_QOS)

    def __bool__(self):
        return bool(self.vehicles)

    def on_command(self, vid, msg):
        """A twist of ``vid``: kept with its arrival time; a non-finite one is refused (and
        counted by the node)."""
        twist = msg.twist if hasattr(msg, 'twist') else msg
        values = (twist.linear.x, twist.linear.y, twist.angular.z)
        if not all(math.isfinite(v) for v in values):
            return self.node.reject(f'nominal_cmd_vel of {vid}',
                                    MessageRejected('a non-finite value'))
        if self.lockstep:
            self._ticks.setdefault(stamp_to_ns(msg.header.stamp), {})[vid] = values
            if self.on_tick is not None:
                self.on_tick()
            return
        self.commands[vid] = (values, self.node.get_clock().now().nanoseconds * 1e-9)

    def ready(self, stamp_ns):
        """Lock-step: whether every commanded vehicle's command for the tick ``stamp_ns`` has
        come (always, free-running)."""
        return not self.lockstep or len(self._ticks.get(stamp_ns, ())) == len(self.vehicles)

    def nominal(self, u, task, P, stamp_ns, timeout):
        """``u`` (the task's nominal inputs at ``P``) with each commanded vehicle's newest
        command in, zero for one without a command within ``timeout`` [s] of ``stamp_ns``
        (those are :attr:`stale` after the call)."""
        u, self.stale = overlay(u, task, P, self._current(stamp_ns), stamp_ns * 1e-9, timeout)
        return u

    def inputs_of(self, vehicle, p, stamp_ns, timeout):
        """The inputs ``vehicle``'s newest command asks for at its state ``p``
        (:meth:`nominal` for one vehicle); None for a vehicle that takes no commands."""
        if vehicle.id not in self.vehicles or not commanded(vehicle):   # (a goal replaced it)
            return None
        inputs, stale = command_inputs(vehicle, p, self._current(stamp_ns).get(vehicle.id),
                                       stamp_ns * 1e-9, timeout)
        self.stale = [vehicle.id] if stale else []
        return inputs

    def _current(self, stamp_ns):
        """The commands to control with at ``stamp_ns``: the newest heard (free-running), or
        in lock-step those stamped with the tick (the older ones are then done)."""
        if not self.lockstep:
            return self.commands
        tick = self._ticks.get(stamp_ns, {})
        for old in [k for k in self._ticks if k <= stamp_ns]:
            del self._ticks[old]
        return {vid: (values, stamp_ns * 1e-9) for vid, values in tick.items()}


class GoalTopics:
    """Goals set during a run: a ``geometry_msgs/PoseStamped`` on a vehicle's ``goal_pose``
    (what RViz's and Foxglove's goal tools publish) calls ``apply(vid, (x, y))``, which sets
    it or raises :class:`~coord_ros.core.errors.CoordError` with the reason; for the
    vehicles this node ``reports`` on, the reason is logged and each keeps a latched
    ``goal_status`` (``action_msgs/GoalStatus``: EXECUTING, SUCCEEDED on :meth:`arrived`,
    ABORTED if refused). ``own``: the vehicle whose topics are the node's relative ones."""

    def __init__(self, node, vehicles, apply, reports, own=None):
        from action_msgs.msg import GoalStatus
        from geometry_msgs.msg import PoseStamped
        from coord_ros.nodes.base import LATCHED_QOS
        self.node, self.apply, self.accepted = node, apply, {}
        self._status = GoalStatus
        relative = lambda vid, topic: topic if vid == own else node.peer(vid, topic)  # noqa
        for vid in vehicles:
            node.create_subscription(PoseStamped, relative(vid, 'goal_pose'),
                                     lambda msg, v=vid: self.on_goal(v, msg), 10)
        self.pubs = {vid: node.create_publisher(GoalStatus, relative(vid, 'goal_status'),
                                                LATCHED_QOS) for vid in reports}

    def on_goal(self, vid, msg):
        from coord_ros.core.errors import CoordError
        p = msg.pose.position
        try:
            self.apply(vid, (p.x, p.y))
        except CoordError as exc:
            if vid in self.pubs:
                self.node.get_logger().error(f'goal refused: {exc}')
                self._publish(vid, self._status.STATUS_ABORTED, msg.header.stamp)
            return
        if vid in self.pubs:
            self.node.get_logger().info(f'goal of {vid} accepted: [{p.x:g}, {p.y:g}]')
            self.accepted[vid] = self.node.get_clock().now().to_msg()
            self._publish(vid, self._status.STATUS_EXECUTING)

    def arrived(self, vid):
        """``vid`` has reached the goal set over ``goal_pose`` (SUCCEEDED)."""
        if vid in self.accepted:
            self._publish(vid, self._status.STATUS_SUCCEEDED)

    def _publish(self, vid, status, stamp=None):
        msg = self._status(status=status)
        if stamp is not None:
            msg.goal_info.stamp = stamp
        elif vid in self.accepted:
            msg.goal_info.stamp = self.accepted[vid]
        self.pubs[vid].publish(msg)
