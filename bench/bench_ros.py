"""Benchmark of the ROS 2 stack (needs rclpy). Prints a table, then one JSON object.

    python bench/bench_ros.py [--quick]

* follower latency: free-running, the age of the newest leader state when the follower's
  command is stamped (includes waiting for the follower's timer); lock-step, the time between
  a leader state and the follower's command for the same step, both as received by a probe;
* lock-step speed: simulated seconds per wall second (three-unicycle case, 12-vehicle tree);
* rate held: follower commands per second over the nominal rate (composed and one process per
  robot), and the resident memory of each node process (``robot_node``: a vehicle and its
  follower).
"""
import argparse
import json
import os
from pathlib import Path
import re
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / 'config' / 'scenarios'
DOMAIN = 150 + os.getpid() % 40


def env():
    e = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    e.pop('ROS_LOCALHOST_ONLY', None)
    return e


def bringup(scenario, *args, probe=None, rss=False):
    cmd = [sys.executable, '-m', 'coord_ros', 'bringup', str(SCEN / scenario), '--domain-id',
           str(DOMAIN), *map(str, args)]
    proc = subprocess.Popen(cmd, env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    memory = {}
    if rss:
        time.sleep(8.0 if 'twentyone' not in str(scenario) else 25.0)
        memory = node_memory()
    out, _ = proc.communicate(timeout=900)
    return out, memory


def node_memory():
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
            environ = (entry / 'environ').read_bytes()
            status = (entry / 'status').read_text()
        except OSError:
            continue
        if 'coord_ros.nodes.' in cmd and f'ROS_DOMAIN_ID={DOMAIN}'.encode() in environ:
            kind = re.search(r'coord_ros\.nodes\.(?:start )?(\w+)', cmd).group(1)
            kb = int(re.search(r'VmRSS:\s+(\d+)', status).group(1))
            out.setdefault(kind, []).append(kb / 1024)
    return {k: round(statistics.median(v), 1) for k, v in out.items()}


def steps_and_time(out):
    """``(steps, wall seconds)`` of a run's summary; ``(0, 0.0)`` for a run that did not
    start."""
    m = re.search(r': (\d+) steps in ([\d.]+) s', out)
    return (int(m.group(1)), float(m.group(2))) if m else (0, 0.0)


def follower_counts(out):
    return [int(x) for x in re.findall(r'\boptimal (\d+)', out)]


class Probe:
    """A node in this process recording leader states and follower commands with receive
    times."""

    def __init__(self, leader='leader', follower='follower1'):
        os.environ.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        import rclpy
        from geometry_msgs.msg import TwistStamped
        from sensor_msgs.msg import JointState
        self.rclpy = rclpy
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_probe', context=self.context)
        self.leader, self.cmd = [], []
        qos = 200
        self.node.create_subscription(JointState, f'/{leader}/state', lambda m: self.leader.append(
            (time.monotonic_ns(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
             len(m.velocity))), qos)
        self.node.create_subscription(
            TwistStamped, f'/{follower}/cmd_vel', lambda m: self.cmd.append(
                (time.monotonic_ns(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)),
            qos)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.running = False
        self.thread.join(2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def latency_free(probe):
    leader = sorted(s for _, s, v in probe.leader if v)
    out = []
    for _, stamp in probe.cmd:
        i = np.searchsorted(leader, stamp, side='right') - 1
        if i >= 0:
            out.append((stamp - leader[i]) * 1e-6)
    return out


def latency_lockstep(probe):
    first_leader = {}
    for recv, stamp, v in probe.leader:
        if v:
            first_leader.setdefault(stamp, recv)
    first_cmd = {}
    for recv, stamp in probe.cmd:
        first_cmd.setdefault(stamp, recv)
    return [(first_cmd[s] - first_leader[s]) * 1e-6 for s in first_cmd if s in first_leader]


def pct(values, q):
    return round(float(np.percentile(values, q)), 3) if values else None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true')
    args = parser.parse_args()
    dur = 10 if args.quick else 20
    result = {}

    probe = Probe()
    out, memory = bringup('three_unicycles_leader_follower.yaml', '--duration', dur, rss=True)
    lat = latency_free(probe)
    probe.close()
    counts = follower_counts(out)
    result['free_running_processes'] = {
        'latency_ms_median': pct(lat, 50), 'latency_ms_p99': pct(lat, 99),
        'follower_rate_held': round(min(counts) / (dur * 100.0), 3) if counts else None,
        'rss_mb_median_by_node': memory}

    probe = Probe()
    out, _ = bringup('three_unicycles_leader_follower.yaml', '--lockstep', '--duration', dur)
    lat = latency_lockstep(probe)
    probe.close()
    steps, wall = steps_and_time(out)
    result['lockstep_processes'] = {
        'latency_ms_median': pct(lat, 50), 'latency_ms_p99': pct(lat, 99),
        'speed_x_real_time': round((steps - 1) * 0.01 / wall, 2)}
    out, _ = bringup('three_unicycles_leader_follower.yaml', '--lockstep', '--composed',
                     '--duration', dur)
    steps, wall = steps_and_time(out)
    result['lockstep_composed_speed_x_real_time'] = round((steps - 1) * 0.01 / wall, 2)
    out, _ = bringup('three_unicycles_leader_follower.yaml', '--lockstep', '--composed',
                     '--executor', 'single', '--duration', dur)
    steps, wall = steps_and_time(out)
    result['lockstep_composed_rclpy_executor_speed_x_real_time'] = round(
        (steps - 1) * 0.01 / wall, 2)
    out, _ = bringup('tree_twelve.yaml', '--lockstep', '--composed', '--duration', dur)
    steps, wall = steps_and_time(out)
    result['tree_twelve_lockstep_composed_speed_x_real_time'] = round((steps - 1) * 0.05 / wall,
                                                                      2)
    # one process per robot: the 21-vehicle tree, 21 robot processes
    out, _ = bringup('tree_twentyone.yaml', '--lockstep', '--duration', dur)
    steps, wall = steps_and_time(out)
    result['tree_twentyone_lockstep_processes_speed_x_real_time'] = (
        round((steps - 1) * 0.05 / wall, 2) if steps > 1 else None)
    for tree in ('tree_twelve', 'tree_twentyone'):
        for mode in ('--composed', None):
            extra = [mode] if mode else []
            probe = Probe('car', 'u1')
            out, memory = bringup(f'{tree}.yaml', '--duration', dur, *extra, rss=not mode)
            lat = latency_free(probe)
            probe.close()
            counts = follower_counts(out)
            key = f'{tree}_free_running_' + ('composed' if mode else 'processes')
            result[key] = {
                'follower_rate_held_min': round(min(counts) / (dur * 20.0), 3) if counts
                else None,
                'follower_rate_held_median': round(statistics.median(counts) / (dur * 20.0), 3)
                if counts else None,
                'follower1_latency_ms_median': pct(lat, 50),
                'follower1_latency_ms_p99': pct(lat, 99)}
            if memory:
                result[key]['rss_mb_median_by_node'] = memory

    print('ROS 2 stack (Fast DDS, localhost, this machine)')
    for key, value in result.items():
        print(f'  {key}: {value}')
    print(json.dumps(result))


if __name__ == '__main__':
    main()
