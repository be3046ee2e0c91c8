"""Starting and cleaning up ROS graphs in tests: a private domain, localhost-only discovery,
and a check that no process of the test is left behind."""
from contextlib import contextmanager
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

ROOT = Path(__file__).parents[1]
SCEN = ROOT / 'config' / 'scenarios'
#: what colcon builds the package from (a copy of these into a workspace's src/coord_ros)
SOURCES = ('package.xml', 'setup.py', 'setup.cfg', 'pyproject.toml', 'resource', 'coord_ros',
           'config', 'launch', 'README.md')


def within(name, value, low=None, high=None):
    """``low <= value <= high`` (either bound may be None), for an assertion on a figure that
    depends on scheduling. When ``COORD_MEASURE_LOG`` names a file, the figure and its bounds
    are appended to it as a JSON line: ``scripts/busy_spread.py`` runs the ROS tests beside
    two busy processes and prints each figure's spread, the numbers quoted beside the
    tolerances."""
    log = os.environ.get('COORD_MEASURE_LOG')
    if log:
        test = os.environ.get('PYTEST_CURRENT_TEST', '?').split(' ')[0]
        with open(log, 'a') as f:
            f.write(json.dumps({'test': test, 'name': name, 'value': float(value),
                                'low': low, 'high': high}) + '\n')
    return (low is None or low <= value) and (high is None or value <= high)


def private_domain(offset=0):
    """A ROS_DOMAIN_ID for this test run (100-199, from the pid, so parallel runs differ)."""
    return 100 + (os.getpid() + offset) % 100


def private_context(offset):
    """An initialised rclpy context for nodes in this process, in ``private_domain(offset)``,
    localhost-only. Shut it down with ``rclpy.shutdown(context=...)``."""
    import rclpy
    os.environ['ROS_DOMAIN_ID'] = str(private_domain(offset))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    context = rclpy.context.Context()
    rclpy.init(context=context)
    return context


def follower_graph(context, executor_kind='lean'):
    """follower1's follower and vehicle (three-unicycle case, leader timeout 0.1 s) and a
    probe node, on one executor of ``executor_kind``: ``(follower, vehicle, probe,
    executor)`` (the graph of ``test_ros_faults`` and of ``bench_executors``' restart check)."""
    import rclpy
    from rclpy.parameter import Parameter
    from coord_ros.nodes.executor import make_executor
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    follower = FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('scenario_file', value=str(SCEN / 'three_unicycles_leader_follower.yaml')),
        Parameter('leader_timeout', value=0.1), Parameter('diagnostics_period', value=0.0)])
    vehicle = VehicleNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('initial_state', value=[-1.5, 0.5, -0.32175])])
    probe = rclpy.create_node('probe', context=context)
    executor = make_executor(executor_kind, context)
    for node in (follower, vehicle, probe):
        executor.add_node(node)
    return follower, vehicle, probe, executor


@contextmanager
def probe_node(offset):
    """A ``probe`` node on a SingleThreadedExecutor in :func:`private_context` (offset), in
    the domain ``private_domain(offset)``: ``with probe_node(k) as (node, executor):``; node and
    context are gone afterwards."""
    import rclpy
    context = private_context(offset)
    node = rclpy.create_node('probe', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def ros_env(domain):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def start_bringup(scenario, domain, *args):
    cmd = [sys.executable, '-m', 'coord_ros', 'bringup', str(scenario), '--domain-id',
           str(domain), *[str(a) for a in args]]
    return subprocess.Popen(cmd, env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def stop(proc, sig=signal.SIGINT, timeout=60):
    """Signal a process and wait for it; kill it if it does not end. Returns (code, output)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


def read_until(proc, text):
    """The lines ``proc`` prints up to and with the first that holds ``text`` (all of them,
    if it ends first), as one string."""
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if text in line:
            break
    return ''.join(lines)


def finished(proc, timeout=300):
    """Wait for a process to end by itself; stop it (:func:`stop`) if it does not within
    ``timeout``. Returns ``(exit code, output)``."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        return stop(proc)
    return proc.returncode, out


def node_processes(domain):
    """PIDs of coord_ros node processes running in ``domain`` (read from /proc)."""
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
            if 'coord_ros' not in cmdline:
                continue
            environ = (entry / 'environ').read_bytes().split(b'\0')
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain}'.encode() in environ:
            pids.append(int(entry.name))
    return pids


def wait_no_processes(domain, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not node_processes(domain):
            return []
        time.sleep(0.2)
    left = node_processes(domain)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return left


def in_process_rig(offset):
    """For a fixture: ``yield from in_process_rig(k)`` gives ``(context, add, executor)``
    (nodes in this process on one LeanExecutor in ``private_domain(k)``, ``add(node)`` adds and
    returns one) and destroys every added node and the context afterwards."""
    import rclpy
    from coord_ros.nodes.executor import LeanExecutor
    context = private_context(offset)
    nodes, executor = [], LeanExecutor(context=context)

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node
    yield context, add, executor
    executor.shutdown()
    for node in nodes:
        node.destroy_node()
    rclpy.shutdown(context=context)


def spin(executor, seconds, until=None):
    """Spin ``executor`` for ``seconds``, or until ``until()`` is true (then True; False if it
    never was; True without ``until``)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
        if until is not None and until():
            return True
    return until is None


def colcon_build(tmp_path, colcon):
    """Copy the package's sources into a workspace under ``tmp_path`` and ``colcon build``
    it; returns ``(completed process, install prefix of coord_ros)``."""
    import shutil
    src = tmp_path / 'src' / 'coord_ros'
    src.mkdir(parents=True)
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns('__pycache__'))
        else:
            shutil.copy(path, src / name)
    proc = subprocess.run([colcon, 'build', '--base-paths', str(tmp_path / 'src'),
                           '--build-base', str(tmp_path / 'build'),
                           '--install-base', str(tmp_path / 'install')],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    return proc, tmp_path / 'install' / 'coord_ros'


def assert_bag_equals_sim(bag, scenario, rec, steps=None, velocities=False):
    """Every vehicle's recorded ``state`` in ``bag`` equals the offline run ``rec`` (states,
    and velocities with ``velocities``) to 1e-9; with ``steps``, one committed state a step,
    ``k = 0..steps``. What every lock-step test compares against ``coord sim``."""
    import numpy as np
    from coord_ros.bag import read_states
    for vid, msgs in read_states(bag, scenario.task).items():
        sl = scenario.task.state_slices[vid]
        if steps is not None:
            k = [round(s / (scenario.dt * 1e9)) for s, _, _ in msgs]
            assert k == list(range(steps + 1)), vid        # one committed state a step
        P = np.array([p for _, p, _ in msgs])
        assert np.max(np.abs(P - rec.states[:, sl])) <= 1e-9, vid
        if velocities:
            D = np.array([d for _, _, d in msgs])
            assert np.max(np.abs(D - rec.velocities[:, sl])) <= 1e-9, vid
