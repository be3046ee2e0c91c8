"""Benchmark of the core's hot paths. Prints a table, then one JSON object as its last line.

    python bench/bench_core.py            # full run (about a minute)
    python bench/bench_core.py --quick    # fewer repetitions

Figures are medians over repetitions in this one run; compare ratios within a run only.
"""
import argparse
import json
from pathlib import Path
import platform
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from coord_ros.core.centralized import CentralizedController  # noqa: E402
from coord_ros.core.leader_follower import make_follower_step  # noqa: E402
from coord_ros.core.motion import build_motion_problem, MotionOptions  # noqa: E402
from coord_ros.core.qp import available, solve  # noqa: E402
from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from fleet import all_pairs_fleet, fleet  # noqa: E402

SCENARIO = ROOT / 'config' / 'scenarios' / 'three_unicycles_leader_follower.yaml'


def median_time(fn, reps, inner=1):
    """Median seconds of one call of ``fn`` over ``reps`` batches of ``inner`` calls."""
    out = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        out.append((time.perf_counter() - t0) / inner)
    return statistics.median(out)


def follower_states(sc):
    """A realistic follower state: the three-unicycle run at t = 2 s (cone and band near)."""
    rec = simulate(sc, duration=2.0)
    P = rec.states[-1]
    t = float(rec.t[-1])
    lv = rec.velocities[-1][sc.task.state_slices['leader']]
    return sc.task.split(P), lv, t


def bench_follower(sc, reps):
    states, lv, t = follower_states(sc)
    step = make_follower_step(sc.task, 'follower1', sc.options, sc.gains)
    step(states, lv, t)
    whole = median_time(lambda: step(states, lv, t), reps, 2000)
    solves = [step(states, lv, t).solve_time for _ in range(4000)]
    rows = {'follower step (DAQP direct, preallocated)': whole * 1e6,
            'follower: solver time inside it (0 when a closed form holds)':
                statistics.median(solves) * 1e6}
    nom = step.nominal(states['follower1'].tolist(), states['leader'].tolist(), lv.tolist(), t)
    bulk = median_time(lambda: step.bulk(states, lv, t, nom), reps, 300)
    rows['follower step, bulk layout path (numpy fill, daqp)'] = bulk * 1e6
    problem = build_motion_problem(sc.task, states, t, ('follower1',),
                                   sc.task.responsible('follower1'),
                                   {'follower1': np.asarray(nom)}, sc.options, {'leader': lv},
                                   sparse=False)
    solvers = {}
    for name in ['daqp', 'proxsuite'] + [s for s in available() if s.startswith('qpsolvers:')]:
        sol = solve(problem.qp, name)
        if not sol.found:
            solvers[name] = None
            continue
        solvers[name] = median_time(lambda: solve(problem.qp, name), reps, 100) * 1e6
    return whole * 1e6, statistics.median(solves) * 1e6, rows, solvers


def bench_central(ns, reps):
    out, solve_alone, by_solver = {}, {}, {}
    for n in ns:
        task = fleet(n)
        P = task.initial_state()
        ctl = CentralizedController(task, MotionOptions())
        m = ctl.step(P, 0.0)
        inner = 50 if n <= 30 else 3
        out[n] = median_time(lambda: ctl.step(P, 0.1), reps, inner) * 1e3
        solve_alone[n] = statistics.median(ctl.step(P, 0.1).solve_time for _ in range(7)) * 1e3
        by_solver[n] = {'auto': m.solver}
        states = task.split(P)
        from coord_ros.core.nominal import input_nominal
        u_nom = ctl.nominal_inputs(P, 0.1)
        nominal = {v.id: input_nominal(v.model, states[v.id], u_nom[task.input_slices[v.id]])
                   for v in task.vehicles}
        reference = None
        for name in ('clarabel', 'daqp', 'osqp', 'proxqp'):
            if (name == 'daqp' and n > 100) or (name in ('proxqp', 'clarabel') and n > 300):
                continue
            opts = MotionOptions(solver=name)
            problem = build_motion_problem(task, states, 0.1, task.ids, task.constraints,
                                           nominal, opts)
            sol = solve(problem.qp, name)
            if not sol.found:
                by_solver[n][name] = None
                continue
            by_solver[n][name] = median_time(lambda: solve(problem.qp, name), reps,
                                             20 if n <= 30 else 2) * 1e3
            if reference is None:
                reference = sol.x
            else:
                by_solver[n][name + ' |x-x_clarabel|'] = float(np.max(np.abs(sol.x - reference)))
    return out, solve_alone, by_solver


