"""What the graph of a run is: one node specification (:func:`node_specs`) that ``coord
bringup``, the launch file and ``coord params`` all start from, and its parameters file."""
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from coord_ros.core.declarations import NUMBER
from coord_ros.core.errors import CoordError
from coord_ros.core.task import LEADER_FOLLOWER
from coord_ros.nodes.kinds import EXECUTORS, KINDS


#: node kind -> its executable (``ros2 run coord_ros NAME``; a child process runs
#: ``python -m coord_ros.nodes.start NAME``), from the one table of node kinds
EXECUTABLES = {kind: k.executable for kind, k in KINDS.items()}


@dataclass(frozen=True)
class NodeSpec:
    """One node to start: its kind (``vehicle``/``follower``/``monitor``), namespace, name and
    parameters."""

    kind: str
    namespace: str
    name: str
    parameters: dict = field(default_factory=dict)
    #: remappings ``(from, to)``: a namespaced lock-step run's ``/clock``
    remaps: tuple = ()

    @property
    def fqn(self):
        return f'{self.namespace.rstrip("/")}/{self.name}'

    @property
    def remap_arguments(self):
        """``-r FROM:=TO`` for each remapping (a process's or a composed node's arguments)."""
        return [a for src, dst in self.remaps for a in ('-r', f'{src}:={dst}')]


def run_namespace(text):
    """``--namespace``/``namespace:=`` as a run namespace: ``''`` (none) or ``/a/b``."""
    import re
    parts = [p for p in str(text or '').strip().split('/') if p]
    for p in parts:
        if not re.fullmatch(r'[A-Za-z][A-Za-z0-9_]*', p):
            raise CoordError(f'namespace {text!r}: each part must start with a letter and hold '
                             'only letters, digits and _ (a ROS name)')
    return ''.join(f'/{p}' for p in parts)


