"""The actions of ``launch/bringup.launch.py``: the processes ``coord bringup`` starts, from the
same specification (:func:`coord_ros.orchestration.graph.node_specs`): one ``robot_node`` per
vehicle (its vehicle and follower, started unconfigured, ``autostart: false``), and the manager
(:mod:`coord_ros.nodes.manager`), which runs the monitor (and an undirected task's coordinator)
beside the supervisor that activates every node together; when the manager ends, the launch
shuts down."""

#: (name, default, description) of the launch arguments
ARGUMENTS = (
    ('scenario', 'three_unicycles_leader_follower', 'a shipped scenario name or a YAML path'),
    ('lockstep', 'false', 'true: step on /clock, equal to coord sim'),
    ('record', '', 'bag directory to record into (MCAP); empty: no bag'),
    ('rate_hz', '0', 'free-running control and publish rate [Hz]; 0: 1/dt'),
    ('duration', '', "run length [s]; empty: the scenario's; 0: until Ctrl-C"),
    ('namespace', '', 'put every node and topic of the run under it (two runs in one domain)'),
    ('listen_radius', '0', 'distributed: each controller hears only the partners that can '
     'come within it [m]; 0: every partner'),
)


def truthy(text):
    value = str(text).strip().lower()
    if value not in ('true', 'false', '1', '0', 'yes', 'no'):
        from coord_ros.core.errors import CoordError
        raise CoordError(f'lockstep:={text}: expected true or false')
    return value in ('true', '1', 'yes')


def _number(config, name, what):
    text = str(config.get(name, '')).strip()
    try:
        value = float(text)
    except ValueError:
        value = float('nan')
    if not value >= 0.0 or value == float('inf'):
        from coord_ros.core.errors import CoordError
        raise CoordError(f'{name}:={text}: expected {what}')
    return value


def check_arguments(config):
    """The launch arguments checked before any node starts: one clear line (launch prints it
    as ``Caught exception in launch``, exit 1) instead of nodes started and then stopped
    while still importing. Returns ``(lockstep, rate or None, duration or None, listen
    radius)``."""
    lockstep = truthy(config['lockstep'])
    rate = _number(config, 'rate_hz', 'a rate >= 0 [Hz] (0: 1/dt)') or None
    duration = None
    if str(config['duration']).strip() != '':
        duration = _number(config, 'duration', 'seconds >= 0 (0: until Ctrl-C; empty: the '
                           "scenario's)")
    radius = _number(config, 'listen_radius', 'a distance >= 0 [m] (0: every partner)') \
        if str(config.get('listen_radius', '')).strip() else 0.0
    return lockstep, rate, duration, radius


def launch_actions(config):
    """The launch actions for the argument values ``config`` (strings, as launch gives them)."""
    import shutil
    import tempfile
    from launch.actions import RegisterEventHandler
    from launch.event_handlers import OnProcessExit, OnShutdown
    from launch_ros.actions import Node

    from coord_ros.orchestration.graph import (check_listen_radius, check_supported,
                                               node_specs, robot_processes, run_namespace,
                                               write_params)
    from coord_ros.paths import load
    from coord_ros.stopping import SIGNAL_EXIT_ENV
    # launch ends a run with a SIGINT to each process and calls any exit code but 0 "process
    # has died": our processes exit 0 when launch stops them
    quiet = {SIGNAL_EXIT_ENV: 'zero'}
    lockstep, rate, duration, radius = check_arguments(config)
    # namespace:= under the namespace an including launch file pushed (PushRosNamespace)
    ns = run_namespace(f"{config.get('ros_namespace') or ''}/{config.get('namespace') or ''}")
    scenario = load(config['scenario'])
    check_supported(scenario)
    check_listen_radius(scenario, radius)
    specs = node_specs(scenario, config['scenario'], lockstep, rate, namespace=ns,
                       listen_radius=radius)
    # one params file keyed by each node's full name (a robot process holds two nodes; a
    # launch_ros parameter dict would give both every parameter), removed when launch ends
    tmp = tempfile.mkdtemp(prefix='coord_launch_')
    params = str(write_params(specs, f'{tmp}/params.yaml'))
    actions = [RegisterEventHandler(OnShutdown(
        on_shutdown=lambda event, context: shutil.rmtree(tmp, ignore_errors=True)))]
    for robot in robot_processes(specs)[0]:       # as coord bringup starts them
        # no name: a process-wide __node remapping would give its nodes one name
        actions.append(Node(package='coord_ros', executable='robot_node',
                            namespace=robot.namespace, arguments=list(robot.kinds),
                            parameters=[params], output='screen',
                            remappings=list(robot.nodes[0].remaps), additional_env=quiet))
    args = [config['scenario']] + (['--lockstep'] if lockstep else [])
    if config['record']:
        args += ['--record', config['record']]
    if duration is not None:
        args += ['--duration', str(duration)]
    if rate:
        args += ['--rate', str(rate)]
    if ns:
        args += ['--namespace', ns]
    manager = Node(package='coord_ros', executable='bringup_manager', namespace=f'{ns}/coord',
                   arguments=args, output='screen', additional_env=quiet)
    actions.append(manager)
    actions.append(RegisterEventHandler(OnProcessExit(target_action=manager,
                                                      on_exit=_manager_ended)))
    return actions


def _manager_ended(event, context):
    """The run is over when the manager ends: shut the launch down; a failed run (the
    manager's exit code 1 or 2) fails ``ros2 launch`` too (exit 1, launch's code for an
    exception, with this one line), as ``coord bringup`` would."""
    from launch.actions import EmitEvent
    from launch.events import Shutdown
    if event.returncode != 0:
        from coord_ros.core.errors import CoordError
        raise CoordError(f'bringup_manager ended with exit code {event.returncode}: the run '
                         'failed (its problem: lines say why)')
    return [EmitEvent(event=Shutdown(reason='run over'))]
