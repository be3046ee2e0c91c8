"""The ``main`` of every node executable (the Jazzy demo-node pattern), in one place.

Bad parameters or a bad scenario end the process with a one-line message and exit code 2,
never a traceback. SIGINT or SIGTERM (a terminal's Ctrl-C, ``kill PID``, ``timeout``, a
supervisor) ends it cleanly, without a traceback, with 130 or 143 (0 under ``ros2 launch``:
:data:`coord_ros.stopping.SIGNAL_EXIT_ENV`), also when the signal comes twice (as under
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
from coord_ros.stopping import exit_code, SIGNALS


def run_node(factory, label, args=None):
    came = []

    def note(signum, frame):        # rclpy's handler shuts the context down, then calls this
        came.append(signum)
    previous = {s: signal.signal(s, note) for s in SIGNALS}
    rclpy.init(args=args)
    node = None
    try:
        if not came:                 # (a signal before rclpy's handler was in place)
            node = factory()
        if not came:
            rclpy.spin(node, executor=LeanExecutor())
    except (CoordError, ParameterException, ValueError) as exc:
        if not came:
            print(f'{label}: error: {exc}', file=sys.stderr)
            return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not came:                 # else: the context was shut down under the start
            raise
    finally:
        # a second Ctrl-C (the terminal's after launch's, or the other way round) must not
        # interrupt the clean-up with a traceback
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        if args is not None:                     # called from Python, not as a process
            for s, handler in previous.items():
                signal.signal(s, handler)
    return exit_code(came[0]) if came else 0
