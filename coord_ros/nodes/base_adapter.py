"""``base_adapter``: a real robot's base in the place of the simulated vehicle.

It is the vehicle of its robot (``/<id>/vehicle``, the same lifecycle, parameters, ``state``,
``cmd_vel``/``cmd_inputs`` and ``/diagnostics`` as ``vehicle_node``), so that the robot's
controller, the operator (``coord run``), the monitor and the recorder see no difference; but
instead of integrating a model it reads the base:

* ``base/odom`` (``nav_msgs/Odometry``, best effort: reliable and sensor-data publishers both
  match) is the robot's pose in its odometry frame, placed in the task's map frame
  (:mod:`coord_ros.core.frames`) and published as ``state`` at once (and, while someone
  reads them, ``pose`` and ``/tf``, as the simulated vehicle does), stamped with the
  odometry's own stamp (the receipt time where a base leaves it zero). The odometry frame's
  origin is ``odom_origin`` (the map pose of the frame), or, empty (the default), the
  first odometry after the node is first configured is taken to be the vehicle's
  ``initial_state``: place the robot there before its first run. The origin is kept for
  every later run of the process, which starts where the robot stands.
* ``base/cmd_vel`` (``geometry_msgs/TwistStamped`` in the body frame, or ``Twist`` with
  ``cmd_vel_stamped: false``) carries the input it holds to the base at ``rate_hz``, a steady
  stream for bases with a command timeout of their own: the controller's newest command
  (clipped to the bounds); the safe input once no command came for ``cmd_timeout`` (stop; a
  constant-speed vehicle steers straight); a zero twist (stand still) while no odometry came
  for ``odom_timeout`` (reported ERROR; no ``state`` goes out then, so its partners'
  controllers see it stale), and when the node is deactivated, cleaned up or its process
  ends. A root with ``reference`` formulas drives by them, as the simulated one.

Remap ``base/odom`` and ``base/cmd_vel`` onto the base driver's topics (``coord robot ID
SCENARIO --base`` does: ``/odom`` and ``/cmd_vel`` by default). The base's odometry carries a
planar pose: models whose state is that pose and which take ``cmd_vel`` (unicycle,
constant-speed, a generic model of that form); others are refused at configure with the
reason, and so is lock-step (a real base moves in its own time: run the task free-running).
Its driver's own command timeout stops it if this process is killed outright.
"""
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry

from coord_ros.core.errors import CoordError
from coord_ros.core.frames import anchor, PlanarFrame
from coord_ros.nodes import conversions as cv
from coord_ros.nodes.base import SENSOR_QOS, STATE_QOS
from coord_ros.nodes.entry import run_node
from coord_ros.nodes.params import declare
from coord_ros.nodes.vehicle_node import VehicleNode

#: with no odometry for this long [s] the base is stopped and the robot reported unseen
ODOM_TIMEOUT = 0.5


