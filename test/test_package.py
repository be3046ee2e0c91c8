"""The package is a real ament_python package, and the core runs without ROS."""
import configparser
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).parents[1]


def test_package_xml_is_format_3_ament_python():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == 'coord_ros'
    assert root.find('export/build_type').text == 'ament_python'
    deps = {e.text for e in root.iter('exec_depend')}
    assert {'rclpy', 'python3-numpy', 'python3-scipy', 'python3-yaml'} <= deps


def test_scripts_install_where_ros2_run_looks():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / 'setup.cfg')
    assert cfg['develop']['script_dir'] == '$base/lib/coord_ros'
    assert cfg['install']['install_scripts'] == '$base/lib/coord_ros'
    assert (ROOT / 'resource' / 'coord_ros').is_file()


def test_core_imports_and_runs_without_rclpy():
    code = (
        'import sys; sys.modules["rclpy"] = None\n'
        'import pkgutil, importlib, coord_ros.core as core\n'
        'for m in pkgutil.walk_packages(core.__path__, "coord_ros.core."):\n'
        '    importlib.import_module(m.name)\n'
        'import coord_ros.cli, coord_ros.plotting, coord_ros.timeseries\n'
        'from coord_ros.core.scenario import load_scenario\n'
        'from coord_ros.core.simulation import simulate\n'
        f's = load_scenario(r"{ROOT / "config/scenarios/two_unicycles.yaml"}")\n'
        'print(simulate(s, duration=0.5).steps_done)\n'
    )
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == '51'


def test_no_module_in_the_core_mentions_rclpy_imports():
    for path in (ROOT / 'coord_ros' / 'core').rglob('*.py'):
        for line in path.read_text().splitlines():
            assert not line.strip().startswith(('import rclpy', 'from rclpy')), path


def test_shipped_params_file_is_what_coord_params_writes(tmp_path):
    import yaml
    from coord_ros.cli import main
    out = tmp_path / 'params.yaml'
    scen = 'config/scenarios/three_unicycles_leader_follower.yaml'
    import os
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        assert main(['params', scen, '--out', str(out)]) == 0
    finally:
        os.chdir(cwd)
    written = yaml.safe_load(out.read_text())
    shipped = yaml.safe_load((ROOT / 'config/params/three_unicycles_leader_follower.yaml')
                             .read_text())
    for doc in (written, shipped):
        for node in doc.values():
            params = node['ros__parameters']
            if 'scenario_file' in params:
                params['scenario_file'] = Path(params['scenario_file']).name
    assert written == shipped
    assert set(shipped) == {'/leader/vehicle', '/follower1/vehicle', '/follower2/vehicle',
                            '/follower1/follower', '/follower2/follower', '/coord/monitor'}


@pytest.mark.parametrize('lockstep', [False, True])
def test_lockstep_parameters_put_every_node_on_sim_time(lockstep):
    from coord_ros.orchestration.graph import node_specs
    from coord_ros.core.scenario import load_scenario
    scen = ROOT / 'config/scenarios/tree_twelve.yaml'
    specs = node_specs(load_scenario(scen), scen, lockstep=lockstep)
    assert len(specs) == 12 + 11 + 1
    for spec in specs:
        assert spec.parameters['lockstep'] is lockstep
        assert spec.parameters.get('use_sim_time', False) is lockstep, spec.fqn


def test_setup_says_what_it_is_doing():
    """Set-up output: a newcomer sees a line a stage, not silence."""
    import subprocess
    proc = subprocess.run(['bash', str(ROOT / 'scripts' / 'setup.sh')], capture_output=True,
                          text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith('setup: ')]
    assert lines and all(len(ln) < 100 for ln in lines), proc.stdout
    text = (ROOT / 'scripts' / 'setup.sh').read_text()
    assert 'about 715 MB' in text and text.count('say "') >= 5


