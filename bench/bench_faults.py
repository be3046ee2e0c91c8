"""Largest constraint violation of the free-running three-unicycle stack against injected faults
on the followers' leader links (drop rate, delay) and against CPU load (busy processes beside
the run). Prints tables and one JSON line.

    python bench/bench_faults.py [--duration 10] [--quick]

``--quick``: only the cells the follower latency study needs (no fault, 0.05 s delay, two
hogs), split into band rows [m^2] and cone rows [m].
"""
import argparse
import json
import multiprocessing
import os
from pathlib import Path
import re
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'config' / 'scenarios' / 'three_unicycles_leader_follower.yaml'
DOMAIN = 190 + os.getpid() % 30


def _busy():
    while True:
        pass


def run(drop, delay, duration, hogs=0):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    busy = [multiprocessing.Process(target=_busy, daemon=True) for _ in range(hogs)]
    for p in busy:
        p.start()
    try:
        out = subprocess.run([sys.executable, '-m', 'coord_ros', 'bringup', str(SCENARIO),
                              '--duration', str(duration), '--domain-id', str(DOMAIN),
                              '--drop', str(drop), '--delay', str(delay)],
                             env=env, capture_output=True, text=True, timeout=600).stdout
    finally:
        for p in busy:
            p.terminate()
            p.join()
    worst = {}
    for name, value in re.findall(r'^\s+(\S+)\s+inequality max violation (\S+)', out, re.M):
        worst[name] = float(value)
    return max(worst.values()) if worst else float('nan'), worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--quick', action='store_true', help='only the issue-9 cells')
    args = parser.parse_args()
    quick = {}
    for label, drop, delay, hogs in (('no fault', 0.0, 0.0, 0), ('delay 0.05 s', 0.0, 0.05, 0),
                                     ('two busy processes', 0.0, 0.0, 2)):
        _, worst = run(drop, delay, args.duration, hogs)
        bands = max((v for k, v in worst.items() if k.startswith('band')), default=float('nan'))
        cones = max((v for k, v in worst.items() if k.startswith('view')), default=float('nan'))
        quick[label] = {'band_m2': bands, 'cone_m': cones}
    print('largest violation, three-unicycle free-running run (band rows [m^2], cone rows [m])')
    for label, v in quick.items():
        print(f'{label:>20s}  band {v["band_m2"]:.4f}  cone {v["cone_m"]:.4f}')
    if args.quick:
        print(json.dumps(quick))
        return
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