class BaseAdapterNode(VehicleNode):
    """A real base as a vehicle: odometry in as ``state``, commands out to the base."""

    publishes_odom = False

    def declare_more(self):
        self.cmd_vel_stamped = declare(
            self, 'cmd_vel_stamped', True, "the base's command on base/cmd_vel as "
            "TwistStamped (Jazzy's convention); false: a plain Twist (most drivers, Gazebo's "
            'diff drive)', read_only=True)
        origin = declare(self, 'odom_origin', [], 'map pose [x, y, heading] of the '
                         "base's odometry frame; empty: the first odometry after the first "
                         'configure is the initial_state (place the robot there)',
                         array_of=float, read_only=True)
        if origin and len(origin) != 3:
            raise CoordError(f'odom_origin needs 3 numbers (x, y, heading) or none, got '
                             f'{len(origin)}')
        try:
            self.origin = PlanarFrame(*origin) if origin else None
        except ValueError as exc:
            raise CoordError(f'odom_origin: {exc}') from None
        self.odom_timeout = declare(self, 'odom_timeout', ODOM_TIMEOUT, 'without odometry '
                                    'for this long [s] the base is commanded to stand still '
                                    'and no state goes out', low=1e-3, high=3600.0)
        self.apply_live({'odom_timeout': lambda v: setattr(self, 'odom_timeout', float(v))})

    # lifecycle -----------------------------------------------------------------------------
    def setup(self):
        if self.lockstep:
            raise CoordError(f'{self.vid} is a real base, which moves in its own time: '
                             'lock-step is for simulated vehicles (run the task '
                             'free-running: coord run without --lockstep)')
        cv.check_odometry_model(self.model, self.vid)
        motion = self.model.planar_motion()
        self.xyh = (motion.x, motion.y, motion.heading)
        super().setup()
        self.pub_base = self.create_publisher(TwistStamped if self.cmd_vel_stamped else Twist,
                                              'base/cmd_vel', STATE_QOS)
        self.create_subscription(Odometry, 'base/odom', self.on_odometry, SENSOR_QOS)
        self.odom_ns = None           # when the last odometry came (this node's clock)
        self.blind = False            # no odometry for odom_timeout: the base stands still

    def start(self):
        self.t0_ns = self.last_ns = self.last_cmd_ns = None
        self.timer = self.rate_timer(None, self.rate, self.on_timer)

    def hold(self):
        self.timer = self.stop_timer(self.timer)
        self.u = self.safe_u.copy()
        self.send(None, self.get_clock().now().nanoseconds)

    def halt(self):
        """The base commanded to stand still, given up to 0.2 s to acknowledge it, before
        the publisher (or the process) goes."""
        from rclpy.duration import Duration
        self.send(None, self.get_clock().now().nanoseconds)
        self.pub_base.wait_for_all_acked(Duration(seconds=0.2))

    # the base ------------------------------------------------------------------------------
    def on_odometry(self, msg):
        """The base's pose: in the map frame, published as ``state`` (while active)."""
        try:
            q, qdot, stamp = cv.read_odometry(msg, self.model)
        except cv.MessageRejected as exc:
            return self.reject('odometry', exc)
        now = self.get_clock().now().nanoseconds
        if self.origin is None:
            self.origin = anchor(q, self.p, self.xyh)
            self.get_logger().info(
                f'odometry frame placed at ({self.origin.x:.3f}, {self.origin.y:.3f}, '
                f'{self.origin.theta:.3f}) in {self.frame_id}: the robot stands at its '
                'initial state')
        self.p, pdot = self.origin.to_map(q, qdot, self.xyh)
        self.odom_ns = now
        if self.blind:
            self.blind = False
            self.get_logger().info('odometry again')
            self._report(DiagnosticStatus.OK, 'odometry again')
        if self.active:
            self._publish(None, self.p, None, stamp=stamp or now, pdot=pdot)

    def on_timer(self):
        now = self.get_clock().now().nanoseconds
        judged, _ = self._tick(now)
        if self.odom_ns is None or now - self.odom_ns > self.odom_timeout * 1e9:
            if not self.blind:
                self.blind = True
                seen = ('none yet' if self.odom_ns is None
                        else f'the last {(now - self.odom_ns) * 1e-9:.3f} s ago')
                message = (f'no odometry on {self.resolve_topic_name("base/odom")} for '
                           f'{self.odom_timeout:g} s ({seen}): the base stands still')
                self.get_logger().error(message)
                self._report(DiagnosticStatus.ERROR, message)
            return self.send(None, now)
        self.choose_input(now, judged)
        self.send(self.u, now)

    def send(self, u, stamp):
        """``u`` to the base, as its twist in the body frame; ``None``: a zero twist (stand
        still, whatever the model: a constant-speed one's safe input still drives)."""
        self.pub_base.publish(cv.twist_message(self.model, u, stamp, self.child_frame_id,
                                               self.cmd_vel_stamped))


def main(args=None):
    return run_node(BaseAdapterNode, 'base_adapter', args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
