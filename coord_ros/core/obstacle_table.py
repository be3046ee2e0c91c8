"""A task's obstacle clearance rows as one table, for the deadlock rules' bulk numpy.

Every ``obstacle:<name>:<vehicle>`` row (:class:`~coord_ros.core.constraints.obstacle.
ObstacleClearance`) is one row of an :class:`ObstacleTable`: the round obstacles' rows as flat
arrays (vehicle, obstacle, clearance) sorted by obstacle, then vehicle; the polygons' rows per
polygon. At a state, :meth:`ObstacleTable.near` finds in one k-d tree query the rows whose
vehicle is within a margin of its obstacle's clearance (every row for a small crowd): the only
rows the deadlock rules (time to contact, contacts to slide along, being against a wall) can
act on, so that a crowd among many obstacles stays out of the N x M cost. A test compares
the rows it finds with all of them.
"""
from dataclasses import dataclass
from itertools import chain

import numpy as np

from coord_ros.core.obstacles import CIRCLE, Obstacle

#: From this many vehicles on, :meth:`ObstacleTable.near` finds the rows in reach with a k-d
#: tree over the positions instead of taking all of them.
NEAR_OBSTACLES = 64


@dataclass(frozen=True)
class NearObstacles:
    """The obstacle rows in reach at one ``(P, t)``: the round obstacles' rows as flat arrays
    (their vehicle, clearance, the obstacle's radius, centre and velocity at ``t``), and
    per polygon ``(obstacle, vehicles, clearances)``."""

    k: np.ndarray               # (R,) vehicle of each round-obstacle row in reach
    o: np.ndarray               # (R,) its obstacle (into ObstacleTable.circles)
    clearance: np.ndarray       # (R,)
    radius: np.ndarray          # (R,) its obstacle's radius
    center: np.ndarray          # (R, 2) and centre at t
    velocity: np.ndarray        # (R, 2) and velocity at t
    polygons: tuple             # per polygon: (Obstacle, vehicles (V,), clearances (V,))

    @property
    def size(self):
        """How many rows are in reach."""
        return self.k.size + sum(k.size for _, k, _ in self.polygons)

    def only(self, which):
        """The rows whose vehicle is one of ``which`` (a mask over the vehicles)."""
        keep = which[self.k]
        return NearObstacles(self.k[keep], self.o[keep], self.clearance[keep], self.radius[keep],
                             self.center[keep], self.velocity[keep],
                             tuple((ob, k[which[k]], c[which[k]])
                                   for ob, k, c in self.polygons))


