"""Centralized step (Theorems 1-2 with motion generation) at scale: N = 10, 100, 1000 unicycles
in a chain of distance bands plus nearest-neighbour separation, sparse matrices end to end and
the sparse backend that ``auto`` picks. Prints a table, the growth exponent, and one JSON line.

    python bench/bench_scale.py
"""
import json
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from coord_ros.core.centralized import CentralizedController  # noqa: E402
from coord_ros.core.motion import MotionOptions  # noqa: E402
from fleet import fleet  # noqa: E402


def main():
    sizes = (10, 100, 1000)
    rows = {}
    for n in sizes:
        task = fleet(n)
        P = task.initial_state()
        for solver in ('auto', 'clarabel'):
            ctl = CentralizedController(task, MotionOptions(solver=solver))
            motion = ctl.step(P, 0.0)
            reps = 21 if n <= 100 else 9
            times = []
            for _ in range(reps):
                t0 = time.perf_counter()
                motion = ctl.step(P, 0.1)
                times.append(time.perf_counter() - t0)
            rows[(n, solver)] = (statistics.median(times) * 1e3, motion.solve_time * 1e3,
                                 motion.solver, motion.status, len(task.constraints))
    print(f'{"N":>6s} {"solver":>9s} {"step [ms]":>10s} {"solve [ms]":>11s} {"status":>8s} '
          f'{"constraints":>11s}')
    for (n, solver), (step, solve, name, status, m) in rows.items():
        print(f'{n:6d} {name:>9s} {step:10.2f} {solve:11.2f} {status:>8s} {m:11d}')
    auto = [rows[(n, 'auto')][0] for n in sizes]
    exponent = float(np.polyfit(np.log(sizes[1:]), np.log(auto[1:]), 1)[0])
    print(f'growth exponent of the auto step between N = 100 and 1000: {exponent:.2f}')
    print(json.dumps({'central_step_ms': {str(n): round(rows[(n, 'auto')][0], 2) for n in sizes},
                      'central_solver': {str(n): rows[(n, 'auto')][2] for n in sizes},
                      'clarabel_step_ms': {str(n): round(rows[(n, 'clarabel')][0], 2)
                                           for n in sizes},
                      'growth_exponent': round(exponent, 2)}))


if __name__ == '__main__':
    main()