def node_specs(scenario, scenario_path, lockstep=False, rate_hz=None, time_origin=0.0,
               faults=None, autostart=False, portable=False, namespace='',
               distributed=None, listen_radius=0.0):
    """The nodes of a scenario with their parameters (what a params file would hold).

    ``time_origin`` [s, ROS time] is the ``t = 0`` of references and time-varying constraints
    in free-running mode (0: each node's first tick). ``faults`` ({drop, delay, jitter}) is
    injected on every follower's leader link. ``autostart`` False (``coord bringup``, the
    launch file): the nodes wait unconfigured to be activated together (:func:`activate_graph`);
    True (a params file for ``ros2 run`` by hand): each configures and activates itself.
    ``portable``: a shipped scenario is named, not given by its absolute path. ``namespace``
    (``/fleetA``) puts every node and topic of the run under it; in lock-step its ``/clock``
    too (remapped), so that two runs share a domain without seeing each other.
    ``distributed`` (default: the scenario's ``controller.distributed``): an undirected task
    gets one ``distributed_node`` per vehicle (``/<id>/controller``) instead of the
    coordinator, each hearing its partners within ``listen_radius`` [m] (0: all).
    """
    ns = run_namespace(namespace)
    task = scenario.task
    rate = float(rate_hz or 1.0 / scenario.dt)
    from coord_ros.paths import find_scenario, shipped_scenarios
    path = find_scenario(scenario_path).resolve()
    shipped = shipped_scenarios().get(path.stem) if portable else None
    # portable (a params file to ship): a shipped scenario by its name, found in the package's
    # share directory wherever it is installed; else the absolute path of the file loaded
    path = path.stem if shipped is not None and shipped.resolve() == path else str(path)
    # a silent leader stops its follower after this (it predicts the leader until then); a
    # vehicle without commands stops after a few of its own periods (its cmd_timeout default)
    leader_timeout = max(0.5, 50.0 / rate)
    specs = []
    for v in task.vehicles:
        params = {
            'vehicle_id': v.id, 'model': v.model.kind,
            'initial_state': [float(x) for x in v.initial],
            'rate_hz': rate, 'frame_id': 'map',
            'lockstep': bool(lockstep), 'dt': float(scenario.dt),
            'time_origin': float(time_origin),
        }
        d = v.model.describe()
        for p in type(v.model).params:           # the model's declared number parameters
            if p.kind == NUMBER:
                params[p.name] = float(d[p.name])
        if v.model.kind == 'generic':
            params.update(states=d['states'], inputs=d['inputs'],
                          fields=[f for row in d['fields'] for f in row], drift=d['drift'])
        if any(np.isfinite(v.input_lower)) or any(np.isfinite(v.input_upper)):
            params['input_lower'] = [float(max(x, -1e300)) for x in v.input_lower]
            params['input_upper'] = [float(min(x, 1e300)) for x in v.input_upper]
        ref = next((c for c in task.constraints if c.type_name == 'reference'
                    and c.vehicles == (v.id,)), None)
        if v.leader is None and task.graph == LEADER_FOLLOWER:
            # a root drives itself: by its reference, else by its nominal inputs (0 if none),
            # which is what the offline simulator's root step does without constraints
            formulas = (ref.inputs if ref is not None else
                        {u: str(v.nominal.get(u, '0')) for u in v.model.input_names})
            params['reference'] = [f'{k}={f}' for k, f in formulas.items()]
        specs.append(NodeSpec('vehicle', f'{ns}/{v.id}', 'vehicle', params))
    if task.graph == LEADER_FOLLOWER:
        for v in task.vehicles:
            if v.leader is not None:
                specs.append(NodeSpec('follower', f'{ns}/{v.id}', 'follower', {
                    'scenario_file': path, 'vehicle_id': v.id, 'rate_hz': rate,
                    'lockstep': bool(lockstep), 'dt': float(scenario.dt),
                    'leader_timeout': leader_timeout, 'time_origin': float(time_origin),
                    **({'listen_radius': float(listen_radius)} if listen_radius else {}),
                    **{f'fault_{k}': float(v) for k, v in (faults or {}).items()}}))
    elif scenario.options.distributed if distributed is None else distributed:
        from coord_ros.core.distributed import check_distributable
        check_distributable(task)       # no coordinator: each vehicle its own QP
        for v in task.vehicles:
            specs.append(NodeSpec('distributed', f'{ns}/{v.id}', 'controller', {
                'scenario_file': path, 'vehicle_id': v.id, 'rate_hz': rate,
                'lockstep': bool(lockstep), 'dt': float(scenario.dt),
                'neighbour_timeout': max(0.1, 10.0 / rate), 'time_origin': float(time_origin),
                'listen_radius': float(listen_radius)}))
    else:                               # Theorems 1-2: one node decides for all
        specs.append(NodeSpec('coordinator', f'{ns}/coord', 'coordinator', {
            'scenario_file': path, 'rate_hz': rate, 'lockstep': bool(lockstep),
            'dt': float(scenario.dt), 'member_timeout': max(0.1, 10.0 / rate),
            'time_origin': float(time_origin)}))
    specs.append(NodeSpec('monitor', f'{ns}/coord', 'monitor', {
        'scenario_file': path, 'rate_hz': min(rate, 100.0), 'lockstep': bool(lockstep),
        'dt': float(scenario.dt), 'time_origin': float(time_origin)}))
    for spec in specs:
        spec.parameters['autostart'] = bool(autostart)
        if lockstep:                    # every node's clock follows /clock
            spec.parameters['use_sim_time'] = True
    if ns:                              # (NodeSpec is frozen: remaps set once here)
        # whatever the mode: a robot started without one (coord robot) may run lock-step
        specs = [NodeSpec(s.kind, s.namespace, s.name, s.parameters,
                          (('/clock', f'{ns}/clock'),)) for s in specs]
    return specs


def mode_values(lockstep, sim_time=False):
    """``{name: value}``: the parameters by which the one who starts a run (``coord run``,
    ``coord bringup``, the launch file's manager) sets its mode on robots started without one
    (``coord robot``), read at configure
    (:meth:`~coord_ros.nodes.base.ManagedNode.at_configure`), for a run in that mode
    (``sim_time``: free-running on a simulator's ``/clock``, the launch file's
    ``use_sim_time:=``)."""
    return {'lockstep': bool(lockstep), 'use_sim_time': bool(lockstep or sim_time)}


def robot_specs(scenario, scenario_path, rate_hz=None, namespace='', distributed=None,
                listen_radius=0.0, faults=None):
    """One :class:`ProcessSpec` per robot, without a mode (free-running until whoever starts
    the run sets :func:`mode_values` before configuring it): what ``coord robot`` runs on
    each robot's own computer (:func:`robot_spec`), and what ``coord bringup`` starts."""
    return robot_processes(node_specs(scenario, scenario_path, False, rate_hz, faults=faults,
                                      namespace=namespace, distributed=distributed,
                                      listen_radius=listen_radius))[0]


