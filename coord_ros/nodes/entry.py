"""The ``main`` of every node executable (the Jazzy demo-node pattern), in one place.

Bad parameters or a bad scenario end the process with a one-line message and exit code 2,
never a traceback. SIGINT or SIGTERM (a terminal's Ctrl-C, ``kill PID``, ``timeout``, a
supervisor) ends it cleanly within a fraction of a second, its robots sent their stop
command first, without a traceback, with 130 or 143 (0 under ``ros2 launch``:
:data:`coord_ros.stopping.SIGNAL_EXIT_ENV`), also when the signal comes twice (as under
``ros2 launch`` in a terminal: the terminal's and launch's own). Spins with
:class:`~coord_ros.nodes.executor.LeanExecutor` by default.
"""
import signal
import sys
import textwrap
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from coord_ros.core.errors import CoordError
from coord_ros.helptext import plain, summary
from coord_ros.nodes.executor import make_executor, spin
from coord_ros.nodes.kinds import EXECUTORS
from coord_ros.stopping import exit_now, SIGNALS, Stopping


def wants_help(argv):
    """``-h``/``--help`` among the arguments before ``--ros-args``."""
    argv = list(argv)
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    return any(a in ('-h', '--help') for a in own)


def print_help(factories, label, usage_args=''):
    """The executable's usage and every parameter each of its nodes declares (type, default,
    read-only or live, description), from nodes built unconfigured in a context of their
    own."""
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--log-level', 'error'], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        print(f'usage: ros2 run coord_ros {label}{usage_args} [--ros-args [-r __ns:=/ID] '
              '[-p NAME:=VALUE ...] [--params-file FILE]]')
        for factory in factories:
            _print_parameters(factory, context)
    except BrokenPipeError:            # `... --help | head`: the reader went away
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    finally:
        rclpy.shutdown(context=context)
    return 0


def _print_parameters(factory, context):
    from rclpy.parameter import Parameter
    node = factory(context=context, parameter_overrides=[Parameter('autostart', value=False)])
    try:
        doc = summary(sys.modules[factory.__module__].__doc__)
        print(f'\n{node.get_fully_qualified_name()}: {doc}\n\nparameters:')
        for name in sorted(node.list_parameters([], 0).names):
            if name == 'use_sim_time':
                continue
            param, desc = node.get_parameter(name), node.describe_parameter(name)
            kind = param.type_.name.lower().replace('_', ' ')
            access = 'read-only' if desc.read_only else 'live'
            default = True if name == 'autostart' else param.value    # (overridden here)
            print(f'  {name} ({kind}, {access}; default {default!r})')
            print(textwrap.fill(plain(desc.description), width=96, initial_indent=' ' * 6,
                                subsequent_indent=' ' * 6))
    finally:
        node.destroy_node()


#: seconds a node process's clean-up (the stop commands, the nodes destroyed, the middleware
#: shut down; well under a second) may take before the process ends anyway, saying so: a
#: middleware that hangs while it shuts down must not leave a robot process that no Ctrl-C
#: ends (its stop commands went out first)
TEARDOWN_LIMIT = 10.0
#: seconds after that for a hang that holds the interpreter's lock (a C call that never
#: returns, which no Python thread can interrupt): faulthandler's own thread, which needs no
#: lock, prints every thread's stack (where it hung) and ends the process with exit code 1
TEARDOWN_GRACE = 5.0


class _TeardownWatchdog:
    """Ends the process with ``code()`` after :data:`TEARDOWN_LIMIT` seconds, saying so in
    one line; failing that (the interpreter's lock held), faulthandler ends it
    :data:`TEARDOWN_GRACE` seconds later with the stacks. :meth:`cancel` once the clean-up
    is done."""

    def __init__(self, label, code):
        import faulthandler

        def expire():
            print(f'{label}: the clean-up did not finish within {TEARDOWN_LIMIT:g} s (the '
                  'middleware hung while shutting down); exiting', file=sys.stderr)
            exit_now(code())
        self._timer = threading.Timer(TEARDOWN_LIMIT, expire)
        self._timer.daemon = True
        self._timer.start()
        faulthandler.dump_traceback_later(TEARDOWN_LIMIT + TEARDOWN_GRACE, exit=True)

    def cancel(self):
        import faulthandler
        self._timer.cancel()
        faulthandler.cancel_dump_traceback_later()


def run_node(factory, label, args=None):
    """The ``main`` of a one-node executable."""
    return run_nodes([factory], label, args)


def run_nodes(factories, label, args=None, usage_args='', executor=EXECUTORS[0]):
    """Build one node per factory in this process and spin them all on one executor (one
    robot's vehicle and its controller: ``robot_node``), of kind ``executor``
    (:func:`~coord_ros.nodes.executor.make_executor`).

    SIGINT and SIGTERM are handled here, not by rclpy (whose handler shuts the context down
    at once, after which nothing can be published): the spin ends, every node that commands
    a vehicle sends its stop command (:meth:`~coord_ros.nodes.base.ManagedNode.halt`) while
    the middleware is still up, the nodes are destroyed, and a process ends at once, without
    the interpreter's teardown (about 0.5 s of CPU for an idle robot process: twenty of them
    at once took 3-4 s on two cores, and a launch escalated to SIGTERM)."""
    if wants_help(sys.argv if args is None else ['', *args]):
        return print_help(factories, label, usage_args)
    stop = Stopping(label, interrupt=False).install()
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    nodes = []
    code = 0
    try:
        for factory in factories:
            if not stop.stopped:     # a signal while an earlier node was being built
                nodes.append(factory())
        if not stop.stopped:
            chosen = make_executor(executor)
            for node in nodes:
                chosen.add_node(node)
            spin(chosen, stop)
    except (CoordError, ParameterException, ValueError) as exc:
        if not stop.stopped:
            print(f'{label}: error: {exc}', file=sys.stderr)
            code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not stop.stopped:         # else: the context was shut down under the start
            raise
    finally:
        # a second Ctrl-C (the terminal's after launch's, or the other way round) must not
        # interrupt the clean-up with a traceback
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        watchdog = _TeardownWatchdog(label, lambda: stop.code(code))
        halt(nodes)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
        if args is not None:                     # called from Python, not as a process
            stop.restore()
    code = stop.code(code)
    if args is None:             # a process: nothing is left to write, skip the teardown
        exit_now(code)
    return code


def halt(nodes):
    """Every node that commands a vehicle sends its stop command (the safe inputs), if the
    middleware is still up and the node is configured (one taken back to unconfigured at the
    end of a run sent it then): what a robot receives when its controller's process ends."""
    for node in nodes:
        try:
            if node.context.ok() and getattr(node, 'configured', True):
                getattr(node, 'halt', lambda: None)()
        except Exception as exc:                 # a node half built or already released
            print(f'{node.get_name()}: stop command not sent: {exc}', file=sys.stderr)
