"""``ros2 launch coord_ros bringup.launch.py``: the launch file installed by
``colcon build`` starts the same graph as ``coord bringup``, activates it together and ends
with the run; a lock-step launch equals ``coord sim``; Ctrl-C in a terminal (SIGINT to every
process of the group, then launch's own) ends every node without a traceback.

Needs ``ros2 launch`` (launch, launch_ros and ros2cli, not on PyPI): skipped without them.
Run by hand with the CLI rig: ``source <rig>/env.sh; <rig>/bin/python -m pytest
test/test_ros_launch.py``."""
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip('launch_ros')
pytest.importorskip('rclpy')
ROS2 = shutil.which('ros2', path=str(Path(sys.executable).parent)) or shutil.which('ros2')
if ROS2 is None:
    pytest.skip('the ros2 CLI is not installed', allow_module_level=True)

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from ros_helpers import (  # noqa: E402
    assert_bag_equals_sim, colcon_build, private_domain, ros_env, SCEN, wait_no_processes)


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    """coord_ros built with colcon into a fresh workspace; the environment that sees it."""
    colcon = shutil.which('colcon', path=str(Path(sys.executable).parent)) or 'colcon'
    proc, prefix = colcon_build(tmp_path_factory.mktemp('ws'), colcon)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = f'{prefix}:{env.get("AMENT_PREFIX_PATH", "")}'.rstrip(':')
    env['PATH'] = f'{prefix / "lib" / "coord_ros"}:{env["PATH"]}'
    env['PYTHONPATH'] = ':'.join(
        [str(p) for p in (prefix / 'lib').glob('python*/site-packages')]
        + [env.get('PYTHONPATH', '')]).rstrip(':')
    return env


def launch(env, domain, cwd, *args, file='bringup.launch.py'):
    keep = ('AMENT_PREFIX_PATH', 'PATH', 'PYTHONPATH')
    env = {**ros_env(domain), **{k: env[k] for k in keep}}
    return subprocess.Popen([ROS2, 'launch', 'coord_ros', file, *args],
                            env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)


def until_active(proc, timeout=120):
    """The launch's output lines until the manager says the graph is active (then a second
    more of running)."""
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if 'graph up and active' in line or not line:
            break
    time.sleep(1.0)
    return lines


def test_a_lockstep_launch_equals_coord_sim_from_any_directory(installed, tmp_path):
    domain = private_domain(80)
    bag = tmp_path / 'bag'
    proc = launch(installed, domain, tmp_path, 'scenario:=two_unicycles', 'lockstep:=true',
                  'duration:=1.5', f'record:={bag}')
    out, _ = proc.communicate(timeout=240)
    assert wait_no_processes(domain) == []
    assert 'graph up and active' in out and 'Traceback' not in out, out
    assert 'problem:' not in out and 'has died' not in out, out
    # the bag carries its scenario and summary, as coord bringup's does
    import json
    scenario = load_scenario(SCEN / 'two_unicycles.yaml')
    assert load_scenario(bag / 'scenario.yaml').raw == scenario.raw
    assert json.loads((bag / 'summary.json').read_text())['exit_code'] == 0
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.5), steps=150)


def test_a_distributed_launch_runs_a_controller_per_vehicle_and_equals_sim(installed, tmp_path):
    """The launch file follows the scenario's ``controller.distributed``: 16 robot processes
    of a vehicle and its own controller, no coordinator, each hearing the partners within
    ``listen_radius:=``; lock-step equals ``coord sim`` (the swap with its deadlock
    resolution only reporting: the resolution alone looks beyond the listen radius, and with
    it on the first second already differed by 3e-7)."""
    import yaml
    raw = yaml.safe_load((SCEN / 'swap_sixteen_mixed.yaml').read_text())
    raw['controller']['deadlock'] = {'mode': 'report'}
    path = tmp_path / 'swap_report.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    domain = private_domain(81)
    bag = tmp_path / 'bag'
    proc = launch(installed, domain, tmp_path, f'scenario:={path}', 'lockstep:=true',
                  'duration:=1.0', f'record:={bag}', 'listen_radius:=1.2')
    out, _ = proc.communicate(timeout=400)
    assert wait_no_processes(domain) == []
    assert 'graph up and active' in out and 'Traceback' not in out, out
    assert 'coordinator' not in out and len(re.findall(r'active: DistributedNode', out)) == 16
    scenario = load_scenario(path)
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.0), steps=25)


def test_ctrl_c_ends_a_launch_cleanly(installed, tmp_path):
    domain = private_domain(81)
    proc = launch(installed, domain, tmp_path, 'duration:=0')
    lines = until_active(proc)
    os.killpg(proc.pid, signal.SIGINT)      # a terminal's Ctrl-C: the whole group
    out = ''.join(lines) + proc.communicate(timeout=60)[0]
    assert wait_no_processes(domain) == []
    assert 'graph up and active' in out, out
    assert 'Traceback' not in out and 'has died' not in out, out


