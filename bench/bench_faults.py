"""Largest constraint violation of the free-running three-unicycle stack against injected faults
on the followers' leader links (drop rate, delay). Prints a table and one JSON line.

    python bench/bench_faults.py [--duration 10]
"""
import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'config' / 'scenarios' / 'three_unicycles_leader_follower.yaml'
DOMAIN = 190 + os.getpid() % 30


def run(drop, delay, duration):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out = subprocess.run([sys.executable, '-m', 'coord_ros', 'bringup', str(SCENARIO),
                          '--duration', str(duration), '--domain-id', str(DOMAIN),
                          '--drop', str(drop), '--delay', str(delay)],
                         env=env, capture_output=True, text=True, timeout=600).stdout
    worst = {}
    for name, value in re.findall(r'^\s+(\S+)\s+inequality max violation (\S+)', out, re.M):
        worst[name] = float(value)
    return max(worst.values()) if worst else float('nan'), worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0)
    args = parser.parse_args()
    drops = (0.0, 0.2, 0.5, 0.8)
    delays = (0.0, 0.02, 0.05)
    table = {}
    for delay in delays:
        for drop in drops:
            table[(drop, delay)] = run(drop, delay, args.duration)[0]
    print('largest inequality violation [row units] (rows: delay [s], columns: drop rate)')
    print('delay \\ drop ' + ''.join(f'{d:>10.1f}' for d in drops))
    for delay in delays:
        print(f'{delay:12.2f} ' + ''.join(f'{table[(d, delay)]:10.4f}' for d in drops))
    print(json.dumps({f'drop={d},delay={t}': v for (d, t), v in table.items()}))


if __name__ == '__main__':
    main()
