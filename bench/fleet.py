"""Synthetic fleets for benchmarks: N unicycles in a chain of distance bands plus
nearest-neighbour separation (collision avoidance)."""
import numpy as np

from coord_ros.core.constraints import DistanceBand, Separation
from coord_ros.core.models import Unicycle
from coord_ros.core.task import LEADER_FOLLOWER, Task, UNDIRECTED, Vehicle


def fleet(n, graph=UNDIRECTED, seed=0, neighbours=2):
    """``n`` unicycles on a jittered line; a chain k -- k+1 of bands [0.5, 2] m and, for an
    undirected fleet, separation ``|a| >= 0.3`` m to each vehicle's nearest non-chain
    neighbours."""
    rng = np.random.default_rng(seed)
    model = Unicycle()
    xs = np.arange(n) * 1.0 + rng.uniform(-0.1, 0.1, n)
    ys = rng.uniform(-0.3, 0.3, n)
    vehicles = []
    for k in range(n):
        leader = f'v{k - 1}' if (graph == LEADER_FOLLOWER and k > 0) else None
        vehicles.append(Vehicle(f'v{k}', model, (xs[k], ys[k], 0.0),
                                (-2.0, -3.0), (2.0, 3.0),
                                nominal={'v': '1.0', 'omega': f'0.3*sin(t + {k % 7})'},
                                leader=leader))
    constraints = [DistanceBand(f'chain_{k}', (f'v{k}', f'v{k + 1}'), (model, model), 0.5, 2.0)
                   for k in range(n - 1)]
    if graph == UNDIRECTED:
        pts = np.column_stack([xs, ys])
        seen = set()
        for k in range(n):
            d = np.hypot(*(pts - pts[k]).T)
            d[k] = np.inf
            for j in np.argsort(d):
                if len([e for e in seen if k in e]) >= neighbours:
                    break
                if abs(int(j) - k) <= 1 or (min(k, j), max(k, j)) in seen:
                    continue
                seen.add((min(k, int(j)), max(k, int(j))))
        for a, b in sorted(seen):
            constraints.append(DistanceBand(f'sep_{a}_{b}', (f'v{a}', f'v{b}'), (model, model),
                                            0.3, 1e3))
    return Task(vehicles, constraints, graph)


def all_pairs_fleet(n=50, distance=0.2, spacing=1.0):
    """``n`` unicycles on a square grid (``spacing`` [m]) driving with nominal inputs, and one
    ``separation`` row ``|a_ij| >= distance`` for every pair (``n (n - 1) / 2`` rows): the
    fleet a ``between: all`` scenario line gives."""
    model = Unicycle()
    k = int(np.ceil(np.sqrt(n)))
    vehicles = [Vehicle(f'v{i}', model, (float(i % k) * spacing, float(i // k) * spacing,
                                         0.3 * (i % 5)), (-2.0, -3.0), (2.0, 3.0),
                        nominal={'v': '1.0', 'omega': f'0.4*sin(t + {i % 7})'})
                for i in range(n)]
    constraints = [Separation(f'sep_v{a}_v{b}', (f'v{a}', f'v{b}'), (model, model), distance)
                   for a in range(n) for b in range(a + 1, n)]
    return Task(vehicles, constraints, UNDIRECTED)


def crowd(n, model='single_integrator', seed=0, distance=0.3, speed=0.5):
    """``n`` vehicles at about one per m^2 (a jittered 1 m grid), each driving to a random goal
    in the same square with ``separation`` ``|a_ij| >= distance`` between every pair (the
    crowd fleet): single integrators (``|vx|, |vy| <= speed``) or unicycles
    (``|v| <= speed``, ``|omega| <= 2``)."""
    from coord_ros.core.models import SingleIntegrator
    rng = np.random.default_rng(seed)
    k = int(np.ceil(np.sqrt(n)))
    cells = rng.permutation(k * k)[:n]
    xy = (np.column_stack([cells % k, cells // k]).astype(float)
          + rng.uniform(-0.25, 0.25, (n, 2)))
    goals = rng.uniform(0.0, k - 1.0, (n, 2))
    if model == 'unicycle':
        m = Unicycle()
        lower, upper = (-speed, -2.0), (speed, 2.0)
        initial = [(x, y, float(th)) for (x, y), th in zip(xy, rng.uniform(-np.pi, np.pi, n))]
    else:
        m = SingleIntegrator()
        lower, upper = (-speed, -speed), (speed, speed)
        initial = [(x, y) for x, y in xy]
    vehicles = [Vehicle(f'v{i}', m, tuple(float(v) for v in initial[i]), lower, upper,
                        nominal={'goal': [float(goals[i, 0]), float(goals[i, 1])],
                                 'speed': speed})
                for i in range(n)]
    constraints = [Separation(f'sep_v{a}_v{b}', (f'v{a}', f'v{b}'), (m, m), distance)
                   for a in range(n) for b in range(a + 1, n)]
    return Task(vehicles, constraints, UNDIRECTED)


def with_obstacles(task, m=50, seed=1, radius=0.2, clearance=0.1):
    """``task`` with ``m`` round obstacles of ``radius`` scattered over its vehicles' square
    (none within 0.45 m of a start), every vehicle keeping ``clearance`` from each: the crowd
    among obstacles."""
    from coord_ros.core.constraints.obstacle import ObstacleClearance
    from coord_ros.core.obstacles import CIRCLE, Obstacle
    rng = np.random.default_rng(seed)
    starts = np.array([v.initial[:2] for v in task.vehicles])
    lo, hi = starts.min(axis=0), starts.max(axis=0)
    obstacles = []
    while len(obstacles) < m:
        c = rng.uniform(lo, hi)
        if np.min(np.hypot(*(starts - c).T)) > radius + clearance + 0.15:
            obstacles.append(Obstacle(f'o{len(obstacles)}', CIRCLE, center=tuple(c),
                                      radius=radius))
    rows = [ObstacleClearance(f'obstacle:{ob.name}:{v.id}', (v.id,), (v.model,), ob,
                              clearance) for ob in obstacles for v in task.vehicles]
    return Task(list(task.vehicles), list(task.constraints) + rows, task.graph)
