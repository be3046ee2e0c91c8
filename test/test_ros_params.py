"""Parameters that load back: no parameter of any node is left "not set",
which `ros2 param dump` writes as null and a node then cannot load; a dump of every value
loads back into a node of the same kind unchanged. Checked by hand with the real `ros2 param
dump` (see the issue note); here through rclpy in this process."""
import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import private_context, SCEN, within  # noqa: E402

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


def values(node):
    return {name: p.value for name, p in node.get_parameters_by_prefix('').items()}


@pytest.mark.parametrize('kind', ['vehicle:unicycle', 'vehicle:car', 'vehicle:generic',
                                  'vehicle:root', 'follower', 'monitor', 'coordinator',
                                  'distributed'])
def test_every_parameter_is_set_and_loads_back(kind):
    from rclpy.parameter import Parameter
    from coord_ros.nodes.coordinator_node import CoordinatorNode
    from coord_ros.nodes.distributed_node import DistributedNode
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.nodes.monitor_node import MonitorNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    context = private_context(12)
    made = []
    try:
        def make(overrides):
            if kind.startswith('vehicle'):
                node = VehicleNode(namespace='/v', context=context, parameter_overrides=overrides)
            elif kind == 'follower':
                node = FollowerNode(namespace='/follower1', context=context,
                                    parameter_overrides=overrides)
            elif kind == 'coordinator':
                node = CoordinatorNode(namespace='/coord', context=context,
                                       parameter_overrides=overrides)
            elif kind == 'distributed':
                node = DistributedNode(namespace='/u00', context=context,
                                       parameter_overrides=overrides)
            else:
                node = MonitorNode(namespace='/coord', context=context,
                                   parameter_overrides=overrides)
            made.append(node)
            return node
        first = {
            'vehicle:unicycle': [],
            'vehicle:car': [Parameter('model', value='car'), Parameter('wheelbase', value=0.5)],
            'vehicle:generic': [Parameter('model', value='generic'),
                                Parameter('states', value=['x', 'y']),
                                Parameter('inputs', value=['u']),
                                Parameter('fields', value=['1', '0'])],
            'vehicle:root': [Parameter('reference', value=['v=1', 'omega=0'])],
            'follower': [Parameter('scenario_file', value=str(THREE))],
            'monitor': [Parameter('scenario_file', value=str(THREE))],
            'coordinator': [Parameter('scenario_file', value=str(SCEN / 'two_unicycles.yaml'))],
            'distributed': [Parameter('scenario_file',
                                      value=str(SCEN / 'swap_sixteen_mixed.yaml'))],
        }[kind]
        node = make(first)
        dumped = values(node)
        unset = [n for n, p in node.get_parameters_by_prefix('').items()
                 if p.type_ == Parameter.Type.NOT_SET]
        assert unset == [], f'{kind}: not set (dumped as null): {unset}'
        again = make([Parameter(name, value=value) for name, value in dumped.items()
                      if name != 'use_sim_time'])
        assert values(again) == dumped
    finally:
        for node in made:
            node.destroy_node()
        rclpy.shutdown(context=context)


def _set(executor, probe, service, name, value):
    from rcl_interfaces.msg import Parameter as Msg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    client = probe.create_client(SetParameters, service)
    assert client.wait_for_service(timeout_sec=5.0)
    if isinstance(value, str):
        v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    elif isinstance(value, int):             # as `ros2 param set ... 50` sends it
        v = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    future = client.call_async(SetParameters.Request(parameters=[Msg(name=name, value=v)]))
    executor.spin_until_future_complete(future, timeout_sec=5.0)
    probe.destroy_client(client)
    return future.result().results[0].successful


def _rate(executor, received, seconds=1.0):
    import time
    start, n0 = time.monotonic(), len(received)
    while time.monotonic() - start < seconds:
        executor.spin_once(timeout_sec=0.005)
    return (len(received) - n0) / seconds


