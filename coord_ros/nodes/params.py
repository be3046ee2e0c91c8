"""Declaring parameters with descriptors (so ``ros2 param describe`` explains them)."""
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.parameter import Parameter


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
    if array_of is not None:
        ptype = (Parameter.Type.DOUBLE_ARRAY if array_of is float
                 else Parameter.Type.STRING_ARRAY)
        if default:
            return node.declare_parameter(name, default, desc).value
        return node.declare_parameter(name, ptype, desc).value or []
    return node.declare_parameter(name, default, desc).value
