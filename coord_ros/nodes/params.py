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
