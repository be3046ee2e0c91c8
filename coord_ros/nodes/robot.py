"""``robot_node``: one robot's nodes in one process, on one executor, the way a robot's own
computer runs them: its vehicle node and its controller (the follower of a leader-follower
tree).

    ros2 run coord_ros robot_node vehicle follower --ros-args -r __ns:=/u3 \\
        --params-file params.yaml

The positional arguments name the node kinds to build (``vehicle``, ``follower``...; default
``vehicle follower``), each under its own name (``/u3/vehicle``, ``/u3/follower``) in the one
namespace given by ``-r __ns:=``; a params file's entries apply to each node by its full name.
``--executor lean|single|events|multi`` chooses the executor (default ``lean``; BENCHMARKS.md
compares them).
``coord bringup`` (processes mode) and the launch file start one of these per vehicle.
"""
import sys

from coord_ros.nodes.kinds import EXECUTORS, KINDS, node_class

#: what ``robot_node`` builds when no kinds are named
DEFAULT_KINDS = ('vehicle', 'follower')


def own_arguments(argv):
    """``(kinds, executor)`` from the arguments before ``--ros-args`` (``-h``/``--help``
    aside); raises ``ValueError`` for an unknown or repeated kind or executor."""
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else list(argv)
    own = [a for a in own if a not in ('-h', '--help')]
    executor = EXECUTORS[0]
    if '--executor' in own:
        i = own.index('--executor')
        executor = own[i + 1] if i + 1 < len(own) else ''
        del own[i:i + 2]
        if executor not in EXECUTORS:
            raise ValueError(f'--executor {executor!r}: one of {", ".join(EXECUTORS)}')
    for k in own:
        if k not in KINDS:
            raise ValueError(f'unknown node kind {k!r} (one of {", ".join(KINDS)})')
    if len(set(own)) != len(own):
        raise ValueError(f'each node kind once: {" ".join(own)}')
    return tuple(own) or DEFAULT_KINDS, executor


def main(args=None):
    from coord_ros.nodes.entry import run_nodes
    argv = sys.argv[1:] if args is None else list(args)
    try:
        kinds, executor = own_arguments(argv)
    except ValueError as exc:
        print(f'robot_node: error: {exc}', file=sys.stderr)
        return 2
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    help_args = [a for a in argv if a in ('-h', '--help')]
    return run_nodes([node_class(k) for k in kinds], 'robot_node',
                     None if args is None else help_args + ros_args,
                     usage_args=f' [KIND ...] [--executor {"|".join(EXECUTORS)}]',
                     executor=executor)


if __name__ == '__main__':
    sys.exit(main())
