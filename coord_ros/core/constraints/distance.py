"""Distance constraints between two vehicles (paper eqs. (19)-(21))."""
import math

import numpy as np

from coord_ros.core.constraints.base import (
    Batch, check_bounds, Constraint, EQUALITY, Evaluation, INEQUALITY, MAX_MAGNITUDE,
    member_values, state_indices, zeros)
from coord_ros.core.declarations import Param
from coord_ros.core.errors import ConstraintError
from coord_ros.core.pruning import bind_radius

_D = dict(unit='m', low=0.0, open_low=True)


def positive_distance(name, distance):
    """``distance`` as a float in ``(0, MAX_MAGNITUDE]``, or a :class:`ConstraintError`."""
    distance = float(distance)
    if not (math.isfinite(distance) and 0.0 < distance <= MAX_MAGNITUDE):
        raise ConstraintError(f'{name}: distance must be a positive number up to '
                              f'{MAX_MAGNITUDE:g}')
    return distance


class _Planar(Constraint):
    """Shared geometry: ``a_ij = (x_i - x_j, y_i - y_j)``."""

    __slots__ = ('pos_i', 'pos_j', 'n_i', 'n_j')

    def __init__(self, name, vehicles, models):
        super().__init__(name, vehicles, models)
        self.pos_i = state_indices(name, models[0], 'x', 'y')
        self.pos_j = state_indices(name, models[1], 'x', 'y')
        self.n_i, self.n_j = models[0].n_states, models[1].n_states

    def offset(self, p_i, p_j):
        return p_i[self.pos_i[0]] - p_j[self.pos_j[0]], p_i[self.pos_i[1]] - p_j[self.pos_j[1]]

    def planar_rows(self, ax, ay, scale=1.0):
        """Jacobian rows of ``scale * (1/2)|a|^2``: ``scale * a . (dp_i - dp_j)``."""
        ji, jj = zeros(self.n_i), zeros(self.n_j)
        ji[self.pos_i[0]], ji[self.pos_i[1]] = scale * ax, scale * ay
        jj[self.pos_j[0]], jj[self.pos_j[1]] = -scale * ax, -scale * ay
        return ji, jj

    @classmethod
    def planar_kernel(cls, members, constant, signs):
        """A batch kernel for rows ``sign_k (1/2)|a|^2 + constant_k`` (one column of
        ``constant`` per row, ``(E, r)``), the shared form of every distance family."""
        c0 = members[0]
        (ix, iy), (jx, jy) = c0.pos_i, c0.pos_j
        E, r = constant.shape
        signs = np.asarray(signs, dtype=float)
        # buffers grown to the most edges asked at once (a pruned family asks for the few in
        # reach, never all of its half million)
        buf = {'k': -1}

        def kernel(X_i, X_j, t, sel=None):
            # sel: the members these rows of X are (a pruned family's edges in reach)
            k = X_i.shape[0]
            if k > buf['k']:
                size = min(E, max(k, 2 * buf['k']))
                buf.update(k=size, ji=np.zeros((size, r, c0.n_i)),
                           jj=np.zeros((size, r, c0.n_j)), dt=np.zeros((size, r)))
            ji, jj, d = buf['ji'][:k], buf['jj'][:k], buf['dt'][:k]
            const = constant if sel is None else constant[sel]
            ax = X_i[:, ix] - X_j[:, jx]
            ay = X_i[:, iy] - X_j[:, jy]
            half = 0.5 * (ax * ax + ay * ay)
            sx, sy = ax[:, None] * signs, ay[:, None] * signs
            ji[:, :, ix], ji[:, :, iy] = sx, sy
            jj[:, :, jx], jj[:, :, jy] = -sx, -sy
            return Batch(half[:, None] * signs + const, ji, jj, d)

        def values(X, start_i, start_j, t):
            # the rows' values alone, from the stacked state and where each edge's states
            # start in it: what a check of a state reads, without gathering whole states or
            # filling the Jacobians (a fifth of the kernel's time on half a million pairs)
            ax = X[start_i + ix] - X[start_j + jx]
            ay = X[start_i + iy] - X[start_j + jy]
            half = 0.5 * (ax * ax + ay * ay)
            return half[:, None] * signs + constant
        kernel.values = values
        return kernel


class Distance(_Planar):
    """Distance equality ``Phi1 = (1/2)|a_ij|^2 - (1/2) d^2 = 0`` [m^2] (paper eq. (19)).

    Codistribution ``Omega_E = a_ij . (dp_i - dp_j)`` (paper eq. (20)).
    """

    kind = EQUALITY
    type_name = 'distance'
    units = 'm^2'
    params = (Param('distance', doc='the distance d to keep', **_D),)
    doc = '`(1/2)|a_ij|^2 - (1/2)d^2 = 0`, Phi1 (eq. 19)'
    rows_doc = '1 equality [m^2]'

    def __init__(self, name, vehicles, models, distance):
        super().__init__(name, vehicles, models)
        self.distance = positive_distance(name, distance)

    def evaluate(self, p_i, p_j=None, t=0.0):
        ax, ay = self.offset(p_i, p_j)
        ji, jj = self.planar_rows(ax, ay)
        return Evaluation([0.5 * (ax * ax + ay * ay - self.distance ** 2)], [ji], [jj], [0.0])

    @classmethod
    def compile_batch(cls, members):
        const = member_values(members, lambda c: [-0.5 * c.distance ** 2])
        return cls.planar_kernel(members, const, (1.0,))

    def singularity(self, p_i, p_j=None, t=0.0):
        ax, ay = self.offset(p_i, p_j)
        if math.hypot(ax, ay) < 1e-9:
            return f'{self.name}: zero distance between {self.vehicles[0]} and {self.vehicles[1]}'
        return None

    def describe(self):
        return {**super().describe(), 'distance': self.distance}


