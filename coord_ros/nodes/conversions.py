"""Messages <-> core arrays, with the validation every node applies to what it receives.

Conventions (documented in the README):

* ``<vehicle>/state`` is a ``sensor_msgs/JointState``: ``name`` = the model's state names,
  ``position`` = the state, ``velocity`` = the velocity ``p'`` the vehicle applies from this
  instant on (empty in a position-only update, see lock-step), ``header.stamp`` = the state's time.
* ``<vehicle>/cmd_vel`` is a ``geometry_msgs/TwistStamped`` for a model driven along its
  heading with a turn rate (:attr:`~coord_ros.core.models.planar.PlanarMotion.takes_twist`:
  unicycle ``linear.x = v``, ``angular.z = omega``; constant-speed ``angular.z``; a generic
  model of that form); ``<vehicle>/cmd_inputs`` is a
  ``sensor_msgs/JointState`` with ``name`` = the model's input names and ``position`` = inputs,
  for every model (the car's ``v, steer_rate``, generic models).
"""
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState
try:
    from tf2_msgs.msg import TFMessage
except ImportError:         # the PyPI wheels lack tf2_msgs; a sourced ROS 2 install has it
    #: ``tf2_msgs/TFMessage``, or None where it is not importable: ``/tf`` is published only
    #: where it is
    TFMessage = None

from coord_ros.core.angles import wrap
from coord_ros.core.models.planar import heading_index


class MessageRejected(ValueError):
    """A received message is malformed (wrong size, names, non-finite values)."""


