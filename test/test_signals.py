"""Signals sent to the one process, as ``timeout``, systemd, a job scheduler or
``kill -INT PID`` send them (a terminal's Ctrl-C goes to the whole group): every long-running
command stops promptly, writes what was done, marked interrupted, and exits 130 (SIGINT) or
143 (SIGTERM), without a traceback and without leaving a process behind.

The signal goes after the process has used enough CPU to be at work (``wait_cpu``), not after
a fixed wait, so that a busy machine does not move it into the imports.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from processes import cpu_seconds, group_left, wait_cpu
from ros_helpers import private_domain, probe_node, ros_env, SCEN, within

THREE = SCEN / 'three_unicycles_leader_follower.yaml'
SIGNALS = pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM],
                                  ids=['SIGINT', 'SIGTERM'])


def start(*args, env=None, stderr=subprocess.PIPE):
    return subprocess.Popen([sys.executable, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=stderr, text=True, start_new_session=True, env=env)


def ended(proc):
    """For an assertion's message: end ``proc`` (and its group) now and return its output."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    return proc.communicate()


def stopped(proc, sig, timeout=60):
    """Send ``sig`` to the one process, wait for it; ``(exit code, stdout, stderr)``."""
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert not group_left(proc.pid), 'a process of the command was left behind'
    return proc.returncode, out, err


@SIGNALS
def test_sim_writes_the_partial_run(tmp_path, sig):
    out_dir = tmp_path / 'run'
    proc = start('-m', 'coord_ros', 'sim', THREE, '--out', out_dir, '--duration', 2000,
                 '--no-progress')
    assert wait_cpu(proc, 3.0), ended(proc)        # imports take ~1.3 s of CPU
    code, out, err = stopped(proc, sig)
    assert code == 128 + sig, err
    assert 'Traceback' not in out + err, err
    summary = json.loads((out_dir / 'summary.json').read_text())
    assert 0 < summary['steps'] < 200001
    reason = summary['reasons']['simulator']
    assert 'interrupted after' in reason and sig.name in reason, reason
    rows = (out_dir / 'timeseries.csv').read_text().splitlines()
    assert len(rows) == summary['steps'] + 1
    assert 'interrupted after' in out


@SIGNALS
@pytest.mark.parametrize('command', ['coord', 'vehicle_node'])
def test_a_signal_during_the_imports_ends_quietly(sig, command, tmp_path):
    """Before a command's own handling is in place (rclpy and numpy take about a second to
    import), a signal still ends it quietly with 130 or 143."""
    domain = private_domain(60)
    args = (['-m', 'coord_ros', 'sim', THREE, '--out', tmp_path / 'r', '--duration', 2000,
             '--no-progress'] if command == 'coord'
            else ['-m', 'coord_ros.nodes.start', 'vehicle_node'])
    proc = start(*args, env=ros_env(domain))
    assert wait_cpu(proc, 0.15)
    code, out, err = stopped(proc, sig)
    assert code == 128 + sig, (code, err)
    assert 'Traceback' not in out + err, err


@pytest.mark.parametrize('cpu', [0.1, 0.3, 0.5, 0.7, 0.9, 1.2, 1.6])
def test_a_signal_anywhere_in_a_robot_process_start_up_ends_it_quietly(cpu):
    """SIGINT at any point of a robot process's start-up (imports, rclpy's initialisation,
    building its nodes; reached by the CPU it has used, whatever the load): exit 130 within
    2 s, no traceback (a SystemExit raised inside an extension's import came out as
    ``ImportError: initialization failed``)."""
    domain = private_domain(64)
    proc = start('-m', 'coord_ros.nodes.start', 'robot_node', 'vehicle', 'follower',
                 '--ros-args', '-r', '__ns:=/follower1', '-p', f'scenario_file:={THREE}',
                 env=ros_env(domain))
    if not wait_cpu(proc, cpu):
        out, err = ended(proc)
        pytest.fail(f'ended before {cpu} s of CPU: {proc.returncode} {err}')
    t = time.monotonic()
    code, out, err = stopped(proc, signal.SIGINT)
    assert within('robot process start-up: exit after SIGINT [s]', time.monotonic() - t,
                  high=2.0)
    assert code == 130, (code, err)
    assert 'Traceback' not in out + err and 'Error' not in err, err


