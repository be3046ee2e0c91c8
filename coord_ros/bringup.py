"""``coord bringup``: start a scenario as a ROS 2 graph, supervise it, record it, summarise it.

One ``vehicle_node`` per vehicle (namespace ``/<id>``), one ``follower_node`` per follower of a
leader-follower tree or one ``coordinator_node`` for an undirected task, one ``monitor_node``
(namespace ``/coord``), all managed (lifecycle) nodes started unconfigured and activated
together (:func:`activate_graph`). By default each robot is one process (``robot_node``: its
vehicle and its follower on one executor, as a robot's own computer runs them) and the monitor
and an undirected task's coordinator run in this process beside the supervisor; ``composed``
puts every node in this process, on one executor (coord_ros's single-threaded
:class:`~coord_ros.nodes.executor.LeanExecutor` by default, rclpy's executors on request; see
BENCHMARKS.md). This process also runs the *supervisor* node
(``/coord/supervisor``; the launch file's ``bringup_manager`` runs the same), which

* in lock-step mode publishes ``/clock`` (every node runs with ``use_sim_time``) and advances
  it by ``dt`` only when the monitor has evaluated every vehicle's committed state of the
  current step, which each vehicle publishes only once its command for that step
  arrived (re-sending the current tick after 20 typical step times without progress, so a
  lost message only delays a step);
* records the coord topics into a rosbag2 bag (MCAP) when asked;
* collects the monitor's constraint values and the followers' diagnostics for the summary.

Ctrl-C or SIGTERM stops the children (SIGINT, then SIGTERM, then SIGKILL), closes the bag and
prints the summary; a child that dies is reported with its exit code and stops the run with a
non-zero exit.
"""
from contextlib import contextmanager
import os
from pathlib import Path
import tempfile

from coord_ros.core.errors import CoordError
from coord_ros.nodes.kinds import EXECUTORS
from coord_ros.orchestration.graph import (check_supported, node_specs, robot_processes,
                                           robot_specs, run_namespace, write_params)
from coord_ros.orchestration.judging import finish, RunResult
from coord_ros.orchestration.lifecycle import release_robots
from coord_ros.orchestration.processes import (check_children, ros_environment, start_robot,
                                               stop_children)
from coord_ros.orchestration.supervising import collect, supervise
from coord_ros.stopping import Stopping


def require_ros():
    """Raise :class:`CoordError` with an install hint when ``rclpy`` cannot be imported."""
    try:
        import rclpy  # noqa: F401
        import rosbags  # noqa: F401
    except ImportError as exc:
        raise CoordError(f'coord bringup needs ROS 2 Jazzy (rclpy) and rosbags: {exc}. On a '
                         'plain Python: pip install -e ".[ros]"') from None


