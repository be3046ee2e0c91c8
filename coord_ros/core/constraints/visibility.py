"""Visibility constraints: vehicle j keeps vehicle i in view (eqs. (24)-(26), corrections 2-3).

``a_ij = p_i - p_j`` points from the observer j to the target i; ``b_j = (cos th_j, sin th_j)``
and ``c_j = (-sin th_j, cos th_j)``. Both constraints are singular at ``a_ij = 0``
(Remark singA) and are *different* constraints (corrections item 3).
"""
import math

import numpy as np

from coord_ros.core.angles import wrap, wrap_array
from coord_ros.core.constraints.base import (
    Batch, check_bounds, Constraint, Evaluation, INEQUALITY, member_values, state_indices, zeros)
from coord_ros.core.declarations import Param
from coord_ros.core.errors import ConstraintError

#: Below this distance [m] the line of sight is undefined.
MIN_DISTANCE = 1e-9


class _LineOfSight(Constraint):
    kind = INEQUALITY
    roles = ('target', 'observer')

    def __init__(self, name, vehicles, models):
        super().__init__(name, vehicles, models)
        self.pos_i = state_indices(name, models[0], 'x', 'y')
        self.pos_j = state_indices(name, models[1], 'x', 'y')
        (self.th_j,) = state_indices(name, models[1], 'theta')
        self.n_i, self.n_j = models[0].n_states, models[1].n_states

    def geometry(self, p_i, p_j):
        ax = p_i[self.pos_i[0]] - p_j[self.pos_j[0]]
        ay = p_i[self.pos_i[1]] - p_j[self.pos_j[1]]
        return ax, ay, math.hypot(ax, ay), math.cos(p_j[self.th_j]), math.sin(p_j[self.th_j])

    def singularity(self, p_i, p_j=None, t=0.0):
        if self.geometry(p_i, p_j)[2] < MIN_DISTANCE:
            return (f'{self.name}: zero distance between {self.vehicles[0]} and '
                    f'{self.vehicles[1]}, the line of sight is undefined')
        return None

    def cosine(self, p_i, p_j):
        """``<a_ij, b_j> / |a_ij|``, the cosine of the angle off the observer's heading."""
        ax, ay, r, c, s = self.geometry(p_i, p_j)
        return (ax * c + ay * s) / r if r >= MIN_DISTANCE else float('nan')


class Bearing(_LineOfSight):
    """Bearing band ``D- <= wrap(atan2(a_y, a_x) - th_j) <= D+`` as two rows [rad] (eq. (24)).

    Uses ``atan2`` with wrapping (corrections item 3). Gradient of the bearing ``beta``:
    ``(a_x da_y - a_y da_x) / |a|^2 - dth_j``.
    """

    type_name = 'bearing'
    units = 'rad'
    row_labels = ('lower', 'upper')
    params = (Param('lower', unit='rad', doc='D-'), Param('upper', unit='rad', doc='D+'))
    doc = '`lower <= wrap(atan2(a_y, a_x) - theta_obs) <= upper`, I3 (eq. 24, with atan2)'
    rows_doc = '`lower`, `upper` [rad]'

    def __init__(self, name, vehicles, models, lower, upper):
        super().__init__(name, vehicles, models)
        self.lower, self.upper = check_bounds(name, lower, upper, 'bearing')

    def evaluate(self, p_i, p_j=None, t=0.0):
        ax, ay, r, _, _ = self.geometry(p_i, p_j)
        r2 = max(r * r, MIN_DISTANCE ** 2)
        beta = wrap(math.atan2(ay, ax) - p_j[self.th_j])
        ui, uj = zeros(self.n_i), zeros(self.n_j)
        ui[self.pos_i[0]], ui[self.pos_i[1]] = -ay / r2, ax / r2
        uj[self.pos_j[0]], uj[self.pos_j[1]] = ay / r2, -ax / r2
        uj[self.th_j] = -1.0
        li, lj = [-v for v in ui], [-v for v in uj]
        return Evaluation([self.lower - beta, beta - self.upper], [li, ui], [lj, uj],
                          [0.0, 0.0])

    @classmethod
    def compile_batch(cls, members):
        c0 = members[0]
        (ix, iy), (jx, jy), th = c0.pos_i, c0.pos_j, c0.th_j
        E = len(members)
        lower = member_values(members, lambda c: c.lower)
        upper = member_values(members, lambda c: c.upper)
        jac_i, jac_j = np.zeros((E, 2, c0.n_i)), np.zeros((E, 2, c0.n_j))
        jac_j[:, 0, th], jac_j[:, 1, th] = 1.0, -1.0
        value, dt = np.zeros((E, 2)), np.zeros((E, 2))
        sign = np.array([-1.0, 1.0])

        def kernel(X_i, X_j, t):
            ax = X_i[:, ix] - X_j[:, jx]
            ay = X_i[:, iy] - X_j[:, jy]
            r2 = np.maximum(ax * ax + ay * ay, MIN_DISTANCE ** 2)
            beta = wrap_array(np.arctan2(ay, ax) - X_j[:, th])
            gx, gy = (-ay / r2)[:, None] * sign, (ax / r2)[:, None] * sign
            jac_i[:, :, ix], jac_i[:, :, iy] = gx, gy
            jac_j[:, :, jx], jac_j[:, :, jy] = -gx, -gy
            value[:, 0] = lower - beta
            value[:, 1] = beta - upper
            return Batch(value, jac_i, jac_j, dt)
        return kernel

    def describe(self):
        return {**super().describe(), 'lower': self.lower, 'upper': self.upper}


