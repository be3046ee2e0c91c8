"""``bringup_manager``: what ``coord bringup`` does besides starting the robots' processes, for
the launch file (``launch/bringup.launch.py``), which starts them itself (one ``robot_node``
per vehicle).

It runs the supervisor and, in the same process and executor, the monitor and an undirected
task's coordinator, as ``coord bringup`` does (``--supervise-only``: those are started
elsewhere, as by hand).

It builds the same node specification (:func:`coord_ros.orchestration.graph.node_specs`),
drives every node through configure and activate once the graph is matched
(:func:`coord_ros.orchestration.lifecycle.activate_graph`), publishes ``/clock`` in lock-step,
records the bag, and prints the same summary (:mod:`coord_ros.orchestration`, which ``coord
bringup`` shares; nothing here imports the command line). It exits when the run is over (the
launch file then shuts every node down) with ``coord bringup``'s exit codes: 0 done, 1 a
problem (relaxed steps, a row past tolerance, a node gone), 2 bad arguments, 130 or 143
stopped by SIGINT or SIGTERM (the bag closed and the summary printed first); under the launch
file (``COORD_ROS_SIGNAL_EXIT=zero``), stopped by Ctrl-C (how a ``--duration 0`` run ends) it
exits 0 like the nodes, so that launch reports a clean end.
"""
import argparse
import sys

from coord_ros.helptext import summary


def _seconds(text):
    """A number of seconds > 0 (argparse refuses anything else in one line)."""
    try:
        value = float(text)
    except ValueError:
        value = float('nan')
    if not (0.0 < value < float('inf')):
        raise argparse.ArgumentTypeError(f'expected seconds > 0, got {text}')
    return value


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='bringup_manager', description=summary(__doc__))
    parser.add_argument('scenario', help='a shipped scenario name or a YAML path')
    parser.add_argument('--lockstep', action='store_true')
    parser.add_argument('--record', default='', help='bag directory (MCAP); empty: none')
    parser.add_argument('--duration', type=float, default=None,
                        help="[s] (default: the scenario's; 0: until Ctrl-C)")
    parser.add_argument('--rate', type=float, default=0.0, help='[Hz] (0: 1/dt)')
    parser.add_argument('--startup-timeout', type=_seconds, default=120.0,
                        help='[s] for every node to come up, configure and match (> 0)')
    parser.add_argument('--namespace', default='', help='the run namespace (namespace:=)')
    parser.add_argument('--supervise-only', action='store_true',
                        help='run only the supervisor: the monitor (and an undirected '
                        "task's coordinator) are started elsewhere")
    parser.add_argument('--composed', action='store_true',
                        help='every node of the run here, beside the supervisor '
                        '(use_composition:=true)')
    parser.add_argument('--no-autostart', action='store_true',
                        help='do not configure and activate the nodes: the run starts once '
                        'every node is active (autostart:=false)')
    parser.add_argument('--user-params', action='append', default=[], metavar='FILE',
                        help='a params file applied over the nodes built here '
                        '(params_file:=)')
    parser.add_argument('--operator', action='store_true',
                        help='the robots are started elsewhere (robot.launch.py, coord robot): '
                        'say every 5 s which are not on the graph yet (operator.launch.py)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='use_sim_time for the nodes built here (use_sim_time:=)')
    return parser.parse_args(argv)


def main(argv=None):
    import rclpy
    from rclpy.utilities import remove_ros_args
    from coord_ros.orchestration import graph, judging, lifecycle, summary, supervising
    from coord_ros.core.errors import CoordError
    from coord_ros.nodes.executor import make_executor, Spinner
    from coord_ros.nodes.kinds import compose
    from coord_ros.nodes.supervisor import Supervisor
    from coord_ros.paths import load
    from coord_ros.stopping import Stopping

    hard_exit = argv is None
    argv = remove_ros_args(sys.argv if argv is None else argv)[1:]
    args = parse_args(argv)
    try:
        scenario = load(args.scenario)
        graph.check_supported(scenario)
        args.namespace = graph.run_namespace(args.namespace)
    except CoordError as exc:
        print(f'bringup_manager: error: {exc}', file=sys.stderr)
        return 2
    duration = scenario.duration if args.duration is None else args.duration
    specs = graph.node_specs(scenario, args.scenario, args.lockstep, args.rate or None,
                             namespace=args.namespace)
    result = judging.RunResult(exit_code=0)
    stop = Stopping('bringup_manager', interrupt=False).install()   # the loop polls it
    # our handler alone: rclpy's would shut the context down under the supervisor, which
    # still talks to the nodes (activation, the summary) after a signal
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    executor = make_executor()
    supervisor = Supervisor(scenario, args.lockstep, args.record or None, duration,
                            args.namespace)
    executor.add_node(supervisor)
    try:
        built = (specs if args.composed else graph.robot_processes(specs)[1].nodes)
        nodes = [] if args.supervise_only else compose(built, args.user_params,
                                                       args.use_sim_time)
    except (CoordError, ValueError, RuntimeError, OSError) as exc:
        print(f'bringup_manager: error: {exc}', file=sys.stderr)
        supervisor.destroy_node()
        rclpy.try_shutdown()
        return 2
    for node in nodes:
        executor.add_node(node)
    spinner = Spinner(executor)
    here = '' if args.supervise_only else f' ({", ".join(n.get_name() for n in nodes)} here)'
    print(f'bringup_manager: {scenario.name}: {len(specs)} nodes{here}, '
          f'{"lock-step" if args.lockstep else "free-running"}'
          f'{", recording to " + args.record if args.record else ""}', flush=True)
    try:
        supervising.supervise(supervisor, specs, args.lockstep, result, stop, lambda: None,
                              lambda line: print(f'bringup_manager: {line}', flush=True),
                              args.startup_timeout, autostart=not args.no_autostart,
                              sim_time=args.use_sim_time, external=args.operator)
    finally:
        if args.operator:
            # robots started on their own: back to unconfigured (stopped), their processes
            # left for the next run (robots this launch started end with it, and stop then)
            lifecycle.release_robots(supervisor, specs)
        spinner.stop()
        supervising.collect(supervisor, result)
    judging.finish(scenario, result, args.lockstep, stop.signum)
    for line in summary.summary_lines(scenario, result):
        print(line, flush=True)
    summary = summary.write_summary(scenario, result, args.record or None)
    if summary:
        print(f'  summary of every row: {summary}', flush=True)
    # stopped by a signal without a problem: 128 + signal (0 under the launch file)
    code = stop.code(0) if stop.stopped and not result.problems else result.exit_code
    if hard_exit:
        supervising.leave(code)
    for node in (supervisor, *nodes):
        node.destroy_node()
    rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
