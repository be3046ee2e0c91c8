"""Centralized step (Theorems 1-2 with motion generation) at scale. Prints tables, growth
exponents, and one JSON line.

1. N = 10, 100, 1000 unicycles in a chain of distance bands plus nearest-neighbour
   separation, sparse matrices end to end and the sparse backend that ``auto`` picks.
2. Crowds: N vehicles at about one per m^2 driving to random goals with
   ``separation`` 0.3 m between every pair (single integrators and unicycles,
   ``fleet.crowd``), the step before (``prune: false, decompose: false``: every pair a row of
   one QP) and after (the defaults: neighbour pruning, blocks where the whole QP would go to a
   sparse solver), and the distributed filter (``distributed: true``, every vehicle's own QP
   in bulk; its step over the vehicles is the per-vehicle cost), median over a trajectory of
   explicit Euler steps of 0.02 s; the resident memory after each size.
3. Memory (``--memory N``, also run by ``--crowd-only`` for the largest size): a fresh
   process per model and controller builds the N-vehicle crowd, compiles the controller and
   takes five steps; it prints the resident memory after the task, after compiling, after
   the steps, and the process's peak.
4. Obstacles (``--obstacles M``): the crowd of the largest size with and without ``M`` round
   obstacles (``fleet.with_obstacles``: N x M obstacle rows, pruned like the pairs),
   centralized and distributed, the two stepped in turn: the ratio of the median steps.
5. The commands users run (``--workload``, sizes 100, 400, 1000 unless ``--sizes``): the grid
   of ``bench/grid.py`` (N unicycles 1 m apart turning by 15 degrees, separation 0.3 m between
   all pairs, 20 s at dt 0.05 s), each size in turn ``coord check`` and ``coord sim`` with
   the default recording as their own processes: wall time, peak memory (the child's
   ``ru_maxrss``), the seconds of stepping ``coord sim`` reports and the ratio of its wall
   time to them, the run directory's size on disk; ``--rounds R`` repeats the sizes and
   prints medians.

6. The distributed filter at crowd density (``--dense``): the antipodal swap of 200 (half
   single integrators, half unicycles, 0.3 m between every pair, dt 0.05 s) under
   ``distributed: true`` for 600 steps: the median step [ms] and per vehicle [us] over steps
   0-100 (spread on the circle, few partners in reach) and 500-600 (the centre crossing,
   every vehicle with several partners in reach), and their ratio; and part 2's sparse
   crowd of the same size distributed (per vehicle; its steps taken between the swap's, one
   of each model after each step of a window, so that a drift of the machine's speed hits
   both alike), and the centre's ratio to the crowd stepped beside it.

    python bench/bench_scale.py [--crowd-only] [--sizes 50 100 200 400 1000] [--memory N]
                                [--obstacles M] [--workload [--rounds R]] [--dense]
"""
import argparse
import json
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from coord_ros.core.centralized import CentralizedController  # noqa: E402
from coord_ros.core.motion import MotionOptions  # noqa: E402
from fleet import crowd, fleet, with_obstacles  # noqa: E402


#: Above this size the step before pruning is not run (N = 400 already takes 0.6-0.8 s a
#: step and 80,000 dense rows; N = 1000 would hold 499,500 rows over 2,000 inputs).
BEFORE_MAX = 400


def crowd_steps(task, options, steps):
    """Median seconds of the controller's step (centralized, or distributed with
    ``options.distributed``) along ``steps`` Euler steps, and the last step's result."""
    from coord_ros.core.controller import make_controller
    ctl = make_controller(task, options)
    P = task.initial_state()
    times = []
    for k in range(steps + 2):
        t0 = time.perf_counter()
        motion = ctl.step(P, 0.02 * k)
        times.append(time.perf_counter() - t0)
        P = P + 0.02 * motion.velocities
    return statistics.median(times[2:]), motion


