"""The ROS 2 stack in lock-step: equal to the offline simulation, recorded into a complete
rosbag2 bag (also after SIGINT), read back with ``rosbags``, drawn by ``coord plot``.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end.
"""
import os
import signal
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.bag import read_states  # noqa: E402
from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from ros_helpers import (  # noqa: E402
    private_domain, SCEN, start_bringup, wait_no_processes)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


def test_lockstep_run_equals_the_offline_simulation_and_records_every_topic(tmp_path):
    domain = private_domain(2)
    bag = tmp_path / 'bag'
    proc = start_bringup(THREE, domain, '--lockstep', '--record', bag)
    code, out = _wait(proc)
    assert code == 0, out
    assert wait_no_processes(domain) == []
    scenario = load_scenario(THREE)
    rec = simulate(scenario)
    series = read_states(bag, scenario.task)
    for vid, msgs in series.items():
        sl = scenario.task.state_slices[vid]
        k = [round(s / (scenario.dt * 1e9)) for s, _, _ in msgs]
        assert k == list(range(scenario.n_steps + 1)), vid      # one committed state a step
        P = np.array([p for _, p, _ in msgs])
        D = np.array([d for _, _, d in msgs])
        assert np.max(np.abs(P - rec.states[:, sl])) <= 1e-9, vid
        assert np.max(np.abs(D - rec.velocities[:, sl])) <= 1e-9, vid
    counts = bag_counts(bag)
    # a tick re-sent after a stall repeats messages; every step is there at least once
    assert counts['/clock'] >= scenario.n_steps + 1
    for v in ('leader', 'follower1', 'follower2'):
        assert counts[f'/{v}/state'] >= scenario.n_steps + 1
        assert counts[f'/{v}/odom'] >= scenario.n_steps + 1
    for v in ('follower1', 'follower2'):
        assert counts[f'/{v}/cmd_vel'] >= scenario.n_steps + 1
    assert counts['/coord/constraints'] >= 0.9 * scenario.n_steps
    assert counts['/diagnostics'] >= 2


def _wait(proc, timeout=300):
    try:
        out, _ = proc.communicate(timeout=timeout)
    except Exception:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


def bag_counts(bag):
    """Messages per topic, counted by reading the bag, checked against metadata.yaml."""
    import yaml
    from rosbags.highlevel import AnyReader
    counted = {}
    with AnyReader([bag]) as reader:
        for conn, _, _ in reader.messages():
            counted[conn.topic] = counted.get(conn.topic, 0) + 1
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap' and meta['version'] == 8
    declared = {t['topic_metadata']['name']: t['message_count']
                for t in meta['topics_with_message_count']}
    assert {k: v for k, v in declared.items() if v} == counted
    assert meta['message_count'] == sum(counted.values())
    return counted


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_bag_is_complete_after_a_signal_and_no_process_is_left(tmp_path, sig):
    domain = private_domain(3 + 10 * int(sig == signal.SIGTERM))
    bag = tmp_path / 'bag'
    proc = start_bringup(THREE, domain, '--lockstep', '--record', bag, '--duration', 1000)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any('running' in line for line in lines):
        time.sleep(0.2)
    time.sleep(3.0)
    try:
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=10)
    code, out = proc.returncode, ''.join(lines)
    assert code == 128 + int(sig), out
    assert wait_no_processes(domain) == []
    counts = bag_counts(bag)
    assert counts['/leader/state'] > 50
    assert counts['/follower1/cmd_vel'] > 50


def test_plot_draws_a_recorded_bag(tmp_path):
    from coord_ros.cli import main
    domain = private_domain(4)
    bag = tmp_path / 'bag'
    code, out = _wait(start_bringup(THREE, domain, '--lockstep', '--record', bag,
                                    '--duration', 2))
    assert code == 0, out
    assert wait_no_processes(domain) == []
    assert main(['plot', str(bag), '--out', str(tmp_path / 'fig')]) == 0
    assert (tmp_path / 'fig' / 'trajectories.png').stat().st_size > 5000


def test_a_dying_node_stops_the_run_with_its_exit_code():
    from ros_helpers import node_processes
    domain = private_domain(8)
    proc = start_bringup(THREE, domain, '--duration', 1000)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any('running' in line for line in lines):
            time.sleep(0.2)
        victims = [pid for pid in node_processes(domain)
                   if 'vehicle_node' in open(f'/proc/{pid}/cmdline').read()]
        assert victims
        os.kill(victims[0], signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=10)
    out = ''.join(lines)
    assert proc.returncode == 1, out
    assert 'exited with code -9' in out
    assert wait_no_processes(domain) == []
