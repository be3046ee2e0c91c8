"""The ROS 2 stack in lock-step: equal to the offline simulation, recorded into a complete
rosbag2 bag (also after SIGINT), read back with ``rosbags``, drawn by ``coord plot``.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end.
"""
import json
import os
import signal
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from ros_helpers import (  # noqa: E402
    assert_bag_equals_sim, finished, private_context, private_domain, SCEN, start_bringup,
    wait_no_processes, within)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


def test_lockstep_run_equals_the_offline_simulation_records_every_topic_and_plots(tmp_path):
    from coord_ros.cli import main
    domain = private_domain(2)
    bag = tmp_path / 'bag'
    duration = 10.0                   # 1000 steps, half the case study
    proc = start_bringup(THREE, domain, '--lockstep', '--record', bag, '--duration', duration)
    code, out = finished(proc)
    assert code == 0, out
    assert wait_no_processes(domain) == []
    scenario = load_scenario(THREE)
    rec = simulate(scenario, duration=duration)
    n = int(round(duration / scenario.dt))
    assert_bag_equals_sim(bag, scenario, rec, steps=n, velocities=True)
    # the bag's scenario is the one run: its own duration, not the file's
    assert load_scenario(bag / 'scenario.yaml').duration == duration != scenario.duration
    counts = bag_counts(bag)
    # a tick re-sent after a stall repeats messages; every step is there at least once
    assert counts['/clock'] >= n + 1
    for v in ('leader', 'follower1', 'follower2'):
        assert counts[f'/{v}/state'] >= n + 1
        assert counts[f'/{v}/odom'] >= n + 1
    for v in ('follower1', 'follower2'):
        assert counts[f'/{v}/cmd_vel'] >= n + 1
    # measured beside two busy processes: 1.0 (5 runs)
    assert within('monitor messages per step', counts['/coord/constraints'] / n,
                  low=0.9)
    assert counts['/diagnostics'] >= 2
    # coord plot draws the bag; one without its scenario (as ros2 bag record writes it)
    # takes the scenario by its name
    assert main(['plot', str(bag), '--out', str(tmp_path / 'fig')]) == 0
    assert (tmp_path / 'fig' / 'trajectories.png').stat().st_size > 5000
    (bag / 'scenario.yaml').unlink()
    assert main(['plot', str(bag), '--out', str(tmp_path / 'fig2')]) == 2
    assert main(['plot', str(bag), '--out', str(tmp_path / 'fig2'), '--scenario',
                 THREE.stem]) == 0
    assert (tmp_path / 'fig2' / 'trajectories.png').stat().st_size > 5000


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
    assert 'Traceback' not in out, out
    summary = json.loads((bag / 'summary.json').read_text())       # marked interrupted
    assert summary['interrupted'] == sig.name and summary['exit_code'] == code
    assert summary['steps'] > 50
    assert wait_no_processes(domain) == []
    counts = bag_counts(bag)
    # about 3 s at 100 Hz; measured beside two busy processes: 699-1013 (5 runs each)
    assert within(f'leader states in 3 s, {sig.name}', counts['/leader/state'], low=51)
    assert within(f'commands in 3 s, {sig.name}', counts['/follower1/cmd_vel'], low=51)


@pytest.mark.parametrize('mode', [(), ('--lockstep',)], ids=['free-running', 'lockstep'])
def test_a_dying_node_stops_the_run_with_its_exit_code(mode):
    """A robot process killed: the run ends at once with its exit code (lock-step too, which
    otherwise waits for slow nodes however long they take)."""
    from ros_helpers import node_processes
    domain = private_domain(8 + len(mode))
    proc = start_bringup(THREE, domain, '--duration', 1000, *mode)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any('running' in line for line in lines):
            time.sleep(0.2)
        victims = [pid for pid in node_processes(domain)
                   if 'robot_node' in open(f'/proc/{pid}/cmdline').read()]
        assert victims
        killed = time.monotonic()
        os.kill(victims[0], signal.SIGKILL)
        proc.wait(timeout=60)
        took = time.monotonic() - killed
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=10)
    out = ''.join(lines)
    assert proc.returncode == 1, out
    assert 'exited with code -9' in out
    assert took < 10.0, took           # the exit is seen at once; then the run is stopped
    assert wait_no_processes(domain) == []


