"""Routes around walls for the go-to-point nominal: where a vehicle heads next so that a wall or
a doorway does not hold it for good.

A safety filter keeps every row but cannot plan: a vehicle whose goal lies behind a wall
slides along the wall's clearance until the wall's row balances its pull, and stays there
(an undesired equilibrium of the CBF-QP). The go-to-point law therefore aims at the next
point of a shortest route instead of at the goal itself:

* the *nodes* are the convex corners of every polygon obstacle moved out by the clearance
  plus :data:`NODE_MARGIN` (where the moved edges meet), which a shortest path around
  polygons passes through;
* a straight segment is *clear* when it keeps at least the clearance from every polygon
  (its distance to each edge, as segments);
* each goal's distance to every node along clear segments (Dijkstra over the visibility
  graph, once per distinct goal), ``D``;
* at each step a vehicle at ``p`` heads for its goal when the segment to it is clear, else
  for the clear node ``n`` minimising ``|p - n| + D(n)``.

The target is a function of the state alone (no memory), so a run is the same in ``coord
sim`` and on ROS. Round obstacles are left to the filter and the deadlock resolution's turn
(a vehicle can always slide round a circle); moving obstacles are not planned around.
"""
import heapq
import math

import numpy as np

from coord_ros.core.obstacles import POLYGON, segment_sq_distance

#: How far beyond the clearance the route's corners lie [m].
NODE_MARGIN = 0.05


def segment_distance(p, q, a, b):
    """Distance between segments ``p -> q`` ``(S, 2)`` and ``a -> b`` ``(E, 2)``: ``(S, E)``."""
    p, q = np.asarray(p, float)[:, None, :], np.asarray(q, float)[:, None, :]
    a, b = np.asarray(a, float)[None, :, :], np.asarray(b, float)[None, :, :]

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    r, s = q - p, b - a
    d1, d2 = cross(s, p - a), cross(s, q - a)
    d3, d4 = cross(r, a - p), cross(r, b - p)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    ends = np.minimum.reduce([
        segment_sq_distance(p, a, b)[0], segment_sq_distance(q, a, b)[0],
        np.moveaxis(segment_sq_distance(np.moveaxis(a, 1, 0), p[:, 0], q[:, 0])[0], 0, 1),
        np.moveaxis(segment_sq_distance(np.moveaxis(b, 1, 0), p[:, 0], q[:, 0])[0], 0, 1)])
    return np.where(crossing, 0.0, np.sqrt(ends))


class Router:
    """Routes around the polygon ``obstacles`` for vehicles keeping ``clearance`` [m]."""

    def __init__(self, obstacles, clearance):
        self.polygons = [ob for ob in obstacles if ob.shape == POLYGON]
        self.clearance = float(clearance)
        if self.polygons:
            self._a = np.concatenate([ob.edges[0] for ob in self.polygons])
            self._b = np.concatenate([ob.edges[1] for ob in self.polygons])
        nodes = []
        for ob in self.polygons:
            nodes.extend(_convex_corners(ob, self.clearance + NODE_MARGIN))
        nodes = np.array(nodes, dtype=float).reshape(-1, 2)
        # a corner that another polygon covers cannot be passed through
        self.nodes = nodes[self._free(nodes)] if len(nodes) else nodes
        n = len(self.nodes)
        self._sight = np.zeros((n, n), dtype=bool)
        if n:
            i, j = np.triu_indices(n, 1)
            ok = self.clear(self.nodes[i], self.nodes[j])
            self._sight[i[ok], j[ok]] = self._sight[j[ok], i[ok]] = True
        self._dist = {}

    def _free(self, points):
        d = segment_distance(points, points, self._a, self._b)
        return np.all(d >= self.clearance + 0.5 * NODE_MARGIN, axis=1)

    def clear(self, p, q):
        """Whether each segment ``p -> q`` ``(S, 2)`` keeps the clearance from every polygon."""
        p, q = np.atleast_2d(p), np.atleast_2d(q)
        if not self.polygons:
            return np.ones(len(p), dtype=bool)
        return np.all(segment_distance(p, q, self._a, self._b) >= self.clearance, axis=1)

    def to_goal(self, goal):
        """``D``: each node's length of the shortest clear route to ``goal`` (``inf``: none)."""
        key = (float(goal[0]), float(goal[1]))
        if key in self._dist:
            return self._dist[key]
        n = len(self.nodes)
        g = np.array(key)
        dist = np.full(n, math.inf)
        if n:
            seen = self.clear(self.nodes, np.broadcast_to(g, self.nodes.shape))
            lengths = np.hypot(*(self.nodes - g).T)
            heap = [(float(lengths[k]), k) for k in np.flatnonzero(seen)]
            heapq.heapify(heap)
            while heap:
                d, k = heapq.heappop(heap)
                if d >= dist[k]:
                    continue
                dist[k] = d
                for j in np.flatnonzero(self._sight[k]):
                    step = d + float(np.hypot(*(self.nodes[j] - self.nodes[k])))
                    if step < dist[j]:
                        heapq.heappush(heap, (step, j))
        self._dist[key] = dist
        return dist

    def targets(self, xy, goals):
        """Where each vehicle at ``xy`` ``(N, 2)`` heads for its ``goals`` ``(N, 2)``: the goal
        when the way there is clear, else the best clear node (module docstring); the goal
        too when no clear node leads there (the filter then holds it, and says so)."""
        xy, goals = np.asarray(xy, float), np.asarray(goals, float)
        out = goals.copy()
        if not self.polygons or not len(self.nodes):
            return out
        blocked = np.flatnonzero(~self.clear(xy, goals))
        for k in blocked:
            dist = self.to_goal(goals[k])
            seen = self.clear(np.broadcast_to(xy[k], self.nodes.shape), self.nodes)
            cost = np.where(seen, np.hypot(*(self.nodes - xy[k]).T) + dist, math.inf)
            best = int(np.argmin(cost))
            if math.isfinite(cost[best]):
                out[k] = self.nodes[best]
        return out


def _convex_corners(ob, offset):
    """A polygon's convex corners moved out by ``offset``: where its two edges, each moved out
    by ``offset``, meet."""
    return [b + offset * (n_in + n_out) / (1.0 + float(n_in @ n_out))
            for b, n_in, n_out, turn in ob.corners() if turn > 1e-9]