@contextmanager
def discovery_range(env):
    """rcl reads the discovery range and static peers only from the environment, when the
    context is initialised (``rclpy.init`` takes a domain id but no discovery options), and
    Fast DDS the discovery server when the first node makes the participant: ``env``'s for
    those moments, and this process's own environment as it was afterwards."""
    keys = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS',
            'ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT')
    saved = {k: os.environ.get(k) for k in keys}
    try:
        for k in keys:
            if k in env:
                os.environ[k] = env[k]
            else:
                os.environ.pop(k, None)
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run(scenario, scenario_path, duration=None, record=None, lockstep=False, domain_id=None,
        composed=False, discovery='localhost', rate_hz=None, log=print, startup_timeout=None,
        executor_kind=EXECUTORS[0], faults=None, report=None, namespace='', distributed=None,
        listen_radius=0.0, commands=None, command_timeout=0.5, external=False):
    """Start, supervise and stop a scenario's graph; returns a :class:`RunResult`.

    ``distributed`` (default: the scenario's ``controller.distributed``): one controller node
    per vehicle instead of the coordinator (hearing its partners within ``listen_radius``
    [m], 0: all). ``commands`` (a :class:`~coord_ros.core.commands.CommandLog`, lock-step):
    played to the commanded vehicles' controllers one per tick (stale after
    ``command_timeout`` [s]). ``report(result, nodes)``, if given, is called
    with the finished result (exit code set) and this process's supervisor node once the
    children are stopped and the bag is closed, before this process's own nodes are torn
    down (the ``coord`` command prints its summary there and exits).

    The run is two parts, the robots' and the operator's. Each robot's nodes start without a
    mode (:func:`~coord_ros.orchestration.graph.robot_spec`, what ``coord robot`` runs); the
    operator's part (this process: the supervisor, the monitor, an undirected task's
    coordinator) sets the mode on them, configures and activates them, runs and records,
    and at the end takes them back to unconfigured. ``external``: the robots were started
    elsewhere (``coord run``: on their own computers); wait for them, saying who is missing,
    instead of starting them here (one process each, or ``composed`` in this one)."""
    check_supported(scenario)
    env = ros_environment(domain_id, discovery)
    # this process reads the graph (who is up, who hears whom): a discovery server's client
    # learns only of the endpoints matching its own, a super client of every one
    own = dict(env, ROS_SUPER_CLIENT='TRUE') if 'ROS_DISCOVERY_SERVER' in env else env
    import rclpy
    from coord_ros.nodes.executor import make_executor, Spinner
    from coord_ros.nodes.kinds import compose
    from coord_ros.nodes.supervisor import Supervisor

    duration = scenario.duration if duration is None else float(duration)
    namespace = run_namespace(namespace)
    specs = node_specs(scenario, scenario_path, lockstep, rate_hz, faults=faults,
                       namespace=namespace, distributed=distributed,
                       listen_radius=listen_radius)
    # the robots' nodes as coord robot starts them, without a mode: the operator's part
    # below sets it on them (activate_graph), whoever started them
    robots = robot_specs(scenario, scenario_path, rate_hz, namespace, distributed,
                         listen_radius, faults)
    _, central = robot_processes(specs)
    tmp = tempfile.TemporaryDirectory(prefix='coord_bringup_')
    params_file = write_params([s for p in robots for s in p.nodes] + list(central.nodes),
                               Path(tmp.name) / 'params.yaml')
    if startup_timeout is None:         # a Python node process takes ~0.5 s of CPU to start
        startup_timeout = 30.0 + (0.0 if composed and not external else 2.0 * len(robots))
    result = RunResult(exit_code=0)
    children, nodes = [], []
    command = 'coord run' if external else 'coord bringup'
    stop = Stopping(command, interrupt=False).install()     # the loop polls it
    # our handler alone: rclpy's would shut the context down under the supervisor, which
    # still talks to the nodes (activation, the summary) after a signal
    with discovery_range(own):
        rclpy.init(domain_id=int(env.get('ROS_DOMAIN_ID', 0)),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    executor = make_executor(executor_kind)
    supervisor = None
    spinner = None
    completed = False
    try:
        # the first node makes the middleware's participant, which reads the discovery
        # server's address from the environment there and then
        with discovery_range(own):
            supervisor = Supervisor(scenario, lockstep, record, duration, namespace,
                                    commands=commands, command_timeout=command_timeout)
        executor.add_node(supervisor)
        # processes: one per robot (its vehicle and follower), the monitor (and an undirected
        # task's coordinator) here beside the supervisor; composed: every node here
        nodes = compose([s for p in robots for s in p.nodes] + list(central.nodes)
                        if composed and not external else central.nodes)
        for node in nodes:
            executor.add_node(node)
        if not (composed or external):
            children = [(p, start_robot(p, params_file, env, executor=executor_kind))
                        for p in robots]
        spinner = Spinner(executor)
        where = ('robots started elsewhere' if external else 'composed' if composed
                 else f'{len(robots)} robot processes')
        log(f'{command}: {scenario.name}: {len(specs)} nodes ({len(robots)} robots, {where}), '
            f'{"lock-step" if lockstep else "free-running"}, domain '
            f'{env.get("ROS_DOMAIN_ID", "0")}{", recording to " + str(record) if record else ""}')
        supervise(supervisor, specs, lockstep, result, stop,
                  lambda: check_children(children, result),
                  lambda line: log(f'{command}: {line}'), startup_timeout,
                  external=external)
        completed = True
    finally:
        if external and supervisor is not None and spinner is not None:
            # the operator's last part: every robot back to unconfigured (stopped), its
            # process left for the next run (robots this command started are ended below,
            # and stop then)
            unanswered = release_robots(supervisor, specs)
            if unanswered:
                log(f'{command}: not stopped (did not answer): {", ".join(unanswered[:6])}'
                    f'{" ..." if len(unanswered) > 6 else ""}')
        stop_children(children, result)
        if spinner is not None:
            spinner.stop()
        else:
            executor.shutdown(timeout_sec=2.0)
        if supervisor is not None:
            collect(supervisor, result)
            if report is not None and completed:
                stop.restore()
                report(finish(scenario, result, lockstep, stop.signum), [supervisor])
        for node in nodes:
            node.destroy_node()
        if supervisor is not None:
            supervisor.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
        tmp.cleanup()
    return finish(scenario, result, lockstep, stop.signum)