def test_a_lockstep_vehicle_runs_on_sim_time_and_steps_on_each_tick():
    """lockstep implies use_sim_time; a tick advances by exactly dt, a re-sent tick (1 ns
    later) repeats the state, a stale tick is ignored."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.executor import LeanExecutor
    from coord_ros.nodes.vehicle_node import VehicleNode
    context = private_context(14)
    dt = 0.01
    vehicle = VehicleNode(namespace='/leader', context=context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('dt', value=dt),
        Parameter('reference', value=['v=1', 'omega=0'])])
    probe = rclpy.create_node('probe', context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(vehicle)
    executor.add_node(probe)
    states = []
    probe.create_subscription(JointState, '/leader/state', states.append, 50)
    clock = probe.create_publisher(Clock, '/clock', 50)

    def spin(until, seconds=10.0):
        end = time.monotonic() + seconds
        while not until() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        return until()

    def send(ns):
        clock.publish(Clock(clock=rclpy.time.Time(nanoseconds=ns).to_msg()))
    try:
        assert vehicle.get_parameter('use_sim_time').value is True
        assert vehicle.get_clock().ros_time_is_active
        step = int(dt * 1e9)
        assert spin(lambda: clock.get_subscription_count() >= 1)
        # tick 0 is sent at 1 ns (a forward jump from the clock's initial 0), re-sent until
        # the vehicle answers (discovery may drop the first ones)
        sent = [0]

        def resend_tick0():
            sent[0] += 1
            send(sent[0])
            return len(states) >= 1
        assert spin(resend_tick0, 10.0)
        for ticks, ns in [(2, step), (3, 2 * step), (4, 2 * step + 1), (4, step + 5)]:
            send(ns)
            spin(lambda: len(states) >= ticks, 2.0)
        spin(lambda: False, 0.2)
        stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
        xs = [s.position[0] for s in states]
        assert stamps[-4:] == [0, step, 2 * step, 2 * step]          # the repeat, no stale tick
        assert xs[-4:] == pytest.approx([0.0, dt, 2 * dt, 2 * dt], abs=1e-12)   # v = 1 m/s
    finally:
        executor.shutdown()
        vehicle.destroy_node()
        probe.destroy_node()
        rclpy.shutdown(context=context)


def test_a_run_with_relaxed_steps_ends_with_exit_code_1_and_says_why(tmp_path):
    """Honest ends: a constant-speed follower that cannot keep its band
    behind a leader running away at 3 m/s relaxes its steps and the band grows past its
    tolerance: coord bringup exits 1 and names both."""
    import yaml
    doc = {'graph': 'leader_follower', 'dt': 0.02, 'duration': 2.0, 'vehicles': [
        {'id': 'lead', 'model': 'unicycle', 'initial': [0.0, 0.0, 0.0],
         'reference': {'v': '3', 'omega': '0'}},
        {'id': 'slow', 'model': 'constant_speed', 'speed': 1.0, 'leader': 'lead',
         'initial': [-1.5, 0.0, 0.0]}],
        'constraints': [{'type': 'distance_band', 'name': 'band', 'between': ['lead', 'slow'],
                         'lower': 1.0, 'upper': 2.0}]}
    path = tmp_path / 'chase.yaml'
    path.write_text(yaml.safe_dump(doc))
    domain = private_domain(5)
    code, out = finished(start_bringup(path, domain, '--lockstep', '--composed'))
    assert wait_no_processes(domain) == []
    assert code == 1, out
    assert 'problem: slow:' in out and 'relaxed steps' in out
    assert 'band.upper (distance_band) reached' in out and 'lock-step tolerance 1e-09' in out


def test_five_runs_end_without_a_traceback_from_any_node():
    """Honest ends: five normally ending runs at once (each in its own namespace of one
    domain), one process per node; no node's output (which coord bringup relays) holds a
    traceback, and every run ends with 0 or, when its (ungated) start let a row go past its
    tolerance (likelier with five runs sharing the machine), 1 with the problem named."""
    domain = private_domain(6)
    runs = [start_bringup(THREE, domain, '--duration', 0.5, '--namespace', f'/end{k}')
            for k in range(5)]
    for k, proc in enumerate(runs):
        code, out = finished(proc)
        assert 'Traceback' not in out and 'RuntimeError' not in out, f'run {k}:\n{out}'
        assert code == 0 or (code == 1 and 'problem:' in out), f'run {k}:\n{out}'
    assert wait_no_processes(domain) == []


@pytest.mark.parametrize('mode', [('--lockstep', '--composed'), ()])
def test_follower_status_counts_add_up_to_the_steps_of_the_run(mode):
    """Honest ends: each follower's status counts in the summary are per step
    of the run and add up to its steps (also free-running, where a follower's first
    diagnostics may come after the first steps: those count as waiting)."""
    import re
    domain = private_domain(7)
    code, out = finished(start_bringup(THREE, domain, *mode, '--duration', 2))
    assert wait_no_processes(domain) == []
    assert code in (0, 1), out
    steps = int(re.search(r': (\d+) steps \(', out).group(1))
    if mode:
        assert steps == 201
    else:                 # 2 s at 100 Hz; measured beside two busy processes: 200-201 (5 runs)
        assert within('free-running steps in 2 s', steps, low=150)
    lines = [ln for ln in out.splitlines() if re.match(r'\s+follower\d: ', ln)]
    assert len(lines) == 2, out
    for line in lines:
        counts = [int(n) for n in re.findall(r'[a-z_]+ (\d+)', line.split('(of')[0])]
        assert sum(counts) == steps, line
        assert f'(of {steps} steps)' in line


def test_a_heading_past_pi_is_published_wrapped_and_read_back_continuous(tmp_path):
    """The leader turns through 5 rad; its state messages carry theta in (-pi, pi]
    and read_states unwraps them, so the lock-step bag still equals coord sim to 1e-9."""
    import yaml
    from rosbags.highlevel import AnyReader
    raw = load_scenario(THREE).raw
    doc = dict(raw, duration=2.0)
    doc['vehicles'] = [dict(v) for v in raw['vehicles']]
    doc['vehicles'][0]['reference'] = {'v': '1', 'omega': '2.5'}
    path = tmp_path / 'turning.yaml'
    path.write_text(yaml.safe_dump(doc))
    domain = private_domain(9)
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(path, domain, '--lockstep', '--composed', '--record',
                                       bag))
    assert wait_no_processes(domain) == []
    assert code in (0, 1) and 'Traceback' not in out, out
    scenario = load_scenario(path)
    rec = simulate(scenario)
    assert rec.states[:, 2].max() > 4.5                      # the leader went past pi
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/leader/state']
        published = [reader.deserialize(raw_msg, c.msgtype).position[2]
                     for c, _, raw_msg in reader.messages(connections=conns)]
    assert published and all(-np.pi < th <= np.pi for th in published)
    assert_bag_equals_sim(bag, scenario, rec)


def test_bringup_takes_its_domain_without_changing_its_own_environment():
    """``coord bringup --domain-id`` reaches rclpy.init and the robots' environments,
    not this process's ``os.environ`` (here a process started without any ROS_ variable: the
    robots find the supervisor only if both use the domain asked for)."""
    import subprocess
    import sys
    domain = private_domain(17)
    env = {k: v for k, v in os.environ.items() if not k.startswith('ROS_')}
    code = ('import os, sys\n'
            'from coord_ros.cli import main\n'
            'before = dict(os.environ)\n'
            f'code = main(["bringup", {str(THREE)!r}, "--lockstep", "--duration", "0.3", '
            f'"--domain-id", "{domain}"])\n'
            'print("environment unchanged:", dict(os.environ) == before, "code:", code)\n')
    proc = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                          text=True, timeout=300, start_new_session=True)
    out = proc.stdout + proc.stderr
    assert 'environment unchanged: True code: 0' in out, out
    assert '30 steps' in out or '31 steps' in out, out
    assert wait_no_processes(domain) == []
