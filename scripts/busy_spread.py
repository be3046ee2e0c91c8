"""Run tests beside busy processes and print the spread of every figure they check.

    .venv/bin/python scripts/busy_spread.py --runs 4                # the ROS tests, 4 times
    .venv/bin/python scripts/busy_spread.py --runs 3 -- test/       # the whole suite

Starts ``--hogs`` processes (default 2) that keep a core busy each, runs pytest ``--runs`` times
with ``COORD_MEASURE_LOG`` set, so that every ``within(...)`` check of a scheduling-dependent
figure (``test/ros_helpers.py``) is logged, and prints per figure the number of readings, the
smallest, median and largest, and the bounds it is held to. The tolerances in the ROS tests
quote these spreads. Exit 1 if any run failed. The tests import this checkout's ``coord_ros``
(``PYTHONPATH``), so a git worktree of another commit measures that commit.
"""
import argparse
import json
import multiprocessing
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]


def _hog():
    x = 0
    while True:
        x = (x * 1103515245 + 12345) % 2147483648


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=4)
    parser.add_argument('--hogs', type=int, default=2, help='busy processes beside the tests')
    parser.add_argument('--log', help='keep the readings in this JSON-lines file')
    parser.add_argument('pytest_args', nargs='*', help='after --: what pytest runs '
                        '(default: the ROS tests)')
    args = parser.parse_args(argv)
    targets = args.pytest_args or sorted(str(p) for p in (ROOT / 'test').glob('test_ros_*.py'))
    log = Path(args.log) if args.log else Path(tempfile.mkstemp(suffix='.jsonl')[1])
    if not args.log:
        log.write_text('')
    hogs = [multiprocessing.Process(target=_hog, daemon=True) for _ in range(args.hogs)]
    for h in hogs:
        h.start()
    results = []
    try:
        for k in range(args.runs):
            start = time.monotonic()
            proc = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                                   *targets], cwd=ROOT, capture_output=True, text=True,
                                  env={**os.environ, 'COORD_MEASURE_LOG': str(log),
                                       'PYTHONPATH': os.pathsep.join(
                                           [str(ROOT), os.environ.get('PYTHONPATH', '')])})
            tail = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ''
            results.append(proc.returncode)
            print(f'run {k + 1}: exit {proc.returncode} in {time.monotonic() - start:.0f} s: '
                  f'{tail}', flush=True)
            if proc.returncode:
                print('\n'.join(line for line in proc.stdout.splitlines()
                                if line.startswith(('FAILED', 'ERROR', 'E  '))), flush=True)
    finally:
        for h in hogs:
            h.terminate()
    readings = {}
    for line in log.read_text().splitlines():
        r = json.loads(line)
        key = (r['test'], r['name'])
        readings.setdefault(key, {'values': [], 'low': r['low'], 'high': r['high']})
        readings[key]['values'].append(r['value'])
    print(f'\n  {"figure":<44} {"n":>3} {"min":>9} {"median":>9} {"max":>9}  bounds')
    shown = None
    for (test, name), r in sorted(readings.items()):
        if test != shown:
            print(test.split('/')[-1])
            shown = test
        v = r['values']
        bounds = f'[{r["low"]}, {r["high"]}]'
        print(f'  {name:<44} {len(v):>3} {min(v):>9.4g} {statistics.median(v):>9.4g} '
              f'{max(v):>9.4g}  {bounds}')
    print(f'\n{sum(1 for c in results if c == 0)} of {len(results)} runs passed beside '
          f'{args.hogs} busy processes; readings in {log}')
    return 1 if any(results) else 0


if __name__ == '__main__':
    sys.exit(main())