@dataclass(frozen=True)
class ObstacleTable:
    """Every obstacle clearance row of a task (:func:`compile_obstacles`)."""

    n: int                      # number of vehicles
    circles: tuple              # the round obstacles (M,)
    k: np.ndarray               # (R,) vehicle of each round-obstacle row
    o: np.ndarray               # (R,) its obstacle (into circles)
    clearance: np.ndarray       # (R,)
    radius: np.ndarray          # (M,)
    reach: np.ndarray           # (M,) radius + the largest clearance of its rows
    center: np.ndarray          # (M, 2) the centres of the fixed ones
    moving: np.ndarray          # indices of the moving ones
    polygons: tuple             # per polygon: (Obstacle, vehicles (V,) ascending, clearances)
    polygon_reach: np.ndarray   # (Q,) extent + the largest clearance of its rows

    def __bool__(self):
        return bool(self.k.size or self.polygons)

    def at(self, t):
        """The round obstacles' centres and velocities at ``t``, each ``(M, 2)``."""
        center, velocity = self.center.copy(), np.zeros_like(self.center)
        for m in self.moving:
            center[m], velocity[m] = self.circles[m].center_at(t)
        return center, velocity

    def max_speed(self, t):
        """The fastest round obstacle's speed at ``t`` [m/s] (0 when none moves)."""
        if not self.moving.size:
            return 0.0
        _, velocity = self.at(t)
        return float(np.max(np.hypot(velocity[:, 0], velocity[:, 1])))

    def near(self, xy, t, margin, bulk=None):
        """The rows (:class:`NearObstacles`) whose vehicle, at positions ``xy`` ``(N, 2)``,
        may be within ``margin`` [m] of its clearance from the obstacle at ``t``: found by
        one k-d tree query from :data:`NEAR_OBSTACLES` vehicles on (``bulk``), else all."""
        center, velocity = self.at(t)
        if bulk is None:
            bulk = self.n >= NEAR_OBSTACLES
        if not bulk:
            rows, polygons = np.arange(self.k.size), self.polygons
        else:
            from scipy.spatial import cKDTree
            anchors = np.concatenate([center, np.array([ob.anchor(t) for ob, _, _ in
                                                        self.polygons]).reshape(-1, 2)])
            reach = np.concatenate([self.reach, self.polygon_reach]) + margin
            hits = cKDTree(xy).query_ball_point(anchors, reach) if len(anchors) else []
            m = len(self.circles)
            counts = [len(h) for h in hits[:m]]
            vehicle = np.fromiter(chain.from_iterable(hits[:m]), dtype=int, count=sum(counts))
            key = np.repeat(np.arange(m), counts) * self.n + vehicle
            keys = self.o * self.n + self.k               # ascending (sorted at compile)
            pos = np.minimum(np.searchsorted(keys, key), max(keys.size - 1, 0))
            rows = np.sort(pos[keys[pos] == key]) if keys.size else pos[:0]
            polygons = []
            for (ob, k, c), h in zip(self.polygons, hits[m:]):
                p = np.minimum(np.searchsorted(k, h), max(k.size - 1, 0))
                p = np.sort(p[k[p] == np.asarray(h, dtype=int)]) if k.size else p[:0]
                polygons.append((ob, k[p], c[p]))
            polygons = tuple(polygons)
        o = self.o[rows]
        return NearObstacles(self.k[rows], o, self.clearance[rows], self.radius[o], center[o],
                             velocity[o], polygons)


def compile_obstacles(task, index):
    """The :class:`ObstacleTable` of ``task``'s obstacle rows (``index``: vehicle id ->
    position)."""
    rows = {}
    for lo, hi, family in task.spans():
        if family is not None and not isinstance(getattr(family.reps[0], 'obstacle', None),
                                                 Obstacle):
            continue                # a pair family of no obstacle's rows
        for c in task.constraints[lo:hi]:       # (any family of obstacle rows: its members)
            ob = getattr(c, 'obstacle', None)
            if isinstance(ob, Obstacle):
                rows.setdefault(ob, []).append((index[c.vehicles[0]], float(c.clearance)))
    circles = tuple(ob for ob in rows if ob.shape == CIRCLE)
    table = sorted((m, k, c) for m, ob in enumerate(circles) for k, c in rows[ob])
    o, k, clearance = (np.array(col) for col in zip(*table)) if table else (
        np.zeros(0, int), np.zeros(0, int), np.zeros(0))
    radius = np.array([ob.radius for ob in circles], dtype=float)
    reach = radius + np.array([max(c for _, c in rows[ob]) for ob in circles], dtype=float)
    center = np.array([ob.center_at(0.0)[0] for ob in circles], dtype=float).reshape(-1, 2)
    moving = np.array([m for m, ob in enumerate(circles) if ob.moving], dtype=int)
    polygons, polygon_reach = [], []
    for ob, entries in rows.items():
        if ob.shape == CIRCLE:
            continue
        entries = sorted(entries)
        polygons.append((ob, np.array([e[0] for e in entries], dtype=int),
                         np.array([e[1] for e in entries], dtype=float)))
        polygon_reach.append(ob.extent + max(e[1] for e in entries))
    return ObstacleTable(len(task.ids), circles, k.astype(int), o.astype(int),
                         clearance.astype(float), radius, reach, center, moving,
                         tuple(polygons), np.array(polygon_reach, dtype=float))
