"""Parameters that load back (issue 9, part 5): no parameter of any node is left "not set",
which `ros2 param dump` writes as null and a node then cannot load; a dump of every value
loads back into a node of the same kind unchanged. Checked by hand with the real `ros2 param
dump` (see the issue note); here through rclpy in this process."""
import pytest

rclpy = pytest.importorskip('rclpy')

from ros_helpers import private_context, SCEN  # noqa: E402

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


def values(node):
    return {name: p.value for name, p in node.get_parameters_by_prefix('').items()}


@pytest.mark.parametrize('kind', ['vehicle:unicycle', 'vehicle:car', 'vehicle:generic',
                                  'vehicle:root', 'follower', 'monitor'])
def test_every_parameter_is_set_and_loads_back(kind):
    from rclpy.parameter import Parameter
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
