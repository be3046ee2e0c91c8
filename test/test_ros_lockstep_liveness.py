"""Lock-step fails only for a node that is gone, never for one that is slow: a robot process
paused (SIGSTOP) for longer than the clock's stall report and then resumed lets the run go on,
and the run still equals ``coord sim`` (a killed one fails it at once: ``test_ros_lockstep``);
a twenty-robot lock-step run as processes on one core beside four busy processes ends and
equals ``coord sim``.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import json
import multiprocessing
import os
import signal
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.nodes.supervisor import (HEARTBEAT, HEARTBEAT_FIRST, HEARTBEAT_MAX,  # noqa: E402
                                        LOCKSTEP_SILENCE, resend_wait, STALL)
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


def test_a_stalled_tick_is_re_sent_ever_more_rarely():
    """A re-send makes every node answer again: the waits double, so that a machine slower
    than the wait is not flooded, and start from three typical steps at least."""
    assert resend_wait(True, 0, None) == HEARTBEAT_FIRST
    assert resend_wait(False, 0, None) == HEARTBEAT
    assert resend_wait(False, 0, 0.01) == pytest.approx(0.2)       # 20 quick steps
    assert resend_wait(False, 0, 0.5) == pytest.approx(1.5)        # 3 slow ones
    for typical in (None, 0.001, 0.01, 0.1, 0.5, 2.0):
        waits = [resend_wait(False, n, typical) for n in range(40)]
        assert all(b >= a for a, b in zip(waits, waits[1:]))
        assert waits[-1] == max(HEARTBEAT_MAX, 3.0 * (typical or 0.0))
        assert waits[1] == pytest.approx(min(2.0 * waits[0], waits[-1]))
        elapsed, sent = 0.0, 0          # a node silent until it counts as gone
        while elapsed < LOCKSTEP_SILENCE:
            elapsed += resend_wait(False, sent, typical)
            sent += 1
        assert sent <= 24, (typical, sent)
    first = [resend_wait(True, n, None) for n in range(6)]
    assert first == pytest.approx([HEARTBEAT_FIRST * 2 ** n for n in range(6)])


def test_a_twenty_robot_lockstep_run_beside_four_busy_processes_ends_and_equals_sim(tmp_path):
    """1.5 of the swap's 9 s, every process on one core: the run ends as it should, with one
    problem only, that the goals are not reached yet (a run that stops short of its goals is a
    failure, exit 1), and every step's status read as it came. A round of twenty answers
    takes longer there than a fixed re-send interval: re-sending at that rate stalled the run
    for good (7 steps in 70 s, then a node starved for 30 s); the re-sends back off."""
    domain = private_domain(83)
    bag = tmp_path / 'bag'
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})          # what this process starts inherits it
    try:
        hogs = [multiprocessing.Process(target=_hog, daemon=True) for _ in range(4)]
        for hog in hogs:
            hog.start()
        try:
            # twenty node processes starting on one core beside four busy ones took
            # 41-53 s here and over 70 s on a CI machine (the default start-up timeout)
            code, out = finished(start_bringup(TWENTY, domain, '--lockstep', '--duration',
                                               1.5, '--record', bag, '--startup-timeout',
                                               300), timeout=900)
        finally:
            for hog in hogs:
                hog.kill()
                hog.join()
    finally:
        os.sched_setaffinity(0, cores)
    problems = [line.strip() for line in out.splitlines() if 'problem:' in line]
    assert code == 1 and problems == ['problem: goals: 0 of 20 reached at the end'], out
    assert '150 steps' in out or '151 steps' in out, out
    assert wait_no_processes(domain) == []
    # the supervisor read the coordinator's statuses as they came, not a backlog behind
    # (read one a wait, a queue filled during startup left every step 'waiting')
    counts = json.loads((bag / 'summary.json').read_text())['status_counts']
    assert sorted(counts) == [f'u{i:02d}' for i in range(20)]
    assert all(c.get('optimal', 0) >= 148 for c in counts.values()), counts
    scenario = load_scenario(TWENTY)
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.5), steps=150)
