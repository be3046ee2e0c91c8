"""Obstacles in the world: round ones (a centre that may move on a known path, a radius) and
polygons (three or more vertices, convex or not; a wall is a thin polygon).

A vehicle keeps at least its *clearance* ``c`` from every obstacle
(:class:`~coord_ros.core.constraints.obstacle.ObstacleClearance`):

* circle, centre ``o(t)``, radius ``rho``: one row ``(rho + c)^2 / 2 - |p - o(t)|^2 / 2 <= 0``
  [m^2], the separation row of a vehicle from a point at distance ``rho + c``; its explicit
  time derivative is ``(p - o) . o'(t)``;
* polygon: one row per edge, ``c^2 / 2 - d_e(p)^2 / 2 <= 0`` [m^2] with ``d_e`` the distance
  from the vehicle's position to edge ``e`` (a segment). The squared distance to a segment is
  continuously differentiable everywhere (the squared distance to any convex set is; its
  gradient is ``2 (p - q)``, ``q`` the nearest point), so each row is smooth enough for the
  barrier. Keeping every row keeps the vehicle out of the union of the edges' capsules: its
  distance to the polygon's boundary stays at least ``c`` (corners come out rounded), and a
  vehicle that starts outside the polygon never crosses an edge, for a concave polygon too.

Each obstacle has an *anchor* (the centre; a polygon's bounding circle's centre) and an
*extent* (the radius; the bounding circle's radius): a row cannot bind while the vehicle is
farther than its bind radius plus the extent from the anchor, which is how the layout prunes
obstacle rows as it prunes separation pairs (:mod:`coord_ros.core.pruning`).
"""
from dataclasses import dataclass
import math

import numpy as np

from coord_ros.core.errors import CoordError
from coord_ros.core.expressions import time_function

CIRCLE = 'circle'
POLYGON = 'polygon'
#: Default clearance [m] every vehicle keeps from every obstacle (scenario key ``clearance``).
CLEARANCE = 0.15