def test_live_parameters_take_effect():
    """Every parameter that is not read-only applies when set through the parameter service:
    rates change the message rates, frames the headers, timeouts and tolerances the node."""
    import time
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray
    from coord_ros.nodes.coordinator_node import CoordinatorNode
    from coord_ros.nodes.distributed_node import DistributedNode
    from coord_ros.nodes.executor import LeanExecutor
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.nodes.monitor_node import MonitorNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    context = private_context(13)
    executor = LeanExecutor(context=context)
    nodes = []
    try:
        for vid in ('leader', 'follower1', 'follower2'):
            nodes.append(VehicleNode(namespace=f'/{vid}', context=context))
        follower = FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(THREE))])
        monitor = MonitorNode(namespace='/coord', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(THREE))])
        coordinator = CoordinatorNode(namespace='/coord', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(SCEN / 'two_unicycles.yaml'))])
        own = DistributedNode(namespace='/u00', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(SCEN / 'swap_sixteen_mixed.yaml'))])
        probe = rclpy.create_node('probe', context=context)
        nodes += [follower, monitor, coordinator, own, probe]
        for node in nodes:
            executor.add_node(node)
        states, markers = [], []
        probe.create_subscription(JointState, '/leader/state', states.append, 100)
        probe.create_subscription(MarkerArray, '/coord/markers', markers.append, 10)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.005)
        # 100 Hz by default, then 20 Hz; measured beside two busy processes: 100 Hz, then 16-21 Hz;
        # markers at 20 Hz 15-20 Hz (5 runs)
        assert within('state rate at 100 Hz [Hz]', _rate(executor, states), low=60)
        assert _set(executor, probe, '/leader/vehicle/set_parameters', 'rate_hz', 20.0)
        assert within('state rate at 20 Hz [Hz]', _rate(executor, states), 10, 30)
        assert _set(executor, probe, '/leader/vehicle/set_parameters', 'frame_id', 'odom')
        _rate(executor, states, 0.3)
        assert states[-1].header.frame_id == 'odom'
        assert _set(executor, probe, '/coord/monitor/set_parameters', 'markers_rate_hz', 20.0)
        assert within('marker rate at 20 Hz [Hz]', _rate(executor, markers), low=10)  # was 5
        vehicle = nodes[0]
        for service, name, value, attr, node in (
                ('/leader/vehicle/set_parameters', 'cmd_timeout', 0.5, 'cmd_timeout', vehicle),
                ('/leader/vehicle/set_parameters', 'child_frame_id', 'b', 'child_frame_id',
                 vehicle),
                ('/follower1/follower/set_parameters', 'leader_timeout', 0.3, 'leader_timeout',
                 follower),
                ('/follower1/follower/set_parameters', 'diagnostics_period', 2.0, 'diag_period',
                 follower),
                ('/follower1/follower/set_parameters', 'rate_hz', 50.0, 'rate', follower),
                ('/coord/monitor/set_parameters', 'rate_hz', 25.0, 'rate', monitor),
                ('/coord/monitor/set_parameters', 'equality_tolerance', 1e-4, 'eq_tol', monitor),
                ('/coord/monitor/set_parameters', 'inequality_tolerance', 1e-3, 'ineq_tol',
                 monitor),
                ('/coord/monitor/set_parameters', 'frame_id', 'odom', 'frame_id', monitor),
                ('/follower1/follower/set_parameters', 'predict_horizon', 0.1, 'horizon',
                 follower),
                ('/coord/coordinator/set_parameters', 'member_timeout', 0.3, 'member_timeout',
                 coordinator),
                ('/coord/coordinator/set_parameters', 'diagnostics_period', 2.0, 'diag_period',
                 coordinator),
                ('/coord/coordinator/set_parameters', 'rate_hz', 40.0, 'rate', coordinator),
                # read at the next activation (ros2 lifecycle set ... activate)
                ('/leader/vehicle/set_parameters', 'time_origin', 5.0, 'time_origin', vehicle),
                ('/follower1/follower/set_parameters', 'time_origin', 5.0, 'time_origin',
                 follower),
                ('/coord/monitor/set_parameters', 'time_origin', 5.0, 'time_origin', monitor),
                ('/coord/coordinator/set_parameters', 'time_origin', 5.0, 'time_origin',
                 coordinator),
                ('/u00/controller/set_parameters', 'neighbour_timeout', 0.3, 'timeout', own),
                ('/u00/controller/set_parameters', 'listen_radius', 2.0, 'radius', own),
                ('/u00/controller/set_parameters', 'predict_horizon', 0.1, 'horizon', own),
                ('/u00/controller/set_parameters', 'diagnostics_period', 2.0, 'diag_period',
                 own),
                ('/u00/controller/set_parameters', 'rate_hz', 20.0, 'rate', own),
                ('/u00/controller/set_parameters', 'time_origin', 5.0, 'time_origin', own)):
            assert _set(executor, probe, service, name, value), name
            assert getattr(node, attr) == value, name
        assert abs(monitor.timer.timer_period_ns - 4e7) < 1       # 25 Hz
        assert abs(follower.timer.timer_period_ns - 2e7) < 1      # 50 Hz
        assert abs(coordinator.timer.timer_period_ns - 2.5e7) < 1  # 40 Hz
        assert abs(own.timer.timer_period_ns - 5e7) < 1            # 20 Hz
        assert not _set(executor, probe, '/follower1/follower/set_parameters',
                        'fault_drop', 0.5)                          # read-only now
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)


