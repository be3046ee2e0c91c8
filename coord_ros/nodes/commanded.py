"""The planner commands a controller node hears: for every vehicle of its task whose nominal is
``nominal: topic``, the newest twist on that vehicle's ``nominal_cmd_vel``
(:mod:`coord_ros.core.commands`), kept with the time it arrived on the node's clock. The
distributed per-vehicle controller and the coordinator read them the same way."""
import math

from geometry_msgs.msg import Twist, TwistStamped

from coord_ros.core.commands import commanded, overlay
from coord_ros.nodes.base import LATEST_QOS
from coord_ros.nodes.conversions import MessageRejected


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


class CommandInputs:
    """Subscriptions to the ``nominal_cmd_vel`` of each commanded vehicle of ``task`` on
    ``node``: ``own`` (a vehicle id) on the node's relative ``nominal_cmd_vel`` (remappable,
    e.g. onto Nav2's ``cmd_vel_nav``), the others where each publishes it;
    ``stamped``: TwistStamped, else Twist."""

    def __init__(self, node, task, own=None, stamped=True):
        self.node, self.commands = node, {}
        self.vehicles = [v.id for v in task.vehicles if commanded(v)]
        self.stale = []
        kind = TwistStamped if stamped else Twist
        for vid in self.vehicles:
            name = 'nominal_cmd_vel' if vid == own else node.peer(vid, 'nominal_cmd_vel')
            node.create_subscription(kind, name, lambda msg, v=vid: self.on_command(v, msg),
                                     LATEST_QOS)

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
        self.commands[vid] = (values, self.node.get_clock().now().nanoseconds * 1e-9)

    def nominal(self, u, task, P, stamp_ns, timeout):
        """``u`` (the task's nominal inputs at ``P``) with each commanded vehicle's newest
        command in, zero for one without a command within ``timeout`` [s] of ``stamp_ns``
        (those are :attr:`stale` after the call)."""
        u, self.stale = overlay(u, task, P, self.commands, stamp_ns * 1e-9, timeout)
        return u