class VisibilityCone(_LineOfSight):
    """Cosine visibility cone ``g = cos(D) |a_ij| - <a_ij, b_j> <= 0`` [m] (eq. (25)).

    Exact gradient (corrections item 2; eq. (26) as printed is wrong):
    ``dg = (cos(D) a/|a| - b_j) . (dp_i - dp_j) - <a, c_j> dth_j``.
    """

    type_name = 'visibility'
    units = 'm'
    params = (Param('angle', unit='rad', low=0.0, high=math.pi, open_low=True, open_high=True,
                    doc='the half-angle D of the cone'),)
    doc = ('`cos(D)|a| - <a, b_obs> <= 0`: the observer keeps the target within +-D of its '
           'heading, I4 (eq. 25, exact gradient)')
    rows_doc = '1 inequality [m]'

    def __init__(self, name, vehicles, models, angle):
        super().__init__(name, vehicles, models)
        self.angle = float(angle)
        if not (math.isfinite(self.angle) and 0.0 < self.angle < math.pi):
            raise ConstraintError(f'{name}: the visibility angle must lie in (0, pi) rad, '
                                  f'got {angle}')
        self.cos_angle = math.cos(self.angle)

    def evaluate(self, p_i, p_j=None, t=0.0):
        ax, ay, r, c, s = self.geometry(p_i, p_j)
        k = self.cos_angle / max(r, MIN_DISTANCE)
        gx, gy = k * ax - c, k * ay - s
        ji, jj = zeros(self.n_i), zeros(self.n_j)
        ji[self.pos_i[0]], ji[self.pos_i[1]] = gx, gy
        jj[self.pos_j[0]], jj[self.pos_j[1]] = -gx, -gy
        jj[self.th_j] = ax * s - ay * c          # -<a, c_j>
        return Evaluation([self.cos_angle * r - (ax * c + ay * s)], [ji], [jj], [0.0])

    @classmethod
    def compile_batch(cls, members):
        c0 = members[0]
        (ix, iy), (jx, jy), th = c0.pos_i, c0.pos_j, c0.th_j
        E = len(members)
        cos_d = member_values(members, lambda c: c.cos_angle)
        jac_i, jac_j = np.zeros((E, 1, c0.n_i)), np.zeros((E, 1, c0.n_j))
        dt = np.zeros((E, 1))

        def kernel(X_i, X_j, t):
            ax = X_i[:, ix] - X_j[:, jx]
            ay = X_i[:, iy] - X_j[:, jy]
            r = np.hypot(ax, ay)
            c, s = np.cos(X_j[:, th]), np.sin(X_j[:, th])
            k = cos_d / np.maximum(r, MIN_DISTANCE)
            gx, gy = k * ax - c, k * ay - s
            jac_i[:, 0, ix], jac_i[:, 0, iy] = gx, gy
            jac_j[:, 0, jx], jac_j[:, 0, jy] = -gx, -gy
            jac_j[:, 0, th] = ax * s - ay * c
            return Batch((cos_d * r - (ax * c + ay * s))[:, None], jac_i, jac_j, dt)
        return kernel

    def describe(self):
        return {**super().describe(), 'angle': self.angle}
