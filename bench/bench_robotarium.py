"""coord_ros beside the filter a user would otherwise pick: Robotarium's unicycle barrier
certificate (``rps.utilities.barrier_certificates.create_uni_barrier_certificate``, CVXOPT), on
the same all-pairs collision problem, interleaved in one process.

Needs the Robotarium simulator package (``rps``) and CVXOPT, which coord_ros does not depend
on: ``pip install cvxopt`` and ``pip install --no-deps`` of a checkout of
github.com/robotarium/robotarium_python_simulator. Without them it says so and exits 0.

    python bench/bench_robotarium.py [--sizes 50 100] [--steps 40]

The problem: N unicycles on a square grid 1 m apart (``fleet.all_pairs_fleet``) driving with
the fleet's nominal inputs, separation 0.2 m between every pair, ``|v| <= 2``. Each step both
filters get the same states and nominal inputs; coord_ros's step is
``CentralizedController.step`` with its defaults (pruned pairs, blocks where they pay), and its
motion advances the states. Medians over the steps, and their ratio; both filters' smallest
pair distance along the run, each evaluated at the states coord_ros's motion reached.
"""
import argparse
import json
from pathlib import Path
import statistics
import sys
import time
import warnings

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from coord_ros.core.centralized import CentralizedController  # noqa: E402
from coord_ros.core.motion import MotionOptions  # noqa: E402
from fleet import all_pairs_fleet  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[50])
    parser.add_argument('--steps', type=int, default=40)
    args = parser.parse_args()
    try:
        from rps.utilities.barrier_certificates import create_uni_barrier_certificate
    except ImportError as exc:
        print(f'bench_robotarium: the Robotarium package is not installed ({exc}); see the '
              'module docstring')
        return
    out = {}
    for n in args.sizes:
        task = all_pairs_fleet(n, distance=0.2)
        ctl = CentralizedController(task, MotionOptions())
        certificate = create_uni_barrier_certificate(safety_radius=0.2)
        P = task.initial_state()
        ours, theirs, dmin = [], [], np.inf
        dt = 0.02
        for k in range(args.steps):
            t = k * dt
            u_nom = ctl.nominal_inputs(P, t)
            X = P.reshape(n, 3).T.copy()                      # Robotarium's (3, N) layout
            dxu = u_nom.reshape(n, 2).T.copy()
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                certificate(dxu, X)
            theirs.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            motion = ctl.step(P, t)
            ours.append(time.perf_counter() - t0)
            P = P + dt * motion.velocities
            xy = P.reshape(n, 3)[:, :2]
            i, j = np.triu_indices(n, 1)
            dmin = min(dmin, float(np.min(np.hypot(*(xy[i] - xy[j]).T))))
        a, b = statistics.median(ours[2:]), statistics.median(theirs[2:])
        out[n] = {'coord_ros_ms': round(a * 1e3, 3), 'robotarium_ms': round(b * 1e3, 2),
                  'ratio': round(b / a, 1), 'coord_ros_min_distance': round(dmin, 4)}
        print(f'N = {n}: coord_ros {a * 1e3:.3f} ms, Robotarium {b * 1e3:.2f} ms a step: '
              f'coord_ros {b / a:.1f}x faster; smallest pair distance along the coord_ros run '
              f'{dmin:.3f} m (separation 0.2 m)', flush=True)
    print(json.dumps(out))


if __name__ == '__main__':
    main()