def bench_crossover(reps, ns=(20, 50, 100, 150, 200, 300, 400, 500)):
    """Whole centralized step, dense DAQP against sparse OSQP, by fleet size: where ``auto``
    should switch (``AUTO_DENSE_MAX`` in coord_ros/core/qp/solvers.py, in variables)."""
    out = {}
    for n in ns:
        task = fleet(n)
        P = task.initial_state()
        row = {}
        for name in ('daqp', 'osqp'):
            ctl = CentralizedController(task, MotionOptions(solver=name))
            ctl.step(P, 0.0)
            row[name] = median_time(lambda: ctl.step(P, 0.1), reps, 5 if n <= 100 else 2) * 1e3
        out[task.n_inputs] = row
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true')
    args = parser.parse_args()
    reps = 5 if args.quick else 15
    sc = load_scenario(SCENARIO)
    print(f'machine: {platform.machine()}, {platform.python_implementation()} '
          f'{platform.python_version()}, numpy {np.__version__}')

    step_us, solve_us, rows, solvers = bench_follower(sc, reps)
    print('\nDecentralized follower step (three_unicycles_leader_follower, follower1, t = 2 s)')
    for name, value in rows.items():
        print(f'  {name:<52s} {value:9.1f} us')
    print('  the same QP through each solver adapter (solve call only):')
    for name, value in solvers.items():
        shown = 'failed' if value is None else f'{value:9.1f} us'
        print(f'    {name:<50s} {shown}')

    ns = (3, 30, 300, 1000)
    central, central_solve, by_solver = bench_central(ns, reps)
    print('\nCentralized step (Theorems 1-2, chain of bands + separation, N unicycles)')
    print(f'  {"N":>5s} {"step [ms]":>10s} {"solve [ms]":>11s}  '
          'auto solver; solve-only by solver [ms]')
    for n in ns:
        extra = ', '.join(f'{k} {v:.3g}' for k, v in by_solver[n].items()
                          if k != 'auto' and v is not None)
        print(f'  {n:5d} {central[n]:10.3f} {central_solve[n]:11.3f}  '
              f'{by_solver[n]["auto"]}; {extra}')

    pairs_figures = {}
    for label, spacing in (('grid 1 m apart', 1.0), ('dense: grid 0.3 m apart', 0.3)):
        pairs = all_pairs_fleet(50, spacing=spacing)
        ctl = CentralizedController(pairs, MotionOptions())
        P = pairs.initial_state()
        m = ctl.step(P, 0.0)
        step_ms = median_time(lambda: ctl.step(P, 0.1), reps, 5) * 1e3
        solve_ms = statistics.median(ctl.step(P, 0.1).solve_time for _ in range(9)) * 1e3
        pairs_figures[spacing] = (step_ms, solve_ms)
        print(f'\nAll-pairs separation, 50 unicycles, {label} ({len(pairs.constraints)} rows, '
              f'{m.solver}): step {step_ms:.3f} ms, solve {solve_ms:.3f} ms, '
              f'build {step_ms - solve_ms:.3f} ms')
    pairs_step, pairs_solve = pairs_figures[1.0]

    crossover = bench_crossover(reps)
    print('\nauto crossover: whole centralized step [ms] by number of variables')
    for n_var, row in crossover.items():
        print(f'  {n_var:5d} variables: daqp {row["daqp"]:.3f}, osqp {row["osqp"]:.3f}')

    sims = []
    for _ in range(3 if args.quick else 5):
        t0 = time.perf_counter()
        simulate(sc)
        sims.append(time.perf_counter() - t0)
    sim_s = statistics.median(sims)
    print(f'\nOffline simulation of {SCENARIO.name} (20 s at dt = 0.01, 2001 steps): '
          f'{sim_s:.3f} s wall (median of {len(sims)})')

    result = {
        'follower_step_us': round(step_us, 2),
        'follower_solve_us': round(solve_us, 2),
        'follower_solver_us': {k: (None if v is None else round(v, 2))
                               for k, v in solvers.items()},
        'central_step_ms': {str(n): round(central[n], 3) for n in ns},
        'central_solve_ms': {str(n): round(central_solve[n], 3) for n in ns},
        'central_solver_ms': {str(n): by_solver[n] for n in ns},
        'auto_crossover_ms': {str(k): {s: round(v, 3) for s, v in row.items()}
                              for k, row in crossover.items()},
        'all_pairs_step_ms': round(pairs_step, 3),
        'all_pairs_solve_ms': round(pairs_solve, 3),
        'all_pairs_dense_step_ms': round(pairs_figures[0.3][0], 3),
        'all_pairs_dense_solve_ms': round(pairs_figures[0.3][1], 3),
        'sim_three_unicycles_s': round(sim_s, 3),
    }
    print(json.dumps(result))


if __name__ == '__main__':
    main()
