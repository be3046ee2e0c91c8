"""The one table of node kinds: every list of them (the console scripts in ``setup.py``, the
processes ``coord bringup`` starts, the launch file's nodes, ``--composed``'s classes, the
``start`` module) is read from :data:`KINDS`. It imports no rclpy (``node_class`` and
``compose`` do when called): ``setup.py`` reads it.

Adding a node kind is one row here (and its module with a ``main``); the supervisor's
readiness check (:meth:`coord_ros.nodes.supervisor.Supervisor.ready`) knows what the kinds
publish.
"""
from dataclasses import dataclass


@dataclass(frozen=True)
class NodeKind:
    """A node kind: its executable (``ros2 run coord_ros NAME``) and the module and class that
    implement it (the module has the executable's ``main``)."""

    kind: str
    executable: str
    module: str
    cls: str


KINDS = {k.kind: k for k in (
    NodeKind('vehicle', 'vehicle_node', 'coord_ros.nodes.vehicle_node', 'VehicleNode'),
    # a real robot's base as its vehicle (/<id>/vehicle): odometry in, cmd_vel out
    NodeKind('base', 'base_adapter', 'coord_ros.nodes.base_adapter', 'BaseAdapterNode'),
    NodeKind('follower', 'follower_node', 'coord_ros.nodes.follower_node', 'FollowerNode'),
    NodeKind('coordinator', 'coordinator_node', 'coord_ros.nodes.coordinator_node',
             'CoordinatorNode'),
    NodeKind('distributed', 'distributed_node', 'coord_ros.nodes.distributed_node',
             'DistributedNode'),
    NodeKind('monitor', 'monitor_node', 'coord_ros.nodes.monitor_node', 'MonitorNode'),
)}

#: executable name -> the module whose ``main`` it runs: the node kinds, one robot's nodes in
#: one process (``robot_node``) and the manager
MODULES = {**{k.executable: k.module for k in KINDS.values()},
           'robot_node': 'coord_ros.nodes.robot',
           'bringup_manager': 'coord_ros.nodes.manager'}


#: the executors a node process (and ``coord bringup``'s own) can spin on
#: (:func:`coord_ros.nodes.executor.make_executor`, ``--executor``); the first is the default
EXECUTORS = ('lean', 'single', 'events', 'multi')


def node_class(kind):
    """The node class of ``kind`` (imports its module, and so rclpy)."""
    import importlib
    entry = KINDS[kind]
    return getattr(importlib.import_module(entry.module), entry.cls)


def compose(specs, params_files=(), use_sim_time=False, context=None):
    """The nodes of ``specs`` built in this process (``coord bringup --composed``), each with
    its parameters and remappings; ``params_files`` (ROS 2 params files: entries by node full
    name or ``/**``) are applied over them, in order, and ``use_sim_time`` sets that for
    every node (the launch file's ``params_file:=`` and ``use_sim_time:=``); ``context``: the
    rclpy context they belong to (the default one if None)."""
    from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
    nodes = []
    for spec in specs:
        values = {k: Parameter(k, value=v) for k, v in spec.parameters.items()}
        for path in params_files:
            try:
                found = parameter_dict_from_yaml_file(str(path), use_wildcard=True,
                                                      target_nodes=[spec.fqn])
            except RuntimeError as exc:     # rclpy's way of saying "no entry for this node"
                if 'does not contain parameters for' not in str(exc):
                    raise
                found = {}
            values.update({k: Parameter.from_parameter_msg(m) for k, m in found.items()})
        if use_sim_time:
            values['use_sim_time'] = Parameter('use_sim_time', value=True)
        remaps = spec.remap_arguments
        nodes.append(node_class(spec.kind)(
            namespace=spec.namespace, parameter_overrides=list(values.values()),
            cli_args=['--ros-args', *remaps] if remaps else None, context=context))
    return nodes