def crowds(sizes):
    """Part 2 of the module docstring: ``{model: {N: row}}``."""
    out = {}
    for model in ('single_integrator', 'unicycle'):
        rows = out[model] = {}
        for n in sizes:
            task = crowd(n, model)
            if n <= BEFORE_MAX:
                before, mb = crowd_steps(task, MotionOptions(prune=False, decompose=False),
                                         5 if n > 200 else 12)
            else:
                before, mb = float('nan'), None
            after, ma = crowd_steps(task, MotionOptions(), 25)
            dist, md = crowd_steps(task, MotionOptions(distributed=True), 25)
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            rows[n] = {'before_ms': round(before * 1e3, 2), 'after_ms': round(after * 1e3, 3),
                       'ratio': round(before / after, 1),
                       'before_solver': mb.solver if mb else None,
                       'after_solver': ma.solver, 'status': ma.status,
                       'pairs': n * (n - 1) // 2, 'max_rss_mb': round(rss),
                       'distributed_step_ms': round(dist * 1e3, 3),
                       'distributed_per_vehicle_us': round(dist / n * 1e6, 2),
                       'distributed_all_optimal': all(s == 'optimal' for s in md.status)}
            print(f'{model:>17s} N={n:5d}: before {before * 1e3:8.2f} ms '
                  f'({mb.solver if mb else "not run"}), '
                  f'after {after * 1e3:7.3f} ms ({ma.solver}, {ma.status}), '
                  f'{before / after:6.1f}x; distributed {dist * 1e3:7.3f} ms '
                  f'({dist / n * 1e6:5.2f} us a vehicle); max RSS {rss:.0f} MB', flush=True)
        ns = sorted(rows)
        if len(ns) >= 2:
            exp = float(np.polyfit(np.log(ns), np.log([rows[n]['after_ms'] for n in ns]), 1)[0])
            rows['growth_exponent_after'] = round(exp, 2)
            print(f'{model:>17s} growth exponent of the step after, N = {ns[0]}..{ns[-1]}: '
                  f'{exp:.2f}')
        if 100 in rows and 1000 in rows:
            exp = float(np.log(rows[1000]['after_ms'] / rows[100]['after_ms']) / np.log(10.0))
            rows['growth_exponent_100_1000'] = round(exp, 2)
            print(f'{model:>17s} growth exponent of the step after, N = 100 to 1000: '
                  f'{exp:.2f}')
    return out


def obstacle_crowds(n, m, steps=40):
    """The crowd of ``n`` with and without ``m`` round obstacles, centralized and distributed,
    the two controllers stepped in turn (with, without, with, ...) along their own
    trajectories, so that the machine's drift falls on both alike: ``{controller:
    {'without_ms': median, 'with_ms': median, 'ratio': of the medians, 'pair_ratio': median
    of the step by step ratios}}``."""
    from coord_ros.core.controller import make_controller
    out = {}
    for model in ('single_integrator', 'unicycle'):
        plain = crowd(n, model)
        among = with_obstacles(plain, m)
        for distributed in (False, True):
            key = f'{model}/{"distributed" if distributed else "centralized"}'
            runs = {}
            for name, task in (('with_ms', among), ('without_ms', plain)):
                runs[name] = [make_controller(task, MotionOptions(distributed=distributed)),
                              task.initial_state(), []]
            for k in range(steps + 2):
                for name, run in runs.items():
                    ctl, P, times = run
                    t0 = time.perf_counter()
                    motion = ctl.step(P, 0.02 * k)
                    times.append(time.perf_counter() - t0)
                    run[1] = P + 0.02 * motion.velocities
            with_, without = (np.array(runs[name][2][2:]) for name in ('with_ms', 'without_ms'))
            row = out[key] = {'without_ms': round(float(np.median(without)) * 1e3, 2),
                              'with_ms': round(float(np.median(with_)) * 1e3, 2)}
            row['ratio'] = round(row['with_ms'] / row['without_ms'], 2)
            row['pair_ratio'] = round(float(np.median(with_ / without)), 2)
            print(f'obstacles N={n} M={m} {key:>30s}: without {row["without_ms"]} ms, with '
                  f'{row["with_ms"]} ms (medians of {steps} steps in turn), ratio '
                  f'{row["ratio"]:.2f}, step by step {row["pair_ratio"]:.2f}', flush=True)
    return out


def _resident_mb():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2 ** 20


def memory_child(n, model, distributed):
    """Part 3, in this (fresh) process: one JSON line of resident MB."""
    from coord_ros.core.controller import make_controller
    base = _resident_mb()
    task = crowd(n, model)
    after_task = _resident_mb()
    ctl = make_controller(task, MotionOptions(distributed=distributed))
    compiled = _resident_mb()
    P = task.initial_state()
    for k in range(5):
        P = P + 0.02 * ctl.step(P, 0.02 * k).velocities
    print(json.dumps({'imports_mb': round(base), 'task_mb': round(after_task),
                      'compiled_mb': round(compiled), 'stepped_mb': round(_resident_mb()),
                      'peak_mb': round(_peak_mb())}))


def _peak_mb():
    """VmHWM, this process image's peak resident memory (``ru_maxrss`` would carry the
    parent's peak over the fork that started it)."""
    with open('/proc/self/status') as f:
        line = next(x for x in f if x.startswith('VmHWM:'))
    return int(line.split()[1]) / 1024


