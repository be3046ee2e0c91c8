"""``--discovery``: the environment each choice gives a run's nodes (what rmw_fastrtps reads
when a context starts), and the malformed ones refused."""
import pytest

from coord_ros.core.errors import CoordError
from coord_ros.orchestration.processes import discovery_environment, ros_environment


def test_each_choice_sets_its_range_and_clears_the_others(monkeypatch):
    monkeypatch.setenv('ROS_LOCALHOST_ONLY', '1')
    monkeypatch.setenv('ROS_DISCOVERY_SERVER', '10.0.0.9:11811')
    env = ros_environment(7, 'localhost')
    assert env['ROS_DOMAIN_ID'] == '7' and env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in env and 'ROS_DISCOVERY_SERVER' not in env
    assert ros_environment(None, 'subnet')['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    peers = ros_environment(None, 'peers:10.0.0.2, 10.0.0.3')
    assert peers['ROS_STATIC_PEERS'] == '10.0.0.2;10.0.0.3'
    assert peers['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    server = ros_environment(None, 'server:10.0.0.1:11811')
    assert server['ROS_DISCOVERY_SERVER'] == '10.0.0.1:11811'
    assert 'ROS_STATIC_PEERS' not in server


@pytest.mark.parametrize('bad', ['everywhere', 'peers:', 'server:', 'server:host',
                                 'server:host:0', 'server:host:99999', 'localhost:1'])
def test_a_malformed_choice_is_refused_in_one_line(bad):
    with pytest.raises(CoordError, match='--discovery'):
        discovery_environment(bad)