@dataclass(frozen=True, eq=False)
class Obstacle:
    """One obstacle.

    Attributes:
        name: its name (rows are named ``obstacle:<name>:<vehicle>``).
        shape: :data:`CIRCLE` or :data:`POLYGON`.
        center: a circle's centre, two numbers or formulas of ``t`` (text).
        radius: a circle's radius [m].
        vertices: a polygon's vertices, ``(k, 2)``, in order (either sense).
    """

    name: str
    shape: str
    center: tuple = ()
    radius: float = 0.0
    vertices: tuple = ()

    def __post_init__(self):
        if self.shape == CIRCLE:
            if not (math.isfinite(self.radius) and self.radius > 0.0):
                raise CoordError(f'obstacle {self.name}: radius must be > 0, got {self.radius}')
            fns = []
            for k, c in enumerate(self.center):
                if isinstance(c, str):
                    fns.append(time_function(c, f'obstacle {self.name} center[{k}]'))
                else:
                    fns.append((lambda t, c=float(c): c, lambda t: 0.0))
            object.__setattr__(self, '_center', tuple(fns))
        elif self.shape == POLYGON:
            v = np.asarray(self.vertices, dtype=float)
            if v.ndim != 2 or v.shape[0] < 3 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
                raise CoordError(f'obstacle {self.name}: a polygon needs three or more [x, y] '
                                 'vertices')
            a, b = v, np.roll(v, -1, axis=0)
            if np.any(np.hypot(*(b - a).T) <= 0.0):
                raise CoordError(f'obstacle {self.name}: two consecutive vertices coincide')
            object.__setattr__(self, '_edges', (a, b))
        else:
            raise CoordError(f'obstacle {self.name}: unknown shape {self.shape!r}')

    @property
    def moving(self):
        """Whether its centre follows formulas of ``t``."""
        return self.shape == CIRCLE and any(isinstance(c, str) for c in self.center)

    @property
    def n_edges(self):
        return len(self.vertices) if self.shape == POLYGON else 0

    def center_at(self, t):
        """A circle's centre at ``t`` and its velocity: ``((x, y), (x', y'))``."""
        (fx, dx), (fy, dy) = self._center
        return (float(fx(t)), float(fy(t))), (float(dx(t)), float(dy(t)))

    @property
    def edges(self):
        """A polygon's edges ``(a, b)``: start and end points, each ``(k, 2)``."""
        return self._edges

    def anchor(self, t=0.0):
        """The point the pruning measures from: the centre, or the middle of the polygon's
        bounding box."""
        if self.shape == CIRCLE:
            return np.array(self.center_at(t)[0])
        v = np.asarray(self.vertices, dtype=float)
        return 0.5 * (v.min(axis=0) + v.max(axis=0))

    @property
    def extent(self):
        """How far the obstacle reaches from its anchor [m]."""
        if self.shape == CIRCLE:
            return float(self.radius)
        v = np.asarray(self.vertices, dtype=float)
        return float(np.max(np.hypot(*(v - self.anchor()).T)))

    def distance(self, xy, t=0.0):
        """Distance [m] from points ``xy`` ``(K, 2)`` to the obstacle's surface (negative
        inside a circle; a polygon's is to its boundary, 0 on it)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        if self.shape == CIRCLE:
            c = np.array(self.center_at(t)[0])
            return np.hypot(*(xy - c).T) - self.radius
        return np.sqrt(np.min(segment_sq_distance(xy[:, None, :], *self.edges)[0], axis=1))

    def corners(self):
        """A polygon's corners in counter-clockwise order: ``(vertex, outward normal of the
        edge into it, of the edge out of it, the turn between them [rad])``; the turn is > 0
        at a convex corner, <= 0 at a concave one."""
        v = np.asarray(self.vertices, dtype=float)
        area2 = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
        if area2 < 0:                     # counter-clockwise, so that the right is outside
            v = v[::-1]
        out, k = [], len(v)
        for i in range(k):
            a, b, c = v[i - 1], v[i], v[(i + 1) % k]
            n_in = np.array([(b - a)[1], -(b - a)[0]]) / np.hypot(*(b - a))
            n_out = np.array([(c - b)[1], -(c - b)[0]]) / np.hypot(*(c - b))
            turn = math.atan2(n_in[0] * n_out[1] - n_in[1] * n_out[0], float(n_in @ n_out))
            out.append((b, n_in, n_out, turn))
        return out

    def grown_outline(self, clearance, n=24):
        """The boundary vehicles keep outside of, as a closed list of points (what plots and
        markers draw): a circle of ``radius + clearance``; a polygon's edges moved out by
        ``clearance``, each convex corner rounded by an arc (a concave corner joins the two
        moved edges' ends). Empty for a polygon without a clearance."""
        if self.shape == CIRCLE:
            (cx, cy), _ = self.center_at(0.0)
            r = self.radius + clearance
            return [(cx + r * math.cos(a), cy + r * math.sin(a))
                    for a in np.linspace(0.0, 2.0 * math.pi, 2 * n + 1)]
        if clearance <= 0.0:
            return []
        pts = []
        for b, n_in, n_out, turn in self.corners():
            a0 = math.atan2(n_in[1], n_in[0])
            if turn <= 0.0:               # a concave corner: where the moved edges meet
                m = b + clearance * (n_in + n_out) / (1.0 + float(n_in @ n_out))
                pts.append((float(m[0]), float(m[1])))
                continue
            steps = max(2, int(turn / (2.0 * math.pi) * n) + 2)
            for s in np.linspace(0.0, 1.0, steps):
                ang = a0 + s * turn
                pts.append((float(b[0] + clearance * math.cos(ang)),
                            float(b[1] + clearance * math.sin(ang))))
        return pts + pts[:1]

    def inside(self, xy):
        """Whether points ``xy`` ``(K, 2)`` lie inside a polygon (even-odd rule) or a circle
        (at ``t = 0``)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        if self.shape == CIRCLE:
            return self.distance(xy) < 0.0
        a, b = self.edges
        x, y = xy[:, None, 0], xy[:, None, 1]
        crosses = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide='ignore', invalid='ignore'):
            at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        return np.sum(crosses & (x < at), axis=1) % 2 == 1


def segment_sq_distance(p, a, b):
    """Squared distance from points ``p`` to segments ``a -> b`` and the nearest points:
    ``(d^2, q)``; shapes broadcast over the last axis of 2 (``p (..., 2)``, ``a, b (k, 2)``)."""
    ab = b - a
    w = p - a
    s = np.clip(np.sum(w * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300),
                0.0, 1.0)                        # a point (a = b): its distance
    q = a + s[..., None] * ab
    e = p - q
    return np.sum(e * e, axis=-1), q


def obstacles_of(task):
    """The obstacles a task's vehicles keep clear of, each once, in the order first met, with
    the smallest clearance any vehicle keeps from it: ``[(obstacle, clearance)]``."""
    out = {}
    for c in task.constraints:
        ob = getattr(c, 'obstacle', None)
        if isinstance(ob, Obstacle):
            out[ob] = min(out.get(ob, math.inf), c.clearance)
    return list(out.items())
