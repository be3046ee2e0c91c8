"""Liveness side by side with ORCA (RVO2): does each method get every vehicle home, how late
is the last one, and how close does any pair come?

The same problems for both, single integrators (ORCA's agents are holonomic discs):
* antipodal swaps of 8, 16, 32 and 50 on a circle (``coord_ros.swarms.antipodal_swap``);
* a four-way crossing: four columns of four from the north, east, south and west, each
  vehicle to the mirror point on the opposite side;
* a doorway: three vehicles from each side of a wall through its 0.5 m door (the geometry of
  ``config/scenarios/doorway_six.yaml``).
Radius 0.15 m (0.3 m between every pair, 0.15 m from the walls), speed 0.5 m/s, dt 0.05 s,
goals reached within 0.05 m, at most ``LIMIT`` s. coord_ros: the centralized filter
(barrier, alpha 5) on the go-to-point nominal ``min(|e|, 0.5) e/|e|``, deadlock resolution on,
its goal law routing round the wall through the door. ORCA: the same preferred velocity,
headed at the same route's next corner (so ORCA gets the planner it lacks), time horizons 2 s
(agents) and 1 s (obstacles), neighbour distance 2 m, 10 neighbours; its speed is a disc of
0.5, coord_ros's nominal is too (its limits are a box of 0.5 a side). ``ORCA+noise``: ORCA
with the perturbation of up to 1e-4 m/s that RVO2's own examples add to every preferred
velocity against the deadlocks of perfect symmetry (seeded).

ORCA is C++ with Python bindings built from source: ``bash bench/build_rvo2.sh [SRC]``
installs it into this venv (SRC: a checkout of github.com/sybrenstuvel/Python-RVO2). Without
it this bench says so in one line and measures coord_ros alone.

    python bench/bench_liveness.py [--quick]
"""
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coord_ros.core.centralized import CentralizedController  # noqa: E402
from coord_ros.core.progress import GOAL_TOLERANCE, goals_of  # noqa: E402
from coord_ros.core.scenario import parse_scenario  # noqa: E402
from coord_ros.core.simulation import Simulator  # noqa: E402
from coord_ros.swarms import antipodal_swap  # noqa: E402

LIMIT, DT, SPEED, RADIUS = 90.0, 0.05, 0.5, 0.15
WALLS = [{'name': 'west', 'polygon': [[-3, -0.1], [-0.25, -0.1], [-0.25, 0.1], [-3, 0.1]]},
         {'name': 'east', 'polygon': [[0.25, -0.1], [3, -0.1], [3, 0.1], [0.25, 0.1]]}]


def _vehicle(k, start, goal):
    return {'id': f's{k}', 'model': 'single_integrator', 'initial': [float(c) for c in start],
            'limits': {'vx': [-SPEED, SPEED], 'vy': [-SPEED, SPEED]},
            'nominal': {'goal': [float(c) for c in goal], 'speed': SPEED}}


def _doc(name, starts_goals, obstacles=()):
    return {'name': name, 'graph': 'undirected', 'dt': DT, 'duration': LIMIT,
            'clearance': RADIUS, 'obstacles': list(obstacles),
            'controller': {'mode': 'barrier', 'alpha': 5.0, 'margin': 0.001},
            'vehicles': [_vehicle(k, s, g) for k, (s, g) in enumerate(starts_goals)],
            'constraints': [{'type': 'separation', 'name': 'sep', 'between': 'all',
                             'distance': 2 * RADIUS}]}


def swap(n):
    doc = antipodal_swap(n, 'single_integrator', speed=SPEED, dt=DT, duration=LIMIT)
    return _doc(f'swap {n}', [(v['initial'], v['nominal']['goal']) for v in doc['vehicles']])


def crossing(per_arm=4, near=1.5, spacing=0.6):
    pairs = []
    for angle in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
        c, s = math.cos(angle), math.sin(angle)
        for k in range(per_arm):
            r = near + k * spacing
            pairs.append(((r * c, r * s), (-r * c, -r * s)))
    return _doc(f'crossing {4 * per_arm}', pairs)


def doorway():
    starts = [(-0.8, -1.5), (0.0, -2.0), (0.8, -1.5)]
    pairs = [((x, y), (-x, -y)) for x, y in starts] + [((-x, -y), (x, y)) for x, y in starts]
    return _doc('doorway 6', pairs, WALLS)


def closest_pair(xy):
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    d[np.diag_indices(len(xy))] = np.inf
    return float(d.min())


def wall_clearance(xy, walls):
    """Smallest distance from any vehicle centre to any wall's surface (0 inside one)."""
    return min(float(np.min(ob.distance(xy))) for ob in walls) if walls else math.inf