def stamp_to_ns(stamp):
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns):
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def state_message(model, p, pdot, stamp_ns, frame_id):
    """The ``state`` JointState of a vehicle (``pdot=None`` for a position-only update). A
    heading (:func:`heading_index`) goes out wrapped to (-pi, pi], as a viewer expects; the core
    keeps its continuous angle, and every consumer uses headings through sines, cosines and
    wrapped differences (``coord_ros.bag.read_states`` unwraps a recorded one)."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = list(model.state_names)
    position = [float(v) for v in p]
    k = heading_index(model)
    if k is not None:
        if not -math.pi < position[k] <= math.pi:      # in range: the very same float
            position[k] = wrap(position[k])
    msg.position = position
    msg.velocity = [] if pdot is None else [float(v) for v in pdot]
    return msg


def _named_vector(msg, names, what, kind):
    """``msg.position`` as a finite array matching ``names`` (``msg.name`` may be empty)."""
    if len(msg.position) != len(names):
        raise MessageRejected(f'{what} has {len(msg.position)} values, the {kind} model has '
                              f'{len(names)} ({", ".join(names)})')
    if msg.name and list(msg.name) != list(names):
        raise MessageRejected(f'{what} names {list(msg.name)} differ from the model names '
                              f'{list(names)}')
    values = np.array(msg.position, dtype=float)
    if not np.all(np.isfinite(values)):
        raise MessageRejected(f'{what} has a non-finite value')
    return values


def read_state(msg, model):
    """``(p, pdot or None, stamp_ns)`` from a ``state`` message, or :class:`MessageRejected`."""
    n = model.n_states
    p = _named_vector(msg, model.state_names, 'state', model.kind)
    pdot = None
    if len(msg.velocity):
        if len(msg.velocity) != n:
            raise MessageRejected(f'state has {len(msg.velocity)} velocities, expected {n}')
        pdot = np.array(msg.velocity, dtype=float)
        if not np.all(np.isfinite(pdot)):
            raise MessageRejected('state has a non-finite velocity')
    return p, pdot, stamp_to_ns(msg.header.stamp)


def planar_pose(model, p, pose, position='position', orientation='orientation'):
    """Fill a ``geometry_msgs/Pose`` (or, with ``translation``/``rotation``, a ``Transform``)
    with a vehicle's planar pose (x, y and, when it has one, its heading as a yaw
    quaternion); returns the heading (0 without one)."""
    k = heading_index(model)
    th = 0.0 if k is None else p[k]
    where, turn = getattr(pose, position), getattr(pose, orientation)
    where.x = float(p[model.index('x')])
    where.y = float(p[model.index('y')])
    turn.z = math.sin(th / 2.0)
    turn.w = math.cos(th / 2.0)
    return th


def pose_message(model, p, stamp_ns, frame_id):
    """``geometry_msgs/PoseStamped`` of a vehicle (RViz's Pose display, no TF needed)."""
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    planar_pose(model, p, msg.pose)
    return msg


def transform_message(model, p, stamp_ns, frame_id, child_frame_id):
    """``tf2_msgs/TFMessage`` with one transform ``frame_id -> child_frame_id`` (``map ->
    <id>/base_link``): the vehicle's planar pose."""
    from geometry_msgs.msg import TransformStamped
    t = TransformStamped()
    t.header.stamp = ns_to_stamp(stamp_ns)
    t.header.frame_id = frame_id
    t.child_frame_id = child_frame_id
    planar_pose(model, p, t.transform, 'translation', 'rotation')
    return TFMessage(transforms=[t])


def odometry_message(model, p, pdot, stamp_ns, frame_id, child_frame_id):
    """``nav_msgs/Odometry`` for RViz/Foxglove: planar pose and body-frame twist."""
    msg = Odometry()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    ix, iy = model.index('x'), model.index('y')
    th = planar_pose(model, p, msg.pose.pose)
    if pdot is not None:
        c, s = math.cos(th), math.sin(th)
        msg.twist.twist.linear.x = float(c * pdot[ix] + s * pdot[iy])
        msg.twist.twist.linear.y = float(-s * pdot[ix] + c * pdot[iy])
        k = heading_index(model)
        if k is not None:
            msg.twist.twist.angular.z = float(pdot[k])
    return msg


def check_odometry_model(model, vid):
    """Raise :class:`CoordError` with the reason when ``model`` cannot be read from Odometry:
    its whole state must be a planar pose ``(x, y, heading)`` and it must take ``cmd_vel``
    (:func:`has_twist_command`)."""
    if not (has_twist_command(model) and model.n_states == 3):
        from coord_ros.core.errors import CoordError
        raise CoordError(
            f'state_source odometry: {vid} is a {model.kind} model with state '
            f'({", ".join(model.state_names)}); nav_msgs/Odometry carries a planar pose '
            f'(x, y, heading) only, and real robots take cmd_vel: use a model whose state is '
            'that pose and which is driven along its heading at a turn rate (unicycle, '
            'constant_speed), or state_source coord with a vehicle_node that publishes the '
            'whole state')


def read_odometry(msg, model):
    """``(p, pdot, stamp_ns)`` of a planar model from ``nav_msgs/Odometry`` (REP 105: pose in
    ``header.frame_id``, twist in the body frame ``child_frame_id``), or
    :class:`MessageRejected`."""
    pos, q = msg.pose.pose.position, msg.pose.pose.orientation
    tw = msg.twist.twist
    values = (pos.x, pos.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.linear.y, tw.angular.z)
    if not all(math.isfinite(v) for v in values):
        raise MessageRejected('odometry has a non-finite value')
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if norm < 1e-9:
        raise MessageRejected('odometry has a zero quaternion')
    th = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    c, s = math.cos(th), math.sin(th)
    motion = model.planar_motion()
    p, pdot = np.zeros(3), np.zeros(3)
    p[[motion.x, motion.y, motion.heading]] = pos.x, pos.y, th
    pdot[[motion.x, motion.y, motion.heading]] = (c * tw.linear.x - s * tw.linear.y,
                                                  s * tw.linear.x + c * tw.linear.y,
                                                  tw.angular.z)
    return p, pdot, stamp_to_ns(msg.header.stamp)


def inputs_message(model, u, stamp_ns):
    """The generic command: ``cmd_inputs`` JointState with the model's input names."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(model.input_names)
    msg.position = [float(v) for v in u]
    return msg


def read_inputs(msg, model):
    """``(u, stamp_ns)`` from a ``cmd_inputs`` message, or :class:`MessageRejected`."""
    return (_named_vector(msg, model.input_names, 'command', model.kind),
            stamp_to_ns(msg.header.stamp))


def has_twist_command(model):
    """Whether the model takes the conventional ``cmd_vel``: it is driven along its heading
    at a turn rate (:attr:`~coord_ros.core.models.planar.PlanarMotion.takes_twist`)."""
    motion = model.planar_motion()
    return motion is not None and motion.takes_twist


def twist_message(model, u, stamp_ns, frame_id='', stamped=True):
    """``cmd_vel``: a ``TwistStamped`` in the body frame ``frame_id`` (REP 105; Jazzy's
    convention), or with ``stamped=False`` a plain ``Twist`` (teleop, many robot drivers);
    ``u`` None: a zero twist (stand still, whatever the model)."""
    twist = Twist()
    if u is not None:
        twist.linear.x, twist.angular.z = model.planar_motion().body_twist(u)
    if not stamped:
        return twist
    msg = TwistStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.twist = twist
    return msg


def read_twist(msg, model):
    """``(u, stamp_ns)`` from a ``cmd_vel`` TwistStamped, or :class:`MessageRejected`."""
    t = msg.twist
    values = [t.linear.x, t.angular.z]
    if not all(math.isfinite(v) for v in values):
        raise MessageRejected('cmd_vel has a non-finite value')
    u = model.planar_motion().inputs_for(model.n_inputs, None, t.linear.x, 0.0, t.angular.z)
    return u, stamp_to_ns(msg.header.stamp)