def _terminated(proc, domain, lines):
    """SIGTERM to the launch ``proc`` alone, as ``timeout`` sends it: ``(the processes it had
    started, those of them still there 10 s after it ended, strays of the domain killed
    then, its whole output)``."""
    from processes import until_gone
    from ros_helpers import node_processes
    started = [p for p in node_processes(domain) if p != proc.pid]
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)
    left = until_gone(started, 10.0)
    stray = wait_no_processes(domain)
    return started, left, stray, ''.join(lines) + proc.stdout.read()


def test_sigterm_to_ros2_launch_ends_what_it_started_and_keeps_the_record(installed, tmp_path):
    """``ros2 launch`` sent SIGTERM (as ``timeout`` and supervisors send it) exits at once and
    leaves what it started running ("using SIGTERM can result in orphaned processes"): our
    processes end with it (``COORD_ROS_STOP_WITH_PARENT``), the manager's record whole
    (its summary written, though nobody reads its output any more)."""
    import json
    domain = private_domain(84)
    bag = tmp_path / 'bag'
    proc = launch(installed, domain, tmp_path, 'duration:=0', f'record:={bag}')
    started, left, stray, out = _terminated(proc, domain, until_active(proc))
    assert 'graph up and active' in out and len(started) == 4, (started, out)
    assert left == [] and stray == [], (left, stray, out)
    summary = json.loads((bag / 'summary.json').read_text())
    assert summary['exit_code'] == 128 + signal.SIGTERM and summary['steps'] > 0, summary
    assert (bag / 'metadata.yaml').is_file() and (bag / 'scenario.yaml').is_file()


def test_a_killed_robot_fails_the_launch(installed, tmp_path):
    """Supervision through the graph: a robot process (follower2's vehicle and
    follower) killed under ros2 launch is reported by the manager, which ends the run; launch
    exits 1."""
    from ros_helpers import node_processes
    domain = private_domain(82)
    proc = launch(installed, domain, tmp_path, 'duration:=0')
    lines = until_active(proc)
    victims = [pid for pid in node_processes(domain)
               if 'robot_node' in open(f'/proc/{pid}/cmdline').read()
               and '/follower2' in open(f'/proc/{pid}/cmdline').read()]
    assert victims
    os.kill(victims[0], signal.SIGKILL)
    out = ''.join(lines) + proc.communicate(timeout=60)[0]
    assert wait_no_processes(domain) == []
    assert proc.returncode == 1, out
    assert re.search(r'problem: /follower2/(follower|vehicle) not heard from', out), out
    assert 'bringup_manager ended with exit code 1' in out, out


def test_an_existing_record_folder_is_one_line_before_any_node(installed, tmp_path):
    domain = private_domain(83)
    (tmp_path / 'taken').mkdir()
    proc = launch(installed, domain, tmp_path, f'record:={tmp_path / "taken"}')
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode != 0, out
    assert 'exists; give a new folder for the bag' in out, out
    assert 'process started' not in out and 'Traceback' not in out, out
    assert list((tmp_path / 'taken').iterdir()) == []


def test_a_startup_timeout_too_short_fails_the_launch_saying_so(installed, tmp_path):
    """``startup_timeout:=0.2``: the manager gives the nodes 0.2 s and fails the run saying
    what it waited for and how to give them longer, and the launch fails;
    ``startup_timeout:=0`` is refused before any node starts."""
    domain = private_domain(84)
    proc = launch(installed, domain, tmp_path, 'startup_timeout:=0')
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode != 0 and 'startup_timeout:=0: expected seconds > 0' in out, out
    assert 'process started' not in out, out
    proc = launch(installed, domain, tmp_path, 'startup_timeout:=0.2')
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode != 0, out
    # the nodes of three robots may offer their services within 0.2 s, not match
    assert '--startup-timeout 0.2 ' in out, out
    assert re.search(r'problem: the (nodes did not offer their lifecycle services|graph was '
                     r'not matched) within the start-up timeout \(.*startup_timeout:=S\)',
                     out), out
    assert 'not evaluated (no step reached the monitor)' in out and 'Traceback' not in out
    assert wait_no_processes(domain) == []


def test_a_twenty_robot_launch_ends_within_two_seconds_of_sigint(installed, tmp_path):
    """SIGINT to ``ros2 launch`` (as ``kill -INT`` or a supervisor sends it) ends all 21
    processes, each within launch's 5 s without escalating to SIGTERM, and the launch itself
    within 2 s plus launch's own bookkeeping."""
    domain = private_domain(84)
    proc = launch(installed, domain, tmp_path, 'scenario:=swap_twenty', 'lockstep:=true',
                  'duration:=0')
    lines = until_active(proc, timeout=300)
    assert any('graph up and active' in line for line in lines), ''.join(lines)
    t = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out = ''.join(lines) + proc.communicate(timeout=60)[0]
    took = time.monotonic() - t
    assert wait_no_processes(domain) == []
    assert 'escalating' not in out and 'Traceback' not in out, out
    assert len(re.findall(r'robot_node-\d+\]: process has finished cleanly', out)) == 20, out
    assert took < 5.0, took


