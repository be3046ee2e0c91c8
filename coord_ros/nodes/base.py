"""What every coord node shares: the QoS of the step-critical topics and a node class whose
publishers and subscriptions carry no middleware-event handlers by default.

rclpy gives every publisher and subscription two event handlers (incompatible QoS, incompatible
type) that log a warning. Each handler is a waitable that every executor iteration adds to the
wait set and polls in Python; for the ~25 endpoints of a three-unicycle graph they took about a
third of a lock-step run's time (BENCHMARKS.md). Tools on the other end (``ros2 topic echo``,
``ros2 bag record``) still report an incompatible QoS on their side. Pass ``event_callbacks``
to get handlers for one endpoint.
"""
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

#: state, command, clock and constraint topics: reliable, deep enough for a burst of steps
STATE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class CoordNode(Node):
    """An rclpy ``Node`` whose endpoints have no default event handlers, and whose parameters
    are either read-only or applied live (:meth:`apply_live`)."""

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
                apply(param.value)
        return SetParametersResult(successful=True)

    def rate_timer(self, timer, rate, callback):
        """A timer at ``rate`` [Hz] replacing ``timer`` (None: none before; rate 0: none)."""
        if timer is not None:
            self.destroy_timer(timer)
        return self.create_timer(1.0 / rate, callback) if rate > 0 else None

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