#: imports with a rosdep key under another name
ROSDEP_KEY = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'sympy': 'python3-sympy',
              'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
              'qpsolvers': 'python3-qpsolvers-pip', 'rosbags': 'python3-rosbags-pip'}
#: imports with no rosdep key in Jazzy: setup.py's install_requires (or an extra) has them
PYPI_ONLY = {'daqp', 'clarabel', 'osqp', 'dask', 'distributed'}


def test_package_xml_declares_every_import_of_the_package():
    """``rosdep install`` gives a working install: every module the package
    imports outside the standard library is declared (its ROS package, or its rosdep key),
    or is one of the PyPI-only solvers setup.py installs."""
    import ast
    root = ET.parse(ROOT / 'package.xml').getroot()
    deps = {e.text for e in root.iter('exec_depend')}
    setup = (ROOT / 'setup.py').read_text()
    imported = set()
    for path in list((ROOT / 'coord_ros').rglob('*.py')) + list((ROOT / 'launch').glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                imported.add(node.module.split('.')[0])
    third = {m for m in imported if m not in sys.stdlib_module_names and m != 'coord_ros'}
    missing = []
    for module in sorted(third):
        if module in PYPI_ONLY:
            if f"'{module}" not in setup:
                missing.append(f'{module} (not in setup.py)')
        elif ROSDEP_KEY.get(module, module) not in deps:
            missing.append(module)
    assert not missing, missing


def test_the_rviz_view_shows_what_the_monitor_latches():
    """config/rviz/coord.rviz (installed): a YAML RViz 2 config whose displays read the
    monitor's latched topics with the QoS they are published with, in the vehicles' frame;
    relative names, so that rviz2 started in a run's namespace (``-r __ns:=/fleetA``) reads
    that run's (``/fleetA/coord/poses``), and without one ``/coord/poses``."""
    import yaml
    view = yaml.safe_load((ROOT / 'config/rviz/coord.rviz').read_text())
    manager = view['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'map'
    topics = {d['Topic']['Value']: d for d in manager['Displays'] if 'Topic' in d}
    assert set(topics) == {'coord/poses', 'coord/markers', 'coord/obstacles'}
    latched = None
    if _has_rclpy():
        from coord_ros.nodes.base import LATCHED_QOS as latched
    for topic, display in topics.items():
        assert display['Topic']['Durability Policy'] == 'Transient Local', topic
        assert display['Topic']['Reliability Policy'] == 'Reliable', topic
        if latched is not None:
            assert display['Topic']['Depth'] == latched.depth
    assert {d['Class'] for d in topics.values()} == {'rviz_default_plugins/PoseArray',
                                                     'rviz_default_plugins/MarkerArray'}


def _has_rclpy():
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


def test_one_table_of_node_kinds_gives_every_list():
    """The console scripts, coord bringup's executables, the launch file's nodes and
    --composed's classes all come from coord_ros.nodes.kinds."""
    from importlib.metadata import entry_points
    from coord_ros.orchestration.graph import EXECUTABLES
    from coord_ros.nodes.kinds import KINDS, MODULES
    from coord_ros.nodes import start
    scripts = {e.name: e.value for e in entry_points(group='console_scripts')
               if e.value.startswith('coord_ros.')}
    assert set(scripts) == set(MODULES) | {'coord'}
    for exe in MODULES:
        assert scripts[exe] == f'coord_ros.nodes.start:{exe}' and callable(getattr(start, exe))
    assert EXECUTABLES == {kind: k.executable for kind, k in KINDS.items()}
    launch = (ROOT / 'coord_ros' / 'launching.py').read_text()
    import re
    started = re.findall(r"executable='(\w+)'", launch)
    # bringup.launch.py's robots and manager (operator.launch.py's too), robot.launch.py's
    # robot, safety_layer.launch.py's controllers
    assert started == ['robot_node', 'bringup_manager', 'robot_node', 'distributed_node']
    assert set(started) <= set(MODULES)