def test_nav2_style_arguments_take_effect(installed, tmp_path):
    """``use_composition:=true`` (every node in the manager's process: no robot_node) with
    ``params_file:=`` over the generated parameters and ``log_level:=debug`` (each
    follower's steps in the log); lock-step still equals ``coord sim``."""
    domain = private_domain(85)
    params = tmp_path / 'mine.yaml'
    params.write_text('/follower1/follower:\n  ros__parameters:\n    leader_timeout: 0.321\n')
    bag = tmp_path / 'bag'
    proc = launch(installed, domain, tmp_path, 'scenario:=three_unicycles_leader_follower',
                  'lockstep:=true', 'duration:=0.5', f'record:={bag}', 'use_composition:=true',
                  f'params_file:={params}', 'log_level:=debug')
    out, _ = proc.communicate(timeout=300)
    assert wait_no_processes(domain) == []
    assert proc.returncode == 0 and 'Traceback' not in out, out[-3000:]
    assert 'robot_node' not in out, 'use_composition:=true started robot processes'
    assert re.search(r'\[DEBUG\] \[[\d.]+\] \[follower1\.follower\]: t 0\.\d+ s: optimal', out)
    scenario = load_scenario(SCEN / 'three_unicycles_leader_follower.yaml')
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=0.5), steps=50)


def test_without_autostart_the_run_starts_once_every_node_is_activated_by_hand(installed,
                                                                               tmp_path):
    domain = private_domain(86)
    proc = launch(installed, domain, tmp_path, 'scenario:=two_unicycles', 'lockstep:=true',
                  'duration:=0.3', 'autostart:=false')
    env = {**ros_env(domain), **{k: installed[k] for k in ('AMENT_PREFIX_PATH', 'PATH',
                                                           'PYTHONPATH')}}
    try:
        time.sleep(10)
        assert proc.poll() is None
        for node in ('/uni1/vehicle', '/uni2/vehicle', '/coord/coordinator', '/coord/monitor'):
            for label in ('configure', 'activate'):
                deadline = time.monotonic() + 60
                while True:             # the CLI's daemon needs a moment to see every node
                    done = subprocess.run([ROS2, 'lifecycle', 'set', node, label], env=env,
                                          capture_output=True, text=True, timeout=120)
                    if 'Node not found' not in done.stderr or time.monotonic() > deadline:
                        break
                    time.sleep(1.0)
                assert 'Transitioning successful' in done.stdout, (node, label, done)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        subprocess.run([ROS2, 'daemon', 'stop'], env=env, capture_output=True, timeout=60)
    assert wait_no_processes(domain) == []
    assert proc.returncode == 0, out[-3000:]
    assert 'two_unicycles: 31 steps' in out, out[-3000:]


