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
    ('listen_radius', '0', 'distributed, or a tree with pairs off its edges: each controller '
     'needs only the partners that can come within it [m]; 0: every partner'),
    ('use_sim_time', 'false', 'every node on /clock (a simulator publishes it); lockstep:=true '
     'implies it'),
    ('params_file', '', 'a ROS 2 params file applied over the generated parameters (keys: '
     'node full names such as /follower1/follower, or /** for every node)'),
    ('log_level', 'info', 'log level of every node: debug, info, warn, error or fatal (debug: '
     "each node's decisions, per step)"),
    ('autostart', 'true', 'true: configure and activate the graph together once it is matched; '
     'false: the nodes wait unconfigured for ros2 lifecycle set, and the run starts once '
     'every node is active'),
    ('use_composition', 'false', "true: every node in one process (the manager's), "
     'false: one process per robot'),
    ('discovery_range', 'LOCALHOST', 'ROS_AUTOMATIC_DISCOVERY_RANGE of every process: '
     'LOCALHOST (this computer only, as coord bringup), SUBNET (robots on other computers), '
     'SYSTEM_DEFAULT or OFF'),
    ('discovery', '', 'as coord bringup --discovery: localhost, subnet, peers:HOST[,HOST...] '
     "or server:HOST:PORT[,...] (Fast DDS's discovery server); empty: discovery_range decides"),
    ('startup_timeout', '120', 'seconds for every node to come up, configure and match '
     "before the run fails naming the nodes it waited for (a slow machine's twenty robot "
     'processes took over 70 s)'),
)


