"""Lock-step fails only for a node that is gone, never for one that is slow: a robot process
paused (SIGSTOP) for longer than the clock's stall report and then resumed lets the run go on,
and the run still equals ``coord sim`` (a killed one fails it at once: ``test_ros_lockstep``);
a twenty-robot lock-step run as processes beside four busy processes ends and equals ``coord
sim``.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import multiprocessing
import os
import signal
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.nodes.supervisor import LOCKSTEP_SILENCE, STALL  # noqa: E402
from ros_helpers import (assert_bag_equals_sim, finished, node_processes,  # noqa: E402
                         private_domain, SCEN, start_bringup, wait_no_processes)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'
TWENTY = SCEN / 'swap_twenty.yaml'


def _reading(proc):
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    return lines, reader


def _robot(domain, vid):
    for pid in node_processes(domain):
        cmdline = open(f'/proc/{pid}/cmdline').read()
        if 'robot_node' in cmdline and f'__ns:=/{vid}' in cmdline:
            return pid
    return None


def _wait_running(proc, lines, timeout=180):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if any('running' in line for line in lines):
            return True
        time.sleep(0.1)
    return False


def test_a_paused_robot_process_delays_a_lockstep_run_but_does_not_fail_it(tmp_path):
    assert STALL < 12.0 < LOCKSTEP_SILENCE
    domain = private_domain(81)
    bag = tmp_path / 'bag'
    proc = start_bringup(THREE, domain, '--lockstep', '--duration', 2.0, '--record', bag)
    lines, reader = _reading(proc)
    try:
        assert _wait_running(proc, lines), ''.join(lines)
        pid = _robot(domain, 'follower1')
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
        time.sleep(12.0)                  # longer than the old 10 s stall failure
        os.kill(pid, signal.SIGCONT)
        code, out = finished(proc, timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=10)
    out = ''.join(lines)
    assert code == 0, out
    assert 'waiting for' in out and 'slow nodes' in out, out     # the wait was reported
    assert wait_no_processes(domain) == []
    scenario = load_scenario(THREE)
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=2.0), steps=200)


def _hog():
    x = 0
    while True:
        x = (x * 1103515245 + 12345) % 2147483648


def test_a_twenty_robot_lockstep_run_beside_four_busy_processes_ends_and_equals_sim(tmp_path):
    """1.5 of the swap's 9 s: the run ends as it should, with one problem only, that the goals
    are not reached yet (a run that stops short of its goals is a failure, exit 1)."""
    domain = private_domain(83)
    bag = tmp_path / 'bag'
    hogs = [multiprocessing.Process(target=_hog, daemon=True) for _ in range(4)]
    for hog in hogs:
        hog.start()
    try:
        code, out = finished(start_bringup(TWENTY, domain, '--lockstep', '--duration', 1.5,
                                           '--record', bag), timeout=900)
    finally:
        for hog in hogs:
            hog.kill()
            hog.join()
    problems = [line.strip() for line in out.splitlines() if 'problem:' in line]
    assert code == 1 and problems == ['problem: goals: 0 of 20 reached at the end'], out
    assert '150 steps' in out or '151 steps' in out, out
    assert wait_no_processes(domain) == []
    scenario = load_scenario(TWENTY)
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.5), steps=150)
