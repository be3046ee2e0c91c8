"""The ``main`` of every node executable (the Jazzy demo-node pattern), in one place.

Bad parameters or a bad scenario end the process with a one-line message and exit code 2,
never a traceback; Ctrl-C ends it cleanly with 0 (also when the signal comes twice, as under
``ros2 launch`` in a terminal: the terminal's and launch's own). Spins with
:class:`LeanExecutor`.
"""
import signal
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from coord_ros.core.errors import CoordError
from coord_ros.nodes.executor import LeanExecutor


def run_node(factory, label, args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node, executor=LeanExecutor())
    except (CoordError, ParameterException, ValueError) as exc:
        print(f'{label}: error: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # a second Ctrl-C (the terminal's after launch's, or the other way round) must not
        # interrupt the clean-up with a traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
