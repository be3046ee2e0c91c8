"""Liveness of unicycles under a planner whose commands come late: deadlock resolution reading a
planner's numbers (``nominal: topic``), offline and deterministic.

Each vehicle's planner is turn-then-drive straight at its goal (speed ``min(0.4, d) max(cos
err, 0)``, turn ``2 err``, the test stand-ins' planner) computed from the state ``late`` steps
(of 50 ms) before, as a planner on another computer sends it. Two problems:

- ``parked``: a unicycle whose way runs through a partner parked at its goal, touching it on
  its right (``side``: where it stands round the partner [rad]);
- ``swap N``: the antipodal swap of ``N`` unicycles on a circle of 1 m, 0.3 m apart.

Prints, per problem and lateness, when the last vehicle got within 0.1 m of its goal (or
``-`` for never within ``--duration``), the closest pair, and the count that never arrived
with the median arrival over all runs."""
import argparse
import math
import statistics
import sys
import time

import numpy as np

from coord_ros.core.scenario import parse_scenario
from coord_ros.swarms import late_planner

LIMITS = {'v': [-0.5, 0.5], 'omega': [-2.0, 2.0]}


def _doc(vehicles, duration):
    return {'name': 'late_planner', 'graph': 'undirected', 'dt': 0.05, 'duration': duration,
            'controller': {'distributed': True, 'deadlock': 'resolve'},
            'vehicles': [{'id': vid, 'model': 'unicycle', 'nominal': 'topic',
                          'initial': list(pose), 'limits': LIMITS} for vid, pose in vehicles],
            'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}


def parked(side, duration):
    """(scenario document, goals): r1 touching r2, parked at its goal (0, 1), at ``side``."""
    goal = (-0.707, 0.707)
    x, y = 0.303 * math.cos(side), 1.0 + 0.303 * math.sin(side)
    vehicles = [('r1', (x, y, math.atan2(goal[1] - y, goal[0] - x))), ('r2', (0.0, 1.0, 0.0))]
    return _doc(vehicles, duration), {'r1': goal, 'r2': (0.0, 1.0)}


def swap(n, duration):
    """(scenario document, goals): ``n`` unicycles on a circle of 1 m facing its centre."""
    vehicles, goals = [], {}
    for k in range(n):
        a = 2 * math.pi * k / n
        x, y = -math.cos(a), -math.sin(a)
        vehicles.append((f'r{k}', (x, y, math.atan2(-y, -x))))
        goals[f'r{k}'] = (-x, -y)
    return _doc(vehicles, duration), goals


def run(doc, goals, late):
    """(last arrival [s] or None, closest pair [m], wall time [s])."""
    scenario = parse_scenario(doc)
    task = scenario.task
    sim = late_planner(scenario, goals, late)
    start = time.perf_counter()
    rec = sim.run(int(round(doc['duration'] / scenario.dt)))
    wall = time.perf_counter() - start
    S = np.asarray(rec.states)[:rec.recorded]
    xy = np.stack([S[:, task.state_slices[v.id].start:task.state_slices[v.id].start + 2]
                   for v in task.vehicles], axis=1)
    g = np.array([goals[v.id] for v in task.vehicles])
    home = np.all(np.linalg.norm(xy - g[None], axis=2) <= 0.1, axis=1)
    d = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)
    d[:, np.arange(len(g)), np.arange(len(g))] = np.inf
    arrived = float(np.asarray(rec.t)[np.argmax(home)]) if home.any() else None
    return arrived, float(d.min()), wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--late', type=int, nargs='+', default=[0, 1, 2, 4, 6, 8],
                    help='planner lateness [steps of 50 ms] (default: 0 1 2 4 6 8)')
    ap.add_argument('--sides', type=float, nargs='+', default=[-0.5, -0.8, -1.1, 2.6, 3.4],
                    help='where the blocked unicycle stands round the parked one [rad]')
    ap.add_argument('--swaps', type=int, nargs='+', default=[4, 6, 8])
    ap.add_argument('--duration', type=float, default=30.0, help='at most this long [s]')
    args = ap.parse_args(argv)
    problems = [(f'parked {s:+.1f}', parked(s, args.duration)) for s in args.sides]
    problems += [(f'swap {n}', swap(n, args.duration)) for n in args.swaps]
    print(f'{"problem":>12} ' + ' '.join(f'{"late " + str(k):>8}' for k in args.late)
          + '  closest [m]')
    arrivals, never = [], 0
    for name, (doc, goals) in problems:
        cells, closest = [], math.inf
        for late in args.late:
            arrived, pair, _ = run(doc, goals, late)
            closest = min(closest, pair)
            cells.append('-' if arrived is None else f'{arrived:.2f}')
            never += arrived is None
            arrivals.append(args.duration * 3 if arrived is None else arrived)
        print(f'{name:>12} ' + ' '.join(f'{c:>8}' for c in cells) + f'  {closest:.4f}',
              flush=True)
    print(f'never arrived: {never} of {len(arrivals)}; median last arrival '
          f'{statistics.median(arrivals):.2f} s (a run that never arrived counts as '
          f'{args.duration * 3:g} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
