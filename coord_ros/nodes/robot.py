"""``robot_node``: one robot's nodes in one process, on one executor, the way a robot's own
computer runs them: its vehicle node and its controller (the follower of a leader-follower
tree).

    ros2 run coord_ros robot_node vehicle follower --ros-args -r __ns:=/u3 \\
        --params-file params.yaml

The positional arguments name the node kinds to build (``vehicle``, ``follower``...; default
``vehicle follower``), each under its own name (``/u3/vehicle``, ``/u3/follower``) in the one
namespace given by ``-r __ns:=``; a params file's entries apply to each node by its full name.
``coord bringup`` (processes mode) and the launch file start one of these per vehicle.
"""
import sys

from coord_ros.nodes.kinds import KINDS, node_class

#: what ``robot_node`` builds when no kinds are named
DEFAULT_KINDS = ('vehicle', 'follower')


def kinds_of(argv):
    """The node kinds named before ``--ros-args`` (``-h``/``--help`` aside); raises
    ``ValueError`` for an unknown or repeated one."""
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else list(argv)
    kinds = [a for a in own if not a.startswith('-')]
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f'unknown node kind {k!r} (one of {", ".join(KINDS)})')
    if len(set(kinds)) != len(kinds):
        raise ValueError(f'each node kind once: {" ".join(kinds)}')
    return tuple(kinds) or DEFAULT_KINDS


def main(args=None):
    from coord_ros.nodes.entry import run_nodes
    argv = sys.argv[1:] if args is None else list(args)
    try:
        kinds = kinds_of(argv)
    except ValueError as exc:
        print(f'robot_node: error: {exc}', file=sys.stderr)
        return 2
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    help_args = [a for a in argv if a in ('-h', '--help')]
    return run_nodes([node_class(k) for k in kinds], 'robot_node',
                     None if args is None else help_args + ros_args,
                     usage_args=' [KIND ...]')


if __name__ == '__main__':
    sys.exit(main())