def run_coord(doc):
    scenario = parse_scenario(doc)
    task, options = scenario.task, scenario.options
    sim, controller = Simulator(task, options, DT), CentralizedController(task, options)
    goals = goals_of(task)
    G = np.array(list(goals.values()))
    ix = np.array([task.state_slices[v].start for v in goals])
    P = task.initial_state()
    arrived = np.full(len(ix), np.nan)
    closest, wall, steps = math.inf, math.inf, []
    t0 = time.perf_counter()
    for k in range(int(LIMIT / DT) + 1):
        t = k * DT
        xy = np.stack([P[ix], P[ix + 1]], axis=1)
        closest = min(closest, closest_pair(xy))
        wall = min(wall, wall_clearance(xy, scenario.obstacles))
        at = np.linalg.norm(xy - G, axis=1) <= GOAL_TOLERANCE
        arrived[at & np.isnan(arrived)] = t
        if at.all():
            break
        s0 = time.perf_counter()
        motion = controller.step(P, t)
        steps.append(time.perf_counter() - s0)
        P = sim.advance(P, motion.inputs)
    return _result(at, arrived, closest, wall, steps, time.perf_counter() - t0)


def run_orca(doc, perturb=0.0, seed=0):
    """ORCA on ``doc``; ``perturb`` [m/s]: a random velocity of up to that size added to each
    preferred velocity each step, as RVO2's own examples do "to avoid deadlocks due to
    perfect symmetry" (0: none)."""
    import rvo2
    rng = np.random.default_rng(seed)
    scenario = parse_scenario(doc)          # the same starts, goals and walls
    walls = scenario.obstacles
    sim = rvo2.PyRVOSimulator(DT, 2.0, 10, 2.0, 1.0, RADIUS, SPEED)
    for ob in walls:                        # RVO2 takes a polygon counter-clockwise
        sim.addObstacle([(float(b[0]), float(b[1])) for b, _, _, _ in ob.corners()])
    sim.processObstacles()
    vehicles = scenario.task.vehicles
    ids = [sim.addAgent(tuple(v.initial[:2])) for v in vehicles]
    G = np.array([v.nominal['goal'] for v in vehicles], dtype=float)
    router = vehicles[0].nominal.get('route')   # the route coord_ros's goal law follows
    arrived = np.full(len(ids), np.nan)
    closest, wall, steps = math.inf, math.inf, []
    t0 = time.perf_counter()
    for k in range(int(LIMIT / DT) + 1):
        t = k * DT
        xy = np.array([sim.getAgentPosition(a) for a in ids])
        closest = min(closest, closest_pair(xy))
        wall = min(wall, wall_clearance(xy, walls))
        at = np.linalg.norm(xy - G, axis=1) <= GOAL_TOLERANCE
        arrived[at & np.isnan(arrived)] = t
        if at.all():
            break
        s0 = time.perf_counter()
        target = G if router is None else router.targets(xy, G)
        e = target - xy
        dist = np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-12)
        pref = e * (np.minimum(dist, SPEED) / dist)[:, None]        # the same goal law
        if perturb:
            angle = rng.uniform(0.0, 2.0 * math.pi, len(ids))
            pref += rng.uniform(0.0, perturb, len(ids))[:, None] * np.column_stack(
                [np.cos(angle), np.sin(angle)])
        for a, p in zip(ids, pref):
            sim.setAgentPrefVelocity(a, (float(p[0]), float(p[1])))
        sim.doStep()
        steps.append(time.perf_counter() - s0)
    return _result(at, arrived, closest, wall, steps, time.perf_counter() - t0)


def _result(at, arrived, closest, wall, steps, wall_time):
    return {'arrived': int(at.sum()), 'total': int(at.size),
            'last_arrival_s': (round(float(np.nanmax(arrived)), 2)
                               if np.isfinite(arrived).any() else None),
            'closest_pair_m': round(closest, 4),
            'closest_wall_m': None if math.isinf(wall) else round(wall, 4),
            'step_ms': round(float(np.median(steps)) * 1e3, 3), 'wall_s': round(wall_time, 2)}


def main():
    quick = '--quick' in sys.argv
    try:
        import rvo2  # noqa: F401
        methods = (('coord_ros', run_coord), ('ORCA', run_orca),
                   ('ORCA+noise', lambda doc: run_orca(doc, perturb=1e-4)))
    except ImportError:
        print('ORCA (rvo2) is not installed: bash bench/build_rvo2.sh builds it; '
              'measuring coord_ros alone')
        methods = (('coord_ros', run_coord),)
    problems = ([swap(8), swap(16), crossing(2), doorway()] if quick else
                [swap(8), swap(16), swap(32), swap(50), crossing(4), doorway()])
    print(f'{"problem":>12s} {"method":>10s} {"arrived":>8s} {"last [s]":>9s} '
          f'{"closest pair [m]":>17s} {"closest wall [m]":>17s} {"step [ms]":>10s}')
    out = {}
    for doc in problems:
        for name, fn in methods:
            r = fn(doc)
            out[f'{doc["name"]} {name}'] = r
            last = '-' if r['last_arrival_s'] is None else f'{r["last_arrival_s"]:.2f}'
            wall = '-' if r['closest_wall_m'] is None else f'{r["closest_wall_m"]:.4f}'
            print(f'{doc["name"]:>12s} {name:>10s} {r["arrived"]:>4d}/{r["total"]:<3d} '
                  f'{last:>9s} {r["closest_pair_m"]:17.4f} {wall:>17s} {r["step_ms"]:10.3f}',
                  flush=True)
    print(f'pairs keep {2 * RADIUS} m and walls {RADIUS} m; an arrival counts within '
          f'{GOAL_TOLERANCE} m of the goal, at most {LIMIT:.0f} s')
    print(json.dumps(out))


if __name__ == '__main__':
    main()