def _wait_publisher(node, topic, proc, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if node.count_publishers(topic) >= 1:
            return True
        time.sleep(0.1)
    return False


@SIGNALS
@pytest.mark.parametrize('executable', ['vehicle_node', 'follower_node'])
@pytest.mark.parametrize('launched', [False, True], ids=['alone', 'under-launch'])
def test_a_running_node_exits_with_the_signal_code(sig, executable, launched):
    """A node executable spinning (its publisher seen on the graph) ends on SIGINT or SIGTERM
    with 130 or 143; under the launch file (``COORD_ROS_SIGNAL_EXIT=zero``) with 0, which
    ros2 launch reports as a clean end."""
    pytest.importorskip('rclpy')
    offset = 61 + int(launched)
    env = ros_env(private_domain(offset))
    if launched:
        env['COORD_ROS_SIGNAL_EXIT'] = 'zero'
    ns, params = '/follower1', ['-p', f'scenario_file:={THREE}']
    if executable == 'vehicle_node':
        params = ['-p', 'initial_state:=[-1.5, 0.5, -0.3]']
    topic = f'{ns}/state' if executable == 'vehicle_node' else f'{ns}/cmd_vel'
    with probe_node(offset) as (probe, _):
        proc = start('-m', 'coord_ros.nodes.start', executable, '--ros-args', '-r',
                     f'__ns:={ns}', *params, env=env)
        assert _wait_publisher(probe, topic, proc), ended(proc)
        code, out, err = stopped(proc, sig)
    assert code == (0 if launched else 128 + sig), (code, err)
    assert 'Traceback' not in out + err, err


#: a vehicle node whose middleware hangs while it shuts down (as Fast DDS was seen to, once
#: in many runs, over static peers): releasing the interpreter's lock (a wait), or holding
#: it (a C call that does not return: here a regular expression that backtracks for ages)
HANGING_SHUTDOWN = """
import re, sys, time
import rclpy
import coord_ros.nodes.entry as entry
from coord_ros.nodes.vehicle_node import VehicleNode
entry.TEARDOWN_LIMIT, entry.TEARDOWN_GRACE = 1.0, 1.0
hang = {'released': lambda: time.sleep(600),
        'held': lambda: re.match('(a+)+$', 'a' * 64 + 'b')}[sys.argv[1]]
rclpy.try_shutdown = lambda *a, **k: hang()
sys.argv = ['vehicle_node', '--ros-args', '-r', '__ns:=/hang']
entry.run_node(VehicleNode, 'vehicle_node')
"""


@pytest.mark.parametrize('lock', ['released', 'held'])
def test_a_node_whose_middleware_hangs_at_shutdown_still_ends(lock):
    """SIGINT to a node process whose middleware never finishes shutting down: its stop
    command goes out, and after ``TEARDOWN_LIMIT`` (1 s here) it ends anyway with 130 and a
    line saying why, instead of hanging until it is killed; a hang that holds the
    interpreter's lock ends ``TEARDOWN_GRACE`` (1 s) later, with exit code 1 and the stack
    of the call that hung."""
    pytest.importorskip('rclpy')
    offset = 64
    env = ros_env(private_domain(offset))
    with probe_node(offset) as (probe, _):
        proc = start('-c', HANGING_SHUTDOWN, lock, env=env)
        assert _wait_publisher(probe, '/hang/state', proc), ended(proc)
        start_stop = time.monotonic()
        code, out, err = stopped(proc, signal.SIGINT, timeout=30)
        took = time.monotonic() - start_stop
    if lock == 'released':
        assert code == 130, (code, err)
        assert 'the clean-up did not finish within 1 s' in err, err
        assert 'Traceback' not in out + err, err
        # the limit and the process's own exit; beside two busy processes 1.025-1.048 s
        # (4 runs)
        assert within('ended after SIGINT [s]', took, low=0.9, high=5.0)
    else:
        assert code == 1, (code, err)
        assert 'Timeout' in err and 'in <lambda>' in err, err      # where it hung
        # the limit and the grace: beside two busy processes 2.024-2.070 s (4 runs)
        assert within('ended after SIGINT, lock held [s]', took, low=1.9, high=8.0)


@SIGNALS
def test_bringup_manager_stops_with_the_signal_code_and_its_summary(sig):
    """The launch file's manager, waiting for its nodes (none started here), stops on the
    signal, prints its summary and exits 130 or 143."""
    domain = private_domain(63)
    proc = start('-m', 'coord_ros.nodes.start', 'bringup_manager', THREE, env=ros_env(domain))
    deadline = time.monotonic() + 120
    first = ''
    while time.monotonic() < deadline and 'bringup_manager:' not in first:
        first = proc.stdout.readline()
        assert first or proc.poll() is None, ended(proc)
    code, out, err = stopped(proc, sig)
    assert code == 128 + sig, (code, out, err)
    assert 'Traceback' not in out + err, err
    assert 'three_unicycles_leader_follower: 0 steps (0 s simulated) in' in out, out


def test_sweep_on_dask_stops_cancels_and_writes_what_finished(tmp_path):
    """``coord sweep --dask``: SIGTERM to the sweep's process stops the sweep, cancels the
    futures on the cluster, writes the finished samples marked interrupted, exit 143; a SIGINT
    does the same with 130."""
    pytest.importorskip('dask.distributed')
    # the scheduler's log to a file: it logs each cancelled sweep's lost connection, and a
    # pipe no one reads fills and stops its event loop in the middle of a write (seen: the
    # check below waited on it for minutes)
    log = open(tmp_path / 'cluster.log', 'w')
    cluster = start('-c', 'import time\n'
                    'from dask.distributed import LocalCluster\n'
                    'c = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,'
                    ' protocol="tcp://", dashboard_address=None)\n'
                    'print(c.scheduler_address, flush=True)\n'
                    'time.sleep(600)\n', stderr=log)
    try:
        address = cluster.stdout.readline().strip()
        assert address.startswith('tcp://'), address
        from dask.distributed import Client
        for sig in (signal.SIGTERM, signal.SIGINT):
            out_dir = tmp_path / sig.name
            busy = cpu_seconds(cluster.pid)
            proc = start('-m', 'coord_ros', 'sweep', THREE, '--samples', 2000, '--duration',
                         2, '--vary', 'follower1.x=-2:-1', '--out', out_dir, '--dask',
                         address, '--no-progress')
            assert wait_cpu(cluster, busy + 4.0), ended(proc)   # samples under way
            code, out, err = stopped(proc, sig)
            assert code == 128 + sig, err
            assert 'Traceback' not in out + err, err
            summary = json.loads((out_dir / 'sweep.json').read_text())
            assert summary['interrupted'] is True
            assert 0 < summary['samples'] < 2000
            with Client(address, timeout=10) as client:        # nothing left running there
                deadline = time.monotonic() + 20
                while time.monotonic() < deadline and any(client.processing().values()):
                    time.sleep(0.2)
                assert not any(client.processing().values())
    finally:
        ended(cluster)
        log.close()
