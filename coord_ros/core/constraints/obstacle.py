"""A vehicle's clearance from one obstacle (:mod:`coord_ros.core.obstacles`): a circle's one
row or a polygon's row per edge, ``(c_eff^2 - d^2) / 2 <= 0`` [m^2].

Made by the scenario loader from the top-level ``obstacles:`` list (one constraint per
vehicle with planar states and obstacle, named ``obstacle:<obstacle>:<vehicle>``), not
written as a ``constraints:`` entry. Prunable: a row cannot bind the motion QP while the
vehicle is farther from the obstacle's anchor than its bind radius plus the obstacle's
extent.
"""
import math

import numpy as np

from coord_ros.core.constraints.base import (
    Batch, Constraint, Evaluation, INEQUALITY, member_values, state_indices, zeros)
from coord_ros.core.errors import ConstraintError
from coord_ros.core.obstacles import CIRCLE, segment_sq_distance
from coord_ros.core.pruning import bind_radius


class ObstacleClearance(Constraint):
    """Vehicle ``i`` keeps at least ``clearance`` [m] from ``obstacle``."""

    kind = INEQUALITY
    type_name = 'obstacle'
    units = 'm^2'
    prunable = True
    roles = ('vehicle',)
    doc = ('`(rho + c)^2/2 - |p - o(t)|^2/2 <= 0` (circle) or `c^2/2 - d_e(p)^2/2 <= 0` per '
           'edge (polygon): at least the clearance c from the obstacle')
    rows_doc = '1 per circle, 1 per polygon edge [m^2]'

    def __init__(self, name, vehicles, models, obstacle, clearance):
        super().__init__(name, vehicles, models)
        self.obstacle = obstacle
        self.clearance = float(clearance)
        if not (math.isfinite(self.clearance) and self.clearance >= 0.0):
            raise ConstraintError(f'{name}: clearance must be a number >= 0')
        if obstacle.shape != CIRCLE and self.clearance <= 0.0:
            raise ConstraintError(f'{name}: clearance from a polygon must be > 0')
        self.pos = state_indices(name, models[0], 'x', 'y')
        self.n = models[0].n_states
        self.row_labels = (('',) if obstacle.shape == CIRCLE
                           else tuple(f'e{k}' for k in range(obstacle.n_edges)))
        #: the distance [m] from the anchor (circle: centre) within which rows are kept
        self.reach_distance = (obstacle.radius + self.clearance if obstacle.shape == CIRCLE
                               else self.clearance)

    def evaluate(self, p_i, p_j=None, t=0.0):
        (ix, iy), ob = self.pos, self.obstacle
        x, y = float(p_i[ix]), float(p_i[iy])
        if ob.shape == CIRCLE:
            (ox, oy), (vx, vy) = ob.center_at(t)
            ax, ay = x - ox, y - oy
            jac = zeros(self.n)
            jac[ix], jac[iy] = -ax, -ay
            R = self.reach_distance
            return Evaluation([0.5 * (R * R - ax * ax - ay * ay)], [jac], None,
                              [ax * vx + ay * vy])
        d2, q = segment_sq_distance(np.array([x, y]), *ob.edges)        # (k,), (k, 2)
        values, jacs = [], []
        c2 = self.clearance ** 2
        for k in range(ob.n_edges):
            jac = zeros(self.n)
            jac[ix], jac[iy] = -(x - float(q[k, 0])), -(y - float(q[k, 1]))
            values.append(0.5 * (c2 - float(d2[k])))
            jacs.append(jac)
        return Evaluation(values, jacs, None, [0.0] * ob.n_edges)

    def batch_key(self):
        return super().batch_key() + (id(self.obstacle), self.pos)

    @classmethod
    def compile_batch(cls, members):
        c0 = members[0]
        ob, (ix, iy), n = c0.obstacle, c0.pos, c0.n
        reach = member_values(members, lambda c: c.reach_distance)
        if ob.shape == CIRCLE:
            def kernel(X_i, X_j, t, sel=None):
                (ox, oy), (vx, vy) = ob.center_at(t)
                R = reach if sel is None else reach[sel]
                ax, ay = X_i[:, ix] - ox, X_i[:, iy] - oy
                jac = np.zeros((X_i.shape[0], 1, n))
                jac[:, 0, ix], jac[:, 0, iy] = -ax, -ay
                value = 0.5 * (R * R - ax * ax - ay * ay)
                return Batch(value[:, None], jac, None, (ax * vx + ay * vy)[:, None])
            return kernel
        a, b = ob.edges
        k = ob.n_edges

        def kernel(X_i, X_j, t, sel=None):
            c = reach if sel is None else reach[sel]
            xy = X_i[:, [ix, iy]]
            d2, q = segment_sq_distance(xy[:, None, :], a, b)          # (E, k), (E, k, 2)
            e = xy[:, None, :] - q
            jac = np.zeros((X_i.shape[0], k, n))
            jac[:, :, ix], jac[:, :, iy] = -e[..., 0], -e[..., 1]
            return Batch(0.5 * (c[:, None] ** 2 - d2), jac, None, np.zeros((X_i.shape[0], k)))
        return kernel

    # pruning ---------------------------------------------------------------------------------
    @classmethod
    def bind_radii(cls, members, closing_speeds, options):
        """How far from the obstacle's anchor [m] each member's rows can bind the motion QP:
        the bind radius of its reach distance (a separation from a point,
        :func:`~coord_ros.core.pruning.bind_radius`) plus, for a polygon, the extent (an
        edge is within the extent of the anchor); ``inf`` for a moving obstacle."""
        c0 = members[0]
        if c0.obstacle.moving:
            return np.full(len(members), math.inf)
        r = bind_radius(member_values(members, lambda c: c.reach_distance), closing_speeds,
                        options)
        return r if c0.obstacle.shape == CIRCLE else r + c0.obstacle.extent

    def report(self, values):
        """``closest_approach`` [m]: the smallest distance from the vehicle to the obstacle's
        surface, from the largest recorded row value."""
        g = float(np.nanmax(values))
        d = math.sqrt(max(self.reach_distance ** 2 - 2.0 * g, 0.0))
        if self.obstacle.shape == CIRCLE:
            d -= self.obstacle.radius
        return {'closest_approach': d}

    def describe(self):
        return {**super().describe(), 'obstacle': self.obstacle.name,
                'clearance': self.clearance}
