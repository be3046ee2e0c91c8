"""Crowds that must get home: antipodal swaps of 8, 16, 32 and 50 vehicles (single
integrators, unicycles, half of each; with ``--models`` also cars, cars beside single
integrators, cars beside boats and boats alone, ``coord_ros.swarms.MIXES``), 0.3 m between
every pair, go-to-point nominals (a boat's written as formulas of its own state).

For each swap, up to three runs of the centralized filter (Theorems 1-2, one QP a step):
* ``bias 0.5``: the hand-tuned roundabout in the nominal, deadlock handling off (how
  ``swap_twenty`` arrived before deadlock resolution; not for boats, whose nominal has none);
* ``resolve``: no bias, the default deadlock resolution, the scenario's nominals;
* ``api``: no bias, the default resolution (not told the user's heading gain), a user's own
  nominal with heading gain 4 passed as numbers to ``CentralizedController.step``
  (``coord_ros.swarms.turn_then_drive``; single integrators and unicycles only).
Each prints the time the last vehicle came within 0.05 m of its goal (run until all have, at
most ``LIMIT`` s), the closest any pair came (brute force at every step), the median step,
and the ratio of the resolved arrival to the biased one. One JSON line at the end.

    python bench/bench_deadlock.py [--quick] [--models]
"""
import json
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coord_ros.core.centralized import CentralizedController  # noqa: E402
from coord_ros.core.progress import GOAL_TOLERANCE  # noqa: E402
from coord_ros.core.scenario import parse_scenario  # noqa: E402
from coord_ros.core.simulation import Simulator  # noqa: E402
from coord_ros.swarms import antipodal_swap, turn_then_drive  # noqa: E402

LIMIT = 60.0


def run(n, mix, how):
    doc = antipodal_swap(n, mix, bias=0.5 if how == 'bias 0.5' else 0.0,
                         deadlock='off' if how == 'bias 0.5' else 'resolve')
    scenario = parse_scenario(doc)
    task, dt = scenario.task, scenario.dt
    options = scenario.options
    sim = Simulator(task, options, dt)
    controller = CentralizedController(task, options)
    goals = {v['id']: (-v['initial'][0], -v['initial'][1]) for v in doc['vehicles']}
    user = turn_then_drive(task, goals, heading_gain=4.0) if how == 'api' else None
    G = np.array(list(goals.values()))
    ix = np.array([task.state_slices[v].start for v in goals])
    P = task.initial_state()
    closest, steps, t = np.inf, [], 0.0
    eye = np.eye(n, dtype=bool)
    for k in range(int(LIMIT / dt) + 1):
        t = k * dt
        xy = np.stack([P[ix], P[ix + 1]], axis=1)
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        closest = min(closest, float(d[~eye].min()))
        if np.all(np.linalg.norm(xy - G, axis=1) <= GOAL_TOLERANCE):
            break
        t0 = time.perf_counter()
        motion = controller.step(P, t, user(P) if how == 'api' else None)
        steps.append(time.perf_counter() - t0)
        P = sim.advance(P, motion.inputs)
    arrived = bool(np.all(np.linalg.norm(np.stack([P[ix], P[ix + 1]], 1) - G, axis=1)
                          <= GOAL_TOLERANCE))
    return {'arrival_s': round(t, 2) if arrived else None, 'closest_m': round(closest, 4),
            'step_ms': round(statistics.median(steps) * 1e3, 3),
            'open_deadlocks': sum(e.end is None for e in controller.deadlock.log())}


#: The mixes that ``--models`` adds, and those the ``api`` runs' user controller drives.
MODELS = ('car', 'car_and_single_integrator', 'car_and_boat', 'boat')
USERS = ('single_integrator', 'unicycle', 'mixed')


def main():
    quick = '--quick' in sys.argv
    sizes = (8, 16) if quick else (8, 16, 32, 50)
    mixes = USERS + (MODELS if '--models' in sys.argv else ())
    out = {}
    print(f'{"N":>3s} {"mix":>17s} {"run":>9s} {"last arrival [s]":>17s} {"closest [m]":>12s} '
          f'{"step [ms]":>10s} {"ratio":>6s}')
    for n in sizes:
        for mix in mixes:
            base = None
            for how in ('bias 0.5', 'resolve', 'api'):
                if (how == 'api' and mix not in USERS) or (how == 'bias 0.5'
                                                           and 'boat' in mix):
                    continue
                r = run(n, mix, how)
                out[f'{n} {mix} {how}'] = r
                if how == 'bias 0.5':
                    base = r['arrival_s']
                ratio = (r['arrival_s'] / base if r['arrival_s'] and base else None)
                r['ratio'] = None if ratio is None else round(ratio, 3)
                arrival = f'{r["arrival_s"]:.2f}' if r['arrival_s'] else 'not all'
                print(f'{n:3d} {mix:>17s} {how:>9s} {arrival:>17s} {r["closest_m"]:12.4f} '
                      f'{r["step_ms"]:10.3f} {"" if ratio is None else f"{ratio:.2f}":>6s}',
                      flush=True)
    resolved = {k: r for k, r in out.items() if not k.endswith('bias 0.5')}
    ratios = [r['ratio'] for r in resolved.values() if r['ratio'] is not None]
    short = [k for k, r in resolved.items() if r['arrival_s'] is None]
    print(f'worst ratio resolved / biased, where the biased run arrived: '
          f'{max(ratios, default=np.nan):.2f} (target <= 1.5); resolved runs not all home: '
          f'{", ".join(short) or "none"}; closest pair over all runs: '
          f'{min(r["closest_m"] for r in out.values()):.4f} m (separation 0.3 m)')
    print(json.dumps(out))


if __name__ == '__main__':
    main()