def test_what_ros2_param_set_sends_is_taken_or_refused_with_a_reason():
    """``ros2 param set /leader/vehicle rate_hz 50`` (an integer) sets the double
    rate; an empty ``frame_id`` is refused, live and at start, and the frame stays."""
    from rclpy.parameter import Parameter
    from coord_ros.nodes.executor import LeanExecutor
    from coord_ros.nodes.vehicle_node import VehicleNode
    context = private_context(15)
    executor = LeanExecutor(context=context)
    try:
        vehicle = VehicleNode(namespace='/leader', context=context)
        probe = rclpy.create_node('probe', context=context)
        for node in (vehicle, probe):
            executor.add_node(node)
        assert _set(executor, probe, '/leader/vehicle/set_parameters', 'rate_hz', 50)
        assert vehicle.rate == 50.0 and isinstance(vehicle.get_parameter('rate_hz').value, float)
        assert abs(vehicle.timer.timer_period_ns - 2e7) < 1
        assert not _set(executor, probe, '/leader/vehicle/set_parameters', 'frame_id', '')
        assert vehicle.frame_id == 'map' and vehicle.get_parameter('frame_id').value == 'map'
        with pytest.raises(ValueError, match='frame_id must not be empty'):
            VehicleNode(namespace='/other', context=context,
                        parameter_overrides=[Parameter('frame_id', value=' ')])
        for node in (vehicle, probe):
            executor.remove_node(node)
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('executable', ['vehicle_node', 'follower_node', 'monitor_node',
                                        'coordinator_node', 'robot_node'])
def test_help_prints_the_parameters_and_starts_no_node(executable):
    import subprocess
    import sys
    from ros_helpers import private_domain, ros_env
    proc = subprocess.run([sys.executable, '-m', 'coord_ros.nodes.start', executable,
                           '--help'], env=ros_env(private_domain(16)), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f'usage: ros2 run coord_ros {executable}'), proc.stdout
    assert '  rate_hz (double, live; default ' in proc.stdout, proc.stdout
    assert 'Traceback' not in proc.stderr and '[INFO]' not in proc.stderr, proc.stderr
    # plain words: no Sphinx markup in what a terminal shows
    assert '``' not in proc.stdout and ':class:' not in proc.stdout, proc.stdout
    if executable == 'robot_node':       # both of a robot's nodes, each with its parameters
        assert '\n/vehicle: ' in proc.stdout and '\n/follower: ' in proc.stdout, proc.stdout
        assert '  leader_timeout (double' in proc.stdout and '  cmd_timeout (' in proc.stdout


def test_the_mode_is_taken_while_unconfigured_and_refused_while_configured():
    """``lockstep`` and ``dt`` take effect at configure: set on an unconfigured node (what
    ``coord run`` does on robots started without a mode) the next configure runs in that
    mode, on ``/clock``; set on a configured one they are refused with the reason."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from coord_ros.nodes.executor import LeanExecutor
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    context = private_context(14)
    executor = LeanExecutor(context=context)
    off = [Parameter('autostart', value=False)]
    vehicle = VehicleNode(namespace='/follower1', context=context, parameter_overrides=off)
    follower = FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
        *off, Parameter('scenario_file', value=str(THREE))])
    probe = rclpy.create_node('probe', context=context)
    nodes = [vehicle, follower, probe]
    for node in nodes:
        executor.add_node(node)

    def set_(fqn, name, value):
        client = probe.create_client(SetParameters, f'{fqn}/set_parameters')
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]))
        executor.spin_until_future_complete(future, timeout_sec=5.0)
        probe.destroy_client(client)
        return future.result().results[0]
    try:
        for fqn, node in (('/follower1/vehicle', vehicle), ('/follower1/follower', follower)):
            assert set_(fqn, 'lockstep', True).successful
            assert set_(fqn, 'dt', 0.05).successful
            assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
            assert node.lockstep and node.dt == 0.05, fqn
            assert node.get_parameter('use_sim_time').value, fqn      # lock-step: /clock
            refused = set_(fqn, 'lockstep', False)
            assert not refused.successful and 'at configure' in refused.reason, fqn
            assert node.lockstep and node.get_parameter('lockstep').value, fqn
            assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
            assert set_(fqn, 'lockstep', False).successful
            assert set_(fqn, 'use_sim_time', False).successful
            assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
            assert not node.lockstep and not node.get_parameter('use_sim_time').value, fqn
        assert vehicle.pub_next is None                # free-running: no lockstep topic
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