class DistanceBand(_Planar):
    """Distance band ``d- <= |a_ij| <= d+`` as two rows ``g <= 0`` [m^2] (paper eq. (21)).

    ``lower: (1/2)(d-)^2 - (1/2)|a|^2``, Jacobian ``-Omega_E``;
    ``upper: (1/2)|a|^2 - (1/2)(d+)^2``, Jacobian ``+Omega_E``.
    """

    kind = INEQUALITY
    type_name = 'distance_band'
    units = 'm^2'
    row_labels = ('lower', 'upper')
    params = (Param('lower', unit='m', low=0.0, doc='d-'),
              Param('upper', doc='d+', **_D))
    doc = '`d- <= |a_ij| <= d+`, I1 (eq. 21)'
    rows_doc = '`lower`, `upper` [m^2]'

    def __init__(self, name, vehicles, models, lower, upper):
        super().__init__(name, vehicles, models)
        self.lower, self.upper = check_bounds(name, lower, upper, 'distance')
        if self.lower < 0.0:
            raise ConstraintError(f'{name}: the lower distance bound must be >= 0')

    def evaluate(self, p_i, p_j=None, t=0.0):
        ax, ay = self.offset(p_i, p_j)
        half = 0.5 * (ax * ax + ay * ay)
        ji, jj = self.planar_rows(ax, ay)
        ni, nj = self.planar_rows(ax, ay, -1.0)
        return Evaluation([0.5 * self.lower ** 2 - half, half - 0.5 * self.upper ** 2],
                          [ni, ji], [nj, jj], [0.0, 0.0])

    @classmethod
    def compile_batch(cls, members):
        const = member_values(members, lambda c: [0.5 * c.lower ** 2, -0.5 * c.upper ** 2])
        return cls.planar_kernel(members, const, (-1.0, 1.0))

    singularity = Distance.singularity

    def describe(self):
        return {**super().describe(), 'lower': self.lower, 'upper': self.upper}


class Separation(_Planar):
    """Separation (collision avoidance) ``|a_ij| >= r`` as one row
    ``g = (1/2) r^2 - (1/2)|a_ij|^2 <= 0`` [m^2]: the lower side of the band I1 (eq. (21)),
    Jacobian ``-Omega_E``. With ``between: all`` a scenario keeps every pair apart.
    """

    __slots__ = ('distance',)
    kind = INEQUALITY
    type_name = 'separation'
    units = 'm^2'
    #: far pairs can be left out of the motion QP (:mod:`coord_ros.core.pruning`)
    prunable = True
    params = (Param('distance', doc='the distance r to keep at least', **_D),)
    doc = ('`(1/2)r^2 - (1/2)|a_ij|^2 <= 0`: at least r apart (collision avoidance), the lower '
           'side of I1; give it for many pairs with `between: all`')
    rows_doc = '1 inequality [m^2]'

    def __init__(self, name, vehicles, models, distance):
        super().__init__(name, vehicles, models)
        self.distance = positive_distance(name, distance)

    def evaluate(self, p_i, p_j=None, t=0.0):
        ax, ay = self.offset(p_i, p_j)
        ni, nj = self.planar_rows(ax, ay, -1.0)
        return Evaluation([0.5 * (self.distance ** 2 - ax * ax - ay * ay)], [ni], [nj], [0.0])

    @classmethod
    def compile_batch(cls, members):
        d = member_values(members, lambda c: c.distance)
        return cls.planar_kernel(members, 0.5 * d[:, None] ** 2, (-1.0,))

    singularity = Distance.singularity

    def bind_radius(self, closing_speed, options):
        """Beyond this distance [m] the row cannot bind the motion QP
        (:func:`coord_ros.core.pruning.bind_radius`)."""
        return bind_radius(self.distance, closing_speed, options)

    @classmethod
    def bind_radii(cls, members, closing_speeds, options):
        """:meth:`bind_radius` of every member at once (one family's pairs)."""
        return bind_radius(member_values(members, lambda c: c.distance),
                           closing_speeds, options)

    def report(self, values):
        """``min_distance`` [m]: ``|a| = sqrt(r^2 - 2 g)`` at the largest recorded ``g``."""
        g = float(np.nanmax(values))
        return {'min_distance': math.sqrt(max(self.distance ** 2 - 2.0 * g, 0.0))}

    def describe(self):
        return {**super().describe(), 'distance': self.distance}