def describe(arguments, actions, **extra):
    """A launch file's ``LaunchDescription``: ``arguments`` ((name, default, description)
    each) declared, and ``actions(config)`` called with their values (strings, as launch
    gives them), the namespace an including launch file pushed (``ros_namespace``) and
    ``extra``."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=doc)
         for name, default, doc in arguments]
        + [OpaqueFunction(function=lambda context: actions(
            {**{name: context.launch_configurations[name] for name, _, _ in arguments},
             'ros_namespace': context.launch_configurations.get('ros_namespace', ''),
             **extra}))])


#: log levels that ``--ros-args --log-level`` takes
LOG_LEVELS = ('debug', 'info', 'warn', 'error', 'fatal')
#: values of ``ROS_AUTOMATIC_DISCOVERY_RANGE``
DISCOVERY_RANGES = ('LOCALHOST', 'SUBNET', 'SYSTEM_DEFAULT', 'OFF')


def truthy(text, name='lockstep'):
    value = str(text).strip().lower()
    if value not in ('true', 'false', '1', '0', 'yes', 'no'):
        from coord_ros.core.errors import CoordError
        raise CoordError(f'{name}:={text}: expected true or false')
    return value in ('true', '1', 'yes')


def _choice(config, name, choices, fold=str.lower):
    text = fold(str(config.get(name, '')).strip())
    if text not in choices:
        from coord_ros.core.errors import CoordError
        raise CoordError(f'{name}:={config.get(name)}: one of {", ".join(choices)}')
    return text


def _number(config, name, what, positive=False, default=''):
    """A launch argument that must be a finite number >= 0 (> 0 with ``positive``)."""
    text = str(config.get(name, default)).strip()
    try:
        value = float(text)
    except ValueError:
        value = float('nan')
    if not value >= 0.0 or value == float('inf') or (positive and value == 0.0):
        from coord_ros.core.errors import CoordError
        raise CoordError(f'{name}:={text}: expected {what}')
    return value


def check_arguments(config):
    """The launch arguments checked before any node starts: one clear line (launch prints it
    as ``Caught exception in launch``, exit 1) instead of nodes started and then stopped
    while still importing (a bag folder that exists or cannot be written among them).
    Returns ``(lockstep, rate or None, duration or None, listen radius)``; the other
    arguments are read by :func:`options`."""
    lockstep = truthy(config['lockstep'])
    if str(config.get('record', '')).strip():
        from coord_ros.outputs import check_new_bag
        check_new_bag('record:=', str(config['record']).strip())
    rate = _number(config, 'rate_hz', 'a rate >= 0 [Hz] (0: 1/dt)') or None
    duration = None
    if str(config['duration']).strip() != '':
        duration = _number(config, 'duration', 'seconds >= 0 (0: until Ctrl-C; empty: the '
                           "scenario's)")
    radius = _number(config, 'listen_radius', 'a distance >= 0 [m] (0: every partner)') \
        if str(config.get('listen_radius', '')).strip() else 0.0
    return lockstep, rate, duration, radius


def options(config):
    """The Nav2-style launch arguments, checked: ``{use_sim_time, params_file, log_level,
    autostart, use_composition, discovery_range, startup_timeout}``."""
    return {'use_sim_time': truthy(config.get('use_sim_time', 'false'), 'use_sim_time'),
            'params_file': _params_file(config),
            'log_level': _choice(config, 'log_level', LOG_LEVELS),
            'autostart': truthy(config.get('autostart', 'true'), 'autostart'),
            'use_composition': truthy(config.get('use_composition', 'false'),
                                      'use_composition'),
            'discovery_range': _choice(config, 'discovery_range', DISCOVERY_RANGES, str.upper),
            'startup_timeout': _number(config, 'startup_timeout', 'seconds > 0',
                                       positive=True, default='120')}


def process_env(config):
    """What a launch adds to the environment of each process it starts. launch ends a run
    with a SIGINT to each process and calls any exit code but 0 "process has died": our
    processes exit 0 when launch stops them (:data:`~coord_ros.stopping.SIGNAL_EXIT_ENV`).
    launch sent SIGTERM exits at once without stopping them: they end with it instead
    (:data:`~coord_ros.stopping.PARENT_ENV`, this process: the one ``ros2 launch`` runs the
    launch file in and starts them from). Then the discovery of :func:`discovery_env`."""
    import os
    from coord_ros.stopping import PARENT_ENV, SIGNAL_EXIT_ENV
    return {SIGNAL_EXIT_ENV: 'zero', PARENT_ENV: str(os.getpid()), **discovery_env(config)}


def discovery_env(config):
    """The discovery environment of a launch's processes: ``discovery:=`` as ``--discovery``
    (:func:`~coord_ros.orchestration.processes.discovery_environment`) when given, else
    ``discovery_range:=`` alone."""
    from coord_ros.orchestration.processes import discovery_environment
    text = str(config.get('discovery', '')).strip()
    if not text:
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': _choice(config, 'discovery_range',
                                                         DISCOVERY_RANGES, str.upper)}
    from coord_ros.core.errors import CoordError
    try:
        env = discovery_environment(text)
    except CoordError as exc:         # said as the launch argument it came from
        raise CoordError(str(exc).replace(f'--discovery {text}', f'discovery:={text}', 1)) \
            from None
    # (launch cannot unset a variable: the ones a choice removes are left out)
    return {k: v for k, v in env.items() if v is not None}


def _params_file(config):
    """``params_file:=`` checked: a ROS 2 params file that exists, or ''."""
    from pathlib import Path
    from coord_ros.core.errors import CoordError
    params_file = str(config.get('params_file', '')).strip()
    if params_file:
        import yaml
        if not Path(params_file).is_file():
            raise CoordError(f'params_file:={params_file}: no such file')
        try:
            document = yaml.safe_load(Path(params_file).read_text())
        except yaml.YAMLError as exc:
            raise CoordError(f'params_file:={params_file}: not YAML ({exc})') from None
        if not isinstance(document, dict) or not all(
                isinstance(v, dict) and 'ros__parameters' in v for v in document.values()):
            raise CoordError(f'params_file:={params_file}: not a ROS 2 params file (node '
                             'name: ros__parameters: {...} entries)')
    return params_file


def launch_actions(config):
    """The launch actions for the argument values ``config`` (strings, as launch gives them);
    ``config['operator']`` True (``operator.launch.py``): the manager alone, for robots
    started elsewhere (``robot.launch.py``, ``coord robot``)."""
    import shutil
    import tempfile
    from launch.actions import RegisterEventHandler
    from launch.event_handlers import OnProcessExit, OnShutdown
    from launch_ros.actions import Node

    from coord_ros.orchestration.graph import (check_listen_radius, check_supported,
                                               node_specs, robot_processes, run_namespace,
                                               write_params)
    from coord_ros.paths import load
    lockstep, rate, duration, radius = check_arguments(config)
    opts = options(config)
    env = process_env(config)
    ros_args = ['--log-level', opts['log_level']]
    # the generated parameters, then use_sim_time for every node and the user's file on top
    extra = [{'use_sim_time': True}] if opts['use_sim_time'] else []
    extra += [opts['params_file']] if opts['params_file'] else []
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
    operator = config.get('operator', False)
    robots = [] if opts['use_composition'] or operator else robot_processes(specs)[0]
    for robot in robots:                          # as coord bringup starts them
        # no name: a process-wide __node remapping would give its nodes one name
        actions.append(Node(package='coord_ros', executable='robot_node',
                            namespace=robot.namespace, arguments=list(robot.kinds),
                            parameters=[params, *extra], output='screen',
                            ros_arguments=ros_args, remappings=list(robot.nodes[0].remaps),
                            additional_env=env))
    args = [config['scenario']] + (['--lockstep'] if lockstep else [])
    args += ['--user-params', opts['params_file']] if opts['params_file'] else []
    args += ['--use-sim-time'] if opts['use_sim_time'] else []
    args += ['--composed'] if opts['use_composition'] else []
    args += [] if opts['autostart'] else ['--no-autostart']
    args += ['--operator'] if operator else []
    args += ['--startup-timeout', repr(opts['startup_timeout'])]
    if config['record']:
        args += ['--record', config['record']]
    if duration is not None:
        args += ['--duration', str(duration)]
    if rate:
        args += ['--rate', str(rate)]
    if ns:
        args += ['--namespace', ns]
    # composed, no process-wide namespace: it would move every node built there under it
    manager = Node(package='coord_ros', executable='bringup_manager',
                   namespace=None if opts['use_composition'] else f'{ns}/coord',
                   arguments=args, output='screen', ros_arguments=ros_args,
                   additional_env=env)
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


#: (name, default, description) of ``robot.launch.py``'s arguments: one robot's nodes, as
#: ``coord robot`` starts them
ROBOT_ARGUMENTS = (
    ('scenario', '', 'a shipped scenario name or a YAML path'),
    ('robot', '', "this robot's vehicle id in the scenario"),
    ('namespace', '', "the run's namespace (the operator's namespace:=)"),
    ('listen_radius', '0', 'distributed, or a tree with pairs off its edges: hear only the '
     'partners that can come within it [m]; 0: every partner'),
    ('rate_hz', '0', 'control and publish rate [Hz]; 0: 1/dt'),
    ('params_file', '', 'a ROS 2 params file applied over the generated parameters'),
    ('log_level', 'info', 'debug, info, warn, error or fatal'),
    ('discovery_range', 'LOCALHOST', 'ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST (this computer '
     'only), SUBNET (an operator or partners on other computers), SYSTEM_DEFAULT or OFF'),
    ('discovery', '', 'as coord robot --discovery: localhost, subnet, peers:HOST[,HOST...] or '
     'server:HOST:PORT[,...]; empty: discovery_range decides'),
    ('base', 'false', "true: drive this robot's own base (odometry in, cmd_vel out) in the "
     'place of the simulated vehicle; runs free only'),
    ('base_odom', '/odom', "the base driver's nav_msgs/Odometry topic"),
    ('base_cmd_vel', '/cmd_vel', "the base driver's command topic"),
    ('base_stamped', 'true', 'command the base with TwistStamped (false: a plain Twist)'),
    ('odom_origin', '', "X,Y,HEADING: the map pose of the base's odometry frame; empty: the "
     'robot stands at its initial state when it starts'),
)

#: (name, default, description) of ``operator.launch.py``'s arguments: the operator's side,
#: as ``coord run`` (the robots started by robot.launch.py or coord robot)
OPERATOR_ARGUMENTS = tuple(a for a in ARGUMENTS if a[0] not in ('autostart',
                                                                'use_composition'))


def robot_actions(config):
    """``robot.launch.py``: robot ``robot:=``'s ``robot_node`` (its vehicle and its
    controller), unconfigured and without a mode, from the same specification as ``coord
    robot`` (:func:`~coord_ros.orchestration.graph.robot_spec`); the operator
    (``operator.launch.py``, ``coord run``) sets the mode, starts and stops the task."""
    import shutil
    import tempfile
    from launch.actions import RegisterEventHandler
    from launch.event_handlers import OnShutdown
    from launch_ros.actions import Node
    from coord_ros.core.errors import CoordError
    from coord_ros.orchestration.graph import (check_listen_radius, check_supported,
                                               RealBase, robot_spec, run_namespace,
                                               write_params)
    from coord_ros.paths import load
    for name in ('scenario', 'robot'):
        if not str(config.get(name, '')).strip():
            raise CoordError(f'{name}:= is required')
    scenario = load(config['scenario'])
    check_supported(scenario)
    radius = _number(config, 'listen_radius', 'a distance >= 0 [m] (0: every partner)')
    check_listen_radius(scenario, radius)
    rate = _number(config, 'rate_hz', 'a rate >= 0 [Hz] (0: 1/dt)') or None
    params_file = _params_file(config)
    ns = run_namespace(f"{config.get('ros_namespace') or ''}/{config.get('namespace') or ''}")
    base = RealBase.chosen(truthy(config.get('base', 'false'), 'base'),
                           config.get('base_odom', RealBase.odom),
                           config.get('base_cmd_vel', RealBase.cmd_vel),
                           truthy(config.get('base_stamped', 'true'), 'base_stamped'),
                           config.get('odom_origin', ''), lambda name: f'{name}:=')
    spec = robot_spec(scenario, config['scenario'], str(config['robot']).strip(), rate, ns,
                      listen_radius=radius, base=base)
    tmp = tempfile.mkdtemp(prefix='coord_launch_')
    params = str(write_params(spec.nodes, f'{tmp}/params.yaml'))
    env = process_env(config)
    return [RegisterEventHandler(OnShutdown(
                on_shutdown=lambda event, context: shutil.rmtree(tmp, ignore_errors=True))),
            Node(package='coord_ros', executable='robot_node', namespace=spec.namespace,
                 arguments=list(spec.kinds),
                 parameters=[params, *([params_file] if params_file else [])],
                 output='screen',
                 ros_arguments=['--log-level', _choice(config, 'log_level', LOG_LEVELS)],
                 remappings=list(spec.nodes[0].remaps), additional_env=env)]


#: (name, default, description) of ``safety_layer.launch.py``'s arguments
SAFETY_ARGUMENTS = (
    ('scenario', '', 'a shipped scenario name or a YAML path: the vehicles and their rows '
     '(controller: {distributed: true})'),
    ('vehicles', '', "comma-separated ids whose controllers this launch starts (one robot's "
     'computer: its own); empty: every vehicle'),
    ('namespace', '', 'the run namespace the robots are under'),
    ('state_source', 'odometry', "odometry: each robot's nav_msgs/Odometry on <id>/odom; "
     'coord: coord_ros state topics'),
    ('cmd_vel_stamped', 'true', 'the filtered cmd_vel as TwistStamped (false: Twist)'),
    ('nominal_stamped', 'true', "a planner's nominal_cmd_vel as TwistStamped (false: Twist)"),
    ('nominal_timeout', '0.5', 'a planner command older than this [s] counts as zero'),
    ('listen_radius', '0', 'each controller needs only the partners that can come within it '
     '[m]; 0: every partner'),
    ('rate_hz', '0', 'control rate [Hz]; 0: 1/dt of the scenario'),
    ('params_file', '', 'a ROS 2 params file applied over the generated parameters'),
    ('log_level', 'info', 'debug, info, warn, error or fatal'),
    ('discovery_range', 'SUBNET', 'ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET (robots on other '
     'computers), LOCALHOST, SYSTEM_DEFAULT or OFF'),
)


def safety_layer_nodes(config):
    """The controllers ``launch/safety_layer.launch.py`` starts, for robots whose bases and
    planners already run: each vehicle's own controller (``distributed_node``, autostarted,
    ``/<namespace>/<id>/controller``), which reads its robot's odometry and its planner's
    ``nominal_cmd_vel`` and sends the filtered ``cmd_vel`` to the base; no simulated vehicle,
    monitor or manager. Returns ``(nodes, log_level, discovery_range)``, ``nodes`` a list of
    ``(namespace, parameters, params_file)``. Refused in one line: a scenario that is not
    distributed, a model that odometry does not carry, an unknown vehicle, a bad number."""
    from coord_ros.core.errors import CoordError
    from coord_ros.nodes import conversions as cv
    from coord_ros.orchestration.graph import check_listen_radius, run_namespace
    from coord_ros.paths import find_scenario, load
    if not str(config.get('scenario', '')).strip():
        raise CoordError('scenario:= is required (a shipped scenario name or a YAML path)')
    scenario = load(config['scenario'])
    if not scenario.options.distributed:
        raise CoordError(f"{scenario.source}: the safety layer is each vehicle's own "
                         'controller: the scenario needs controller: {distributed: true}')
    source = _choice(config, 'state_source', ('odometry', 'coord'))
    wanted = [v.strip() for v in str(config.get('vehicles', '')).split(',') if v.strip()]
    unknown = [v for v in wanted if v not in scenario.task.by_id]
    if unknown:
        raise CoordError(f'vehicles:={config["vehicles"]}: no vehicle {unknown[0]!r} in '
                         f'{scenario.source} (vehicles: {", ".join(scenario.task.ids)})')
    if source == 'odometry':
        for v in scenario.task.vehicles:
            cv.check_odometry_model(v.model, v.id)
    radius = _number(config, 'listen_radius', 'a distance >= 0 [m] (0: every partner)')
    check_listen_radius(scenario, radius, distributed=True)
    rate = _number(config, 'rate_hz', 'a rate >= 0 [Hz] (0: 1/dt)') or 1.0 / scenario.dt
    timeout = _number(config, 'nominal_timeout', 'seconds > 0', positive=True)
    stamped = {k: truthy(config.get(k, 'true'), k)
               for k in ('cmd_vel_stamped', 'nominal_stamped')}
    params_file = _params_file(config)
    ns = run_namespace(str(config.get('namespace') or ''))
    path = str(find_scenario(config['scenario']).resolve())
    nodes = [(f'{ns}/{v.id}', {'scenario_file': path, 'vehicle_id': v.id, 'autostart': True,
                               'state_source': source, 'rate_hz': float(rate),
                               'listen_radius': float(radius),
                               'nominal_timeout': float(timeout), **stamped}, params_file)
             for v in scenario.task.vehicles if not wanted or v.id in wanted]
    return (nodes, _choice(config, 'log_level', LOG_LEVELS),
            _choice(config, 'discovery_range', DISCOVERY_RANGES, str.upper))


def safety_layer_actions(config):
    """The launch actions of :func:`safety_layer_nodes`: one ``distributed_node`` each, in
    the environment of :func:`process_env`, as the other launch files start theirs."""
    from launch_ros.actions import Node
    nodes, log_level, _ = safety_layer_nodes(config)
    env = process_env(config)
    return [Node(package='coord_ros', executable='distributed_node', name='controller',
                 namespace=namespace, parameters=[params, *([extra] if extra else [])],
                 output='screen', ros_arguments=['--log-level', log_level],
                 additional_env=env)
            for namespace, params, extra in nodes]
