"""What ``ros2 run`` / ``ros2 pkg executables`` rely on: the ament index layout after
``colcon build``, and the nodes' executables refusing bad parameters with a message."""
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from ros_helpers import colcon_build, private_domain, ros_env, SCEN


def test_colcon_build_gives_the_ament_index_layout(tmp_path):
    colcon = (shutil.which('colcon', path=str(Path(sys.executable).parent))
              or shutil.which('colcon'))
    if colcon is None:
        pytest.skip('colcon is not installed (pip install colcon-core colcon-ros '
                    'colcon-python-setup-py)')
    proc, prefix = colcon_build(tmp_path, colcon)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (prefix / 'share/ament_index/resource_index/packages/coord_ros').is_file()
    assert (prefix / 'share/coord_ros/package.xml').is_file()
    assert (prefix / 'share/coord_ros/config/scenarios/three_unicycles_leader_follower.yaml'
            ).is_file()
    assert (prefix / 'share/coord_ros/launch/bringup.launch.py').is_file()
    assert (prefix / 'share/coord_ros/config/rviz/coord.rviz').is_file()
    from coord_ros.nodes.kinds import MODULES
    for exe in (*MODULES, 'coord'):
        path = prefix / 'lib' / 'coord_ros' / exe
        assert path.is_file() and path.stat().st_mode & 0o111, exe
    # ament_index_python (what ros2 pkg/run use) finds the package through AMENT_PREFIX_PATH
    pytest.importorskip('ament_index_python')
    code = ('from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory\n'
            'print(get_package_prefix("coord_ros"))\n'
            'print(get_package_share_directory("coord_ros"))\n')
    env = ros_env(private_domain(5))
    env['AMENT_PREFIX_PATH'] = str(prefix)
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(prefix), str(prefix / 'share' / 'coord_ros')]


@pytest.mark.parametrize('module, args, message', [
    ('follower_node', ['-p', 'vehicle_id:=leader'], 'has no leader'),
    ('follower_node', ['-p', 'vehicle_id:=ghost'], "vehicle 'ghost' is not in"),
    ('vehicle_node', ['-p', 'model:=boat'], 'unknown model'),
    ('vehicle_node', ['-p', 'initial_state:=[1.0, 2.0]'], 'needs 3 values'),
    ('monitor_node', ['-p', 'scenario_file:=/nonexistent.yaml'], 'no such file'),
])
def test_nodes_refuse_bad_parameters_with_a_message(module, args, message):
    pytest.importorskip('rclpy')
    params = ['-p', f'scenario_file:={SCEN / "three_unicycles_leader_follower.yaml"}']
    if module == 'vehicle_node' or 'scenario_file' in ' '.join(args):
        params = []
    proc = subprocess.run([sys.executable, '-m', f'coord_ros.nodes.{module}', '--ros-args',
                           *params, *args], env=ros_env(private_domain(6)),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr


@pytest.mark.parametrize('args, message', [
    (['boat', '--ros-args'], "unknown node kind 'boat'"),
    (['vehicle', 'vehicle'], 'each node kind once'),
    (['vehicle', '--ros-args', '-p', 'model:=boat'], 'unknown model'),
])
def test_robot_node_refuses_bad_kinds_and_parameters_with_a_message(args, message):
    pytest.importorskip('rclpy')
    proc = subprocess.run([sys.executable, '-m', 'coord_ros.nodes.start', 'robot_node', *args],
                          env=ros_env(private_domain(6)), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stdout + proc.stderr
