"""Heading constraints between two vehicles (paper eqs. (22)-(23), corrections item 1)."""
import numpy as np

from coord_ros.core.angles import wrap, wrap_array
from coord_ros.core.constraints.base import (
    Batch, check_bounds, Constraint, EQUALITY, Evaluation, INEQUALITY, member_values,
    state_indices, zeros)
from coord_ros.core.declarations import Param


class _HeadingPair(Constraint):
    def __init__(self, name, vehicles, models):
        super().__init__(name, vehicles, models)
        (self.th_i,) = state_indices(name, models[0], 'theta')
        (self.th_j,) = state_indices(name, models[1], 'theta')
        self.n_i, self.n_j = models[0].n_states, models[1].n_states

    def rows(self, sign):
        ji, jj = zeros(self.n_i), zeros(self.n_j)
        ji[self.th_i], jj[self.th_j] = sign, -sign
        return ji, jj

    @classmethod
    def heading_kernel(cls, members, offset, signs, constant):
        """Rows ``sign_k wrap(th_i - th_j - offset) + constant_k``: constant Jacobians."""
        c0 = members[0]
        E, r = constant.shape
        signs = np.asarray(signs, dtype=float)
        jac_i = np.zeros((E, r, c0.n_i))
        jac_j = np.zeros((E, r, c0.n_j))
        jac_i[:, :, c0.th_i] = signs
        jac_j[:, :, c0.th_j] = -signs
        dt = np.zeros((E, r))
        ti, tj = c0.th_i, c0.th_j

        def kernel(X_i, X_j, t):
            diff = wrap_array(X_i[:, ti] - X_j[:, tj] - offset)
            return Batch(diff[:, None] * signs + constant, jac_i, jac_j, dt)
        return kernel


class Heading(_HeadingPair):
    """Heading offset ``Phi2 = wrap(th_i - th_j - delta) = 0`` [rad].

    Codistribution ``dth_i - dth_j`` (corrections item 1; the paper prints ``th_i dth_i - ...``).
    """

    kind = EQUALITY
    type_name = 'heading'
    units = 'rad'
    params = (Param('offset', unit='rad', default=0.0, doc='delta'),)
    doc = '`wrap(theta_i - theta_j - offset) = 0`, Phi2 (eq. 22, corrected)'
    rows_doc = '1 equality [rad]'

    def __init__(self, name, vehicles, models, offset=0.0):
        super().__init__(name, vehicles, models)
        self.offset = float(offset)

    def evaluate(self, p_i, p_j=None, t=0.0):
        ji, jj = self.rows(1.0)
        return Evaluation([wrap(p_i[self.th_i] - p_j[self.th_j] - self.offset)], [ji], [jj],
                          [0.0])

    @classmethod
    def compile_batch(cls, members):
        offset = member_values(members, lambda c: c.offset)
        return cls.heading_kernel(members, offset, (1.0,), np.zeros((len(members), 1)))

    def describe(self):
        return {**super().describe(), 'offset': self.offset}


class HeadingBand(_HeadingPair):
    """Heading band ``delta- <= wrap(th_i - th_j) <= delta+`` as two rows [rad] (eq. (23)).

    Codistribution ``+-(dth_i - dth_j)`` (corrections item 1).
    """

    kind = INEQUALITY
    type_name = 'heading_band'
    units = 'rad'
    row_labels = ('lower', 'upper')
    params = (Param('lower', unit='rad', doc='delta-'), Param('upper', unit='rad', doc='delta+'))
    doc = '`lower <= wrap(theta_i - theta_j) <= upper`, I2 (eq. 23, corrected)'
    rows_doc = '`lower`, `upper` [rad]'

    def __init__(self, name, vehicles, models, lower, upper):
        super().__init__(name, vehicles, models)
        self.lower, self.upper = check_bounds(name, lower, upper, 'heading')

    def evaluate(self, p_i, p_j=None, t=0.0):
        diff = wrap(p_i[self.th_i] - p_j[self.th_j])
        ui, uj = self.rows(1.0)
        li, lj = self.rows(-1.0)
        return Evaluation([self.lower - diff, diff - self.upper], [li, ui], [lj, uj],
                          [0.0, 0.0])

    @classmethod
    def compile_batch(cls, members):
        const = member_values(members, lambda c: [c.lower, -c.upper])
        return cls.heading_kernel(members, 0.0, (-1.0, 1.0), const)

    def describe(self):
        return {**super().describe(), 'lower': self.lower, 'upper': self.upper}