@dataclass(frozen=True)
class RealBase:
    """A real robot's base in the place of its simulated vehicle (``base_adapter``): the
    driver's odometry and command topics, whether it takes ``TwistStamped``, and the map
    pose of its odometry frame (empty: where the robot stands when it starts is its initial
    state)."""

    odom: str = '/odom'
    cmd_vel: str = '/cmd_vel'
    stamped: bool = True
    origin: tuple = ()

    @classmethod
    def chosen(cls, base, odom='/odom', cmd_vel='/cmd_vel', stamped=True, origin='',
               spell=lambda name: f'--{name.replace("_", "-")}'):
        """The base ``coord robot --base ...`` or ``robot.launch.py base:=true ...`` asks
        for (None without ``base``); ``origin``: ``'X,Y,HEADING'`` or empty; ``spell``: how
        the caller names an option, for the errors. A base option without ``base`` is
        refused, not ignored."""
        given = [name for name, on in (('base_odom', odom != cls.odom),
                                       ('base_cmd_vel', cmd_vel != cls.cmd_vel),
                                       ('base_stamped', not stamped),
                                       ('odom_origin', bool(str(origin).strip()))) if on]
        if not base:
            if given:
                raise CoordError(f'{spell(given[0])} is for a real base: add {spell("base")}')
            return None
        values = ()
        if str(origin).strip():
            from coord_ros.core.frames import PlanarFrame
            try:
                values = tuple(float(v) for v in str(origin).split(','))
                PlanarFrame(*values)            # three finite numbers, as the adapter checks
            except (TypeError, ValueError):
                raise CoordError(f'{spell("odom_origin")} {origin!r}: three finite numbers '
                                 'X,Y,HEADING (the map pose of the odometry frame)') from None
        for name, topic in (('base_odom', odom), ('base_cmd_vel', cmd_vel)):
            if not str(topic).strip():
                raise CoordError(f'{spell(name)}: a topic name is needed')
        return cls(str(odom).strip(), str(cmd_vel).strip(), bool(stamped), values)

    def adapt(self, spec, model):
        """The vehicle's :class:`NodeSpec` ``spec`` as the adapter's (the same name and
        parameters, the base's topics remapped); a model that odometry cannot carry is
        refused with the reason."""
        from coord_ros.nodes.conversions import check_odometry_model
        check_odometry_model(model, spec.parameters['vehicle_id'])
        parameters = dict(spec.parameters, cmd_vel_stamped=bool(self.stamped))
        if self.origin:
            parameters['odom_origin'] = [float(v) for v in self.origin]
        return NodeSpec('base', spec.namespace, spec.name, parameters,
                        (*spec.remaps, ('base/odom', self.odom), ('base/cmd_vel', self.cmd_vel)))


def robot_spec(scenario, scenario_path, vid, rate_hz=None, namespace='', distributed=None,
               listen_radius=0.0, base=None):
    """Robot ``vid``'s :class:`ProcessSpec` of :func:`robot_specs`; ``base`` (a
    :class:`RealBase`): its real base's adapter in the place of the simulated vehicle."""
    if vid not in scenario.task.by_id:
        raise CoordError(f'{scenario.source}: no vehicle {vid!r} (vehicles: '
                         f'{", ".join(scenario.task.ids)})')
    robots = robot_specs(scenario, scenario_path, rate_hz, namespace, distributed,
                         listen_radius)
    spec = next(p for p in robots if p.nodes[0].parameters.get('vehicle_id') == vid)
    if base is None:
        return spec
    vehicle, *controllers = spec.nodes
    return ProcessSpec(spec.namespace, (base.adapt(vehicle, scenario.task.by_id[vid].model),
                                        *controllers))


#: the node kinds of one robot, run in one process (``robot_node``): its vehicle and its
#: controller (a follower's, or its own in a distributed run); the others (the monitor, an
#: undirected task's coordinator) run in the supervisor's process
ROBOT_KINDS = ('vehicle', 'base', 'follower', 'distributed')


