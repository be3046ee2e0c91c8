"""Declaring parameters with descriptors (so ``ros2 param describe`` explains them)."""
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor


def declare(node, name, default, description, *, array_of=None, low=None, high=None,
            read_only=False):
    """Declare one parameter and return its value.

    ``array_of`` (``float`` or ``str``) declares an array parameter; ``low``/``high`` give a
    floating-point range that ``ros2 param set`` is checked against.
    """
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(low if low is not None else -1e300),
            to_value=float(high if high is not None else 1e300), step=0.0)]
    if array_of is str and not default:
        # an empty array has no type; [''] is a typed string array that `ros2 param dump`
        # writes and loads back (a "not set" one would be dumped as null, which does not
        # load); empty entries mean nothing
        value = node.declare_parameter(name, [''], desc).value
        return [v for v in value if v]
    if array_of is not None and not default:
        # an empty array has no type: declare it "not set" (readable by the parameter
        # services, shown by ros2 param get as not set) unless given
        desc.dynamic_typing = True
        value = node.declare_parameter(name, None, desc).value
        if value is None:
            return []
        if not isinstance(value, (list, tuple)) and not hasattr(value, 'tolist'):
            raise ValueError(f'parameter {name} must be an array')
        return list(value)
    return node.declare_parameter(name, default, desc).value


def frame(value, name='frame_id'):
    """A frame id as given, refused when empty (messages would go out in no frame)."""
    text = str(value).strip()
    if not text:
        raise ValueError(f'{name} must not be empty (a frame such as map, odom or '
                         '<id>/base_link)')
    return text


def declare_robot_interface(node, partners="each partner's /<id>/odom"):
    """``state_source`` and ``cmd_vel_stamped`` of a node that controls a robot: where its
    states come from (``coord``: the vehicles' JointState state topics; ``odometry``: any
    robot's nav_msgs/Odometry, its own ``odom`` and ``partners``'), and whether its
    ``cmd_vel`` is a TwistStamped. Returns both, checked."""
    from coord_ros.core.errors import CoordError
    source = declare(node, 'state_source', 'coord', "where states come from: 'coord' (the "
                     "vehicles' state topics, JointState) or 'odometry' (any robot's "
                     f'nav_msgs/Odometry: its own odom and {partners}; remap them to a '
                     "robot's topics)", read_only=True)
    if source not in ('coord', 'odometry'):
        raise CoordError("parameter state_source must be 'coord' or 'odometry', got "
                         f'{source!r}')
    stamped = declare(node, 'cmd_vel_stamped', True, 'cmd_vel as geometry_msgs/TwistStamped '
                      "(true, Jazzy's convention) or plain geometry_msgs/Twist (false: "
                      'teleop, many drivers)', read_only=True)
    return source, stamped