def memory(n):
    """Part 3: ``{model/controller: figures}``, each from a fresh process."""
    out = {}
    for model in ('single_integrator', 'unicycle'):
        for distributed in (False, True):
            proc = subprocess.run([sys.executable, __file__, '--memory-child', str(n), model,
                                   str(int(distributed))], capture_output=True, text=True,
                                  check=True)
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            key = f'{model}/{"distributed" if distributed else "centralized"}'
            out[key] = row
            print(f'memory N={n} {key:>30s}: after imports {row["imports_mb"]} MB, task '
                  f'{row["task_mb"]} MB, compiled {row["compiled_mb"]} MB, after 5 steps '
                  f'{row["stepped_mb"]} MB, peak {row["peak_mb"]} MB', flush=True)
    return out


#: Runs a command and prints its peak resident memory [KB] (``ru_maxrss`` of its child).
_PEAK = ('import resource, subprocess, sys; '
         'code = subprocess.run(sys.argv[1:]).returncode; '
         'print("peak_kb", resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, '
         'file=sys.stderr); sys.exit(code)')


def _timed(argv):
    """``(wall seconds, peak MB, exit code, stdout)`` of a command run as its own process."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, '-c', _PEAK, *argv], capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    peak = next((int(line.split()[1]) for line in proc.stderr.splitlines()
                 if line.startswith('peak_kb')), 0)
    return wall, peak / 1024.0, proc.returncode, proc.stdout


def workload(sizes, rounds=1):
    """Part 5 (module docstring): ``{N: {...}}`` medians over ``rounds``."""
    import re
    import tempfile
    coord = [sys.executable, '-m', 'coord_ros']
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in sizes:
            subprocess.run([sys.executable, str(ROOT / 'bench' / 'grid.py'), str(n), '--out',
                            str(tmp / f'grid{n}.yaml')], check=True)
        runs = {n: [] for n in sizes}
        for r in range(rounds):
            for n in sizes:
                scen = str(tmp / f'grid{n}.yaml')
                c_wall, c_mb, c_code, _ = _timed(coord + ['check', scen])
                run_dir = tmp / f'run{n}_{r}'
                s_wall, s_mb, s_code, text = _timed(coord + ['sim', scen, '--out', str(run_dir),
                                                             '--no-progress'])
                stepped = float(re.search(r'in ([0-9.]+) s wall time', text).group(1))
                disk = sum(p.stat().st_size for p in run_dir.iterdir()) / 2 ** 20
                runs[n].append((c_wall, c_mb, c_code, s_wall, s_mb, s_code, stepped, disk,
                                text.splitlines()[-1] if text else ''))
                print(f'round {r + 1} N = {n}: check {c_wall:.2f} s {c_mb:.0f} MB (exit '
                      f'{c_code}); sim {s_wall:.2f} s wall, {stepped:.2f} s stepping, '
                      f'{s_mb:.0f} MB, {disk:.1f} MB on disk (exit {s_code})', flush=True)
    med = statistics.median
    print(f'\n{"N":>6s} {"check [s]":>10s} {"check [MB]":>11s} {"sim [s]":>8s} '
          f'{"stepping [s]":>13s} {"sim/stepping":>13s} {"sim [MB]":>9s} {"disk [MB]":>10s}')
    for n, rs in runs.items():
        row = {'check_s': med(x[0] for x in rs), 'check_mb': med(x[1] for x in rs),
               'sim_s': med(x[3] for x in rs), 'stepping_s': med(x[6] for x in rs),
               'ratio': med(x[3] / x[6] for x in rs), 'sim_mb': med(x[4] for x in rs),
               'disk_mb': med(x[7] for x in rs), 'goals': rs[-1][8],
               'exit': [x[2] for x in rs] + [x[5] for x in rs]}
        out[n] = row
        print(f'{n:6d} {row["check_s"]:10.2f} {row["check_mb"]:11.0f} {row["sim_s"]:8.2f} '
              f'{row["stepping_s"]:13.2f} {row["ratio"]:13.2f} {row["sim_mb"]:9.0f} '
              f'{row["disk_mb"]:10.1f}')
    return out


class _CrowdStepper:
    """Part 2's distributed crowd stepped one step at a time: its first ``length`` Euler
    steps of 0.02 s from the start, again and again (a fresh controller each time, not
    timed), the first two of each pass untimed as in :func:`crowd_steps`."""

    def __init__(self, task, length=25):
        from coord_ros.core.controller import make_controller
        self._make = lambda: make_controller(task, MotionOptions(distributed=True))
        self.task, self.length, self.times = task, length, []
        self._k = self.length + 2

    def step(self):
        if self._k >= self.length + 2:
            self._ctl, self._P, self._k = self._make(), self.task.initial_state(), 0
        t0 = time.perf_counter()
        motion = self._ctl.step(self._P, 0.02 * self._k)
        if self._k >= 2:
            self.times.append(time.perf_counter() - t0)
        self._P = self._P + 0.02 * motion.velocities
        self._k += 1


def dense(n=200, steps=600):
    """Part 6 (module docstring): ``{'sparse_ms', 'dense_ms', 'sparse_us', 'dense_us',
    'ratio', 'crowd_us', 'ratio_to_crowd'}``. The sparse crowd's steps are taken between
    the swap's steps of each window (one of each model after each), so that both figures of
    a ratio come from the same seconds of a machine whose speed drifts."""
    from coord_ros.core.scenario import parse_scenario
    from coord_ros.core.simulation import Simulator
    from coord_ros.swarms import antipodal_swap
    doc = antipodal_swap(n, 'mixed', duration=steps * 0.05, dt=0.05)
    doc['controller']['distributed'] = True
    scenario = parse_scenario(doc, 'dense')
    sim = Simulator.from_scenario(scenario)
    P = scenario.task.initial_state()
    models = ('single_integrator', 'unicycle')
    windows = {'start': range(0, 100), 'centre': range(steps - 100, steps)}
    crowds = {w: {m: _CrowdStepper(crowd(n, m)) for m in models} for w in windows}
    times = []
    for k in range(steps):
        t0 = time.perf_counter()
        step = sim.controller.control(P, 0.05 * k)
        times.append(time.perf_counter() - t0)
        P = sim.advance(P, step.inputs)
        for w, at in windows.items():
            if k in at:
                for stepper in crowds[w].values():
                    stepper.step()
    sparse, crowded = statistics.median(times[:100]), statistics.median(times[-100:])
    crowd_us = {w: {m: statistics.median(c.times) / n * 1e6 for m, c in per.items()}
                for w, per in crowds.items()}
    out = {'sparse_ms': sparse * 1e3, 'dense_ms': crowded * 1e3,
           'sparse_us': sparse / n * 1e6, 'dense_us': crowded / n * 1e6,
           'ratio': crowded / sparse, 'crowd_us': crowd_us,
           'ratio_to_crowd': crowded / n * 1e6 / max(crowd_us['centre'].values())}
    print(f'distributed swap of {n}: steps 0-100 {out["sparse_ms"]:.2f} ms '
          f'({out["sparse_us"]:.0f} us a vehicle), steps {steps - 100}-{steps} '
          f'{out["dense_ms"]:.2f} ms ({out["dense_us"]:.0f} us a vehicle), ratio '
          f'{out["ratio"]:.2f}')
    for w, per in crowd_us.items():
        print(f'the sparse crowd of {n} (part 2), distributed, stepped between the steps '
              f'of the {w} window: '
              + ', '.join(f'{m} {us:.1f} us a vehicle' for m, us in per.items()))
    print(f'the centre of the swap: {out["ratio_to_crowd"]:.2f}x the larger crowd figure '
          'of the same seconds')
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--crowd-only', action='store_true')
    parser.add_argument('--sizes', type=int, nargs='+', default=[50, 100, 200, 400, 1000])
    parser.add_argument('--memory', type=int, default=None, metavar='N',
                        help='only part 3 at N vehicles')
    parser.add_argument('--memory-child', nargs=3, help=argparse.SUPPRESS)
    parser.add_argument('--obstacles', type=int, default=None, metavar='M',
                        help='only the crowd of the largest --sizes among M round obstacles, '
                        'against the same crowd without them')
    parser.add_argument('--workload', action='store_true',
                        help='only part 5: coord check and coord sim of the grid of '
                        'bench/grid.py at --sizes (default 100 400 1000)')
    parser.add_argument('--rounds', type=int, default=1, help='rounds of --workload')
    parser.add_argument('--dense', action='store_true',
                        help='only part 6: the distributed filter in the swap of 200')
    args = parser.parse_args()
    if args.dense:
        print(json.dumps({'dense': dense()}))
        return
    if args.workload:
        sizes = args.sizes if '--sizes' in sys.argv else [100, 400, 1000]
        print(json.dumps({'workload': workload(sizes, args.rounds)}))
        return
    if args.obstacles:
        print(json.dumps({'obstacles': obstacle_crowds(max(args.sizes), args.obstacles)}))
        return
    if args.memory_child:
        n, model, distributed = args.memory_child
        return memory_child(int(n), model, bool(int(distributed)))
    if args.memory:
        print(json.dumps({'memory': memory(args.memory)}))
        return
    crowd_rows = crowds(args.sizes)
    if args.crowd_only:
        print(json.dumps({'crowds': crowd_rows, 'memory': memory(max(args.sizes))}))
        return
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
                      'growth_exponent': round(exponent, 2), 'crowds': crowd_rows}))


if __name__ == '__main__':
    main()