@dataclass(frozen=True)
class ProcessSpec:
    """The nodes of one process, on one executor: a robot's (its vehicle and its follower, if
    it has a leader) in the robot's namespace (``robot_node``), or the monitor and an
    undirected task's coordinator in ``/coord`` (the supervisor's process)."""

    namespace: str
    nodes: tuple

    @property
    def kinds(self):
        return tuple(s.kind for s in self.nodes)

    @property
    def label(self):
        """How problems name it: ``/u3 (vehicle, follower)``."""
        return f'{self.namespace} ({", ".join(self.kinds)})'

    def arguments(self, executor=EXECUTORS[0]):
        """``robot_node``'s arguments: its node kinds, executor, namespace and remappings
        (the parameters come from the params file, by each node's full name)."""
        own = [] if executor == EXECUTORS[0] else ['--executor', executor]
        return [*self.kinds, *own, '--ros-args', '-r', f'__ns:={self.namespace}',
                *self.nodes[0].remap_arguments]


def robot_processes(specs):
    """``(robots, central)``: one :class:`ProcessSpec` per vehicle (with its follower), in the
    order of ``specs``, and the one of the monitor (and an undirected task's coordinator),
    which ``coord bringup`` and ``bringup_manager`` compose beside the supervisor."""
    robots = {}
    for spec in specs:
        if spec.kind in ROBOT_KINDS:
            robots.setdefault(spec.namespace, []).append(spec)
    central = tuple(s for s in specs if s.kind not in ROBOT_KINDS)
    return ([ProcessSpec(ns, tuple(group)) for ns, group in robots.items()],
            ProcessSpec(central[0].namespace, central))


def ros_arguments(spec):
    """``--ros-args`` of a node process for ``spec`` (namespace, name, remappings); the
    parameters come from the params file."""
    return ['--ros-args', '-r', f'__ns:={spec.namespace}', '-r', f'__node:={spec.name}',
            *spec.remap_arguments]


def params_document(specs):
    """The ``node: ros__parameters:`` document for ``--params-file``."""
    return {s.fqn: {'ros__parameters': dict(s.parameters)} for s in specs}


def write_params(specs, path):
    Path(path).write_text(yaml.safe_dump(params_document(specs), sort_keys=False))
    return path


def check_supported(scenario):
    """What ``coord bringup`` cannot run: a leader-follower root whose nominal is a state
    feedback or ``nominal: topic`` (on ROS a root drives open loop by formulas of ``t``; the
    followers, the coordinator and the distributed controllers read commands)."""
    from coord_ros.core.commands import commanded
    roots = [v.id for v in scenario.task.vehicles if commanded(v) and v.leader is None]
    if roots and scenario.task.graph == LEADER_FOLLOWER:
        raise CoordError(f'{scenario.source}: root {roots[0]!r}: nominal: topic is read by a '
                         "vehicle's controller; on ROS a tree's root drives open loop by "
                         'formulas of t (its reference or nominal inputs)')
    if scenario.task.graph != LEADER_FOLLOWER:
        return                          # the coordinator runs any undirected task
    from coord_ros.core.expressions import parse
    for v in scenario.task.vehicles:
        if v.leader is not None or not v.nominal:
            continue
        if 'goal' in v.nominal:
            uses_state = True
        else:
            uses_state = any(str(s) != 't' for f in v.nominal.values()
                             for s in parse(f, tuple(v.model.state_names) + ('t',)).free_symbols)
        if uses_state:
            raise CoordError(f'{scenario.source}: vehicles: root {v.id!r} has a state-feedback '
                             'nominal; on ROS a root drives open loop by formulas of t (its '
                             'reference or nominal inputs): use coord sim for this scenario')


def check_listen_radius(scenario, radius, distributed=None):
    """Refuse a listen radius (``coord bringup --listen-radius``, ``listen_radius:=``) that
    is not for a distributed run or a tree with pairs off its edges, or is below the reach of
    some vehicle's pair rows (:func:`~coord_ros.core.distributed.listen_floor`); 0 (every
    partner) is always fine."""
    if not radius:
        return
    from coord_ros.core.distributed import listen_floors
    task = scenario.task
    tree_pairs = task.graph == LEADER_FOLLOWER and any(task.off_edge(v) for v in task.ids)
    if not (tree_pairs or (scenario.options.distributed if distributed is None
                           else distributed)):
        raise CoordError('listen radius: applies to a distributed run (coord bringup '
                         '--distributed, or controller.distributed: true) or to a tree with '
                         'pair rows off its edges')
    if tree_pairs:
        from coord_ros.core.leader_follower import partner_floors
        floor = max(partner_floors(task, scenario.options).values())
    else:
        floor = max(listen_floors(task, scenario.options).values())
    if not radius >= floor:
        raise CoordError(f'listen radius {radius:g} m is below the reach of the pair rows, '
                         f'{floor:.3g} m')
