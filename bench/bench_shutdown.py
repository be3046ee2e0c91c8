"""How fast robot processes end on SIGINT: N idle ``robot_node`` processes (a vehicle and its
follower each, unconfigured as the launch file starts them) get SIGINT at once, as ``ros2
launch`` sends it at the end of a run; printed: the seconds until the first, the median and
the last has exited (launch escalates to SIGTERM after 5 s), and any traceback.

    .venv/bin/python bench/bench_shutdown.py --robots 20 --rounds 3
    PYTHONPATH=/path/to/other/checkout .venv/bin/python bench/bench_shutdown.py   # compare

The processes import this checkout's ``coord_ros`` unless ``PYTHONPATH`` names another.
"""
import argparse
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'config' / 'scenarios' / 'three_unicycles_leader_follower.yaml'


def round_of(n, domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('PYTHONPATH', str(ROOT))
    procs = [subprocess.Popen(
        [sys.executable, '-m', 'coord_ros.nodes.start', 'robot_node', 'vehicle', 'follower',
         '--ros-args', '-r', f'__ns:=/follower{1 + k % 2}_{k}', '-p', 'autostart:=false',
         '-p', f'scenario_file:={SCENARIO}'], env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True) for k in range(n)]
    time.sleep(max(5.0, 0.6 * n))               # every process up and idle
    t = time.monotonic()
    for p in procs:
        p.send_signal(signal.SIGINT)
    ends = {}
    while len(ends) < n and time.monotonic() - t < 30:
        for k, p in enumerate(procs):
            if k not in ends and p.poll() is not None:
                ends[k] = time.monotonic() - t
        time.sleep(0.005)
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()
    ends = list(ends.values()) + [30.0] * (n - len(ends))
    tracebacks = sum('Traceback' in p.stderr.read() for p in procs)
    return sorted(ends), tracebacks


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--robots', type=int, default=20)
    parser.add_argument('--rounds', type=int, default=3)
    args = parser.parse_args()
    print(f'bench_shutdown: {args.robots} idle robot processes, SIGINT to all at once '
          f'(coord_ros from {os.environ.get("PYTHONPATH", ROOT)})')
    for r in range(args.rounds):
        ends, tracebacks = round_of(args.robots, 120 + r)
        print(f'  round {r + 1}: first {ends[0]:.2f} s, median {statistics.median(ends):.2f} s, '
              f'last {ends[-1]:.2f} s after SIGINT; {tracebacks} tracebacks')


if __name__ == '__main__':
    main()