def _safety_layer(installed, tmp_path, domain):
    """``safety_layer.launch.py`` of two unicycles that take their commands from a topic:
    ``(scenario document, the launch process, its environment)``."""
    import yaml
    doc = {'name': 'fleet', 'graph': 'undirected', 'dt': 0.05, 'duration': 0.0,
           'controller': {'distributed': True, 'deadlock': 'resolve'},
           'vehicles': [{'id': vid, 'model': 'unicycle', 'initial': initial,
                         'limits': {'v': [-0.5, 0.5], 'omega': [-2, 2]}, 'nominal': 'topic'}
                        for vid, initial in (('r0', [-1.0, 0.0, 0.0]),
                                             ('r1', [1.0, 0.0, 3.14159]))],
           'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(doc))
    keep = ('AMENT_PREFIX_PATH', 'PATH', 'PYTHONPATH')
    env = {**ros_env(domain), **{k: installed[k] for k in keep}}
    proc = subprocess.Popen([ROS2, 'launch', 'coord_ros', 'safety_layer.launch.py',
                             f'scenario:={path}', 'discovery_range:=LOCALHOST'], env=env,
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    return doc, proc, env


def test_sigterm_to_the_safety_layer_launch_ends_its_controllers(installed, tmp_path):
    """The safety layer's controllers command real bases: ``ros2 launch`` sent SIGTERM leaves
    none of them behind."""
    domain = private_domain(92)
    _, proc, _ = _safety_layer(installed, tmp_path, domain)
    lines, deadline = [], time.monotonic() + 120
    while time.monotonic() < deadline and sum('active: ' in ln for ln in lines) < 2:
        lines.append(proc.stdout.readline())
        if not lines[-1]:
            break
    started, left, stray, out = _terminated(proc, domain, lines)
    assert len(started) == 2, (started, out)
    assert left == [] and stray == [], (left, stray, out)


def test_the_safety_layer_launch_drives_a_base_to_a_goal_sent_with_the_ros2_cli(
        installed, tmp_path):
    """``safety_layer.launch.py`` starts only the controllers, which take the robots'
    odometry: bases written in the test (Odometry out, cmd_vel in) stand still without a
    command; a ``goal_pose`` sent with ``ros2 topic pub`` drives one there, and its latched
    ``goal_status`` reads SUCCEEDED. Ctrl-C ends the launch, no process left."""
    import math
    import rclpy
    from action_msgs.msg import GoalStatus
    from coord_ros.nodes.base import LATCHED_QOS
    from coord_ros.nodes.executor import make_executor, Spinner
    from ros_helpers import private_context
    from standins import Base
    domain = private_domain(91)
    doc, proc, env = _safety_layer(installed, tmp_path, domain)
    context = private_context(91)              # the same domain as the launch
    spinner = None
    try:
        world = rclpy.create_node('world', context=context)
        bases = {v['id']: Base(world, v['id'], v['initial']) for v in doc['vehicles']}
        statuses = []
        world.create_subscription(GoalStatus, '/r0/goal_status',
                                  lambda msg: statuses.append(msg.status), LATCHED_QOS)
        executor = make_executor(context=context)
        executor.add_node(world)
        spinner = Spinner(executor)
        time.sleep(8.0)                          # the controllers started; no command yet
        assert math.dist(bases['r0'].pose[:2], (-1.0, 0.0)) <= 1e-9
        pub = subprocess.run([ROS2, 'topic', 'pub', '--once', '-w', '1', '/r0/goal_pose',
                              'geometry_msgs/msg/PoseStamped',
                              '{header: {frame_id: map}, pose: {position: {x: -1.0, y: 1.0}}}'],
                             env=env, capture_output=True, text=True, timeout=60)
        assert pub.returncode == 0, pub.stdout + pub.stderr
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and GoalStatus.STATUS_SUCCEEDED not in statuses:
            time.sleep(0.1)
        assert GoalStatus.STATUS_SUCCEEDED in statuses, statuses
        assert math.dist(bases['r0'].pose[:2], (-1.0, 1.0)) <= 0.06
        assert math.dist(bases['r1'].pose[:2], (1.0, 0.0)) <= 1e-9      # no command: still
    finally:
        if spinner is not None:
            spinner.stop()
        os.killpg(proc.pid, signal.SIGINT)
        out = proc.communicate(timeout=60)[0]
        rclpy.shutdown(context=context)
    assert wait_no_processes(domain) == []
    assert 'goal of r0 accepted: [-1, 1]' in out, out
    assert 'Traceback' not in out and 'has died' not in out, out


def test_robots_launched_on_their_own_run_the_operators_lockstep_task(installed, tmp_path):
    """``robot.launch.py`` per robot, then ``operator.launch.py lockstep:=true``: equal to
    ``coord sim``; the robots' launches stay up for the next task, and ``ros2 lifecycle get``
    shows each robot's nodes back to unconfigured."""
    domain = private_domain(86)
    scenario = load_scenario(SCEN / 'three_unicycles_leader_follower.yaml')
    robots = [launch(installed, domain, tmp_path, 'scenario:=three_unicycles_leader_follower',
                     f'robot:={v}', file='robot.launch.py') for v in scenario.task.ids]
    try:
        bag = tmp_path / 'bag'
        proc = launch(installed, domain, tmp_path, 'scenario:=three_unicycles_leader_follower',
                      'lockstep:=true', 'duration:=1.5', f'record:={bag}',
                      file='operator.launch.py')
        out, _ = proc.communicate(timeout=240)
        assert 'graph up and active' in out and 'Traceback' not in out, out
        assert 'problem:' not in out and 'has died' not in out, out
        assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.5), steps=150)
        assert all(r.poll() is None for r in robots), 'a robot launch ended with the task'
        keep = ('AMENT_PREFIX_PATH', 'PATH', 'PYTHONPATH')
        env = {**ros_env(domain), **{k: installed[k] for k in keep}}
        got = subprocess.run([ROS2, 'lifecycle', 'get', '--no-daemon', '--spin-time', '3',
                              '/follower1/follower'], env=env,
                             capture_output=True, text=True, timeout=60)
        assert got.stdout.startswith('unconfigured'), got.stdout + got.stderr
    finally:
        for r in robots:
            os.killpg(r.pid, signal.SIGINT)
        ends = [r.communicate(timeout=60)[0] for r in robots]
    assert all('Traceback' not in e for e in ends), ends
    assert wait_no_processes(domain) == []
