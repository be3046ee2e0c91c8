"""Bounds on one state of one vehicle, e.g. the car's steering angle ``|phi| <= phi_max``."""
import numpy as np

from coord_ros.core.constraints.base import (
    Batch, check_bounds, Constraint, Evaluation, INEQUALITY, member_values, state_indices, zeros)
from coord_ros.core.declarations import Param, STRING


class StateBand(Constraint):
    """``lower <= p_k <= upper`` as two rows ``g <= 0`` [state units]."""

    kind = INEQUALITY
    type_name = 'state_band'
    row_labels = ('lower', 'upper')
    params = (Param('state', STRING, doc="a state name of the vehicle's model"),
              Param('lower', unit='state units'), Param('upper', unit='state units'))
    roles = ('vehicle',)
    doc = "`lower <= p_k <= upper`; as a vehicle's `state_limits`"
    rows_doc = '`lower`, `upper` [state units]'

    def __init__(self, name, vehicles, models, state, lower, upper):
        super().__init__(name, vehicles, models)
        self.state = str(state)
        (self.k,) = state_indices(name, models[0], self.state)
        self.n = models[0].n_states
        self.lower, self.upper = check_bounds(name, lower, upper, self.state)

    def evaluate(self, p_i, p_j=None, t=0.0):
        lo, up = zeros(self.n), zeros(self.n)
        lo[self.k], up[self.k] = -1.0, 1.0
        x = p_i[self.k]
        return Evaluation([self.lower - x, x - self.upper], [lo, up], None, [0.0, 0.0])

    def batch_key(self):
        return super().batch_key() + (self.k,)

    @classmethod
    def compile_batch(cls, members):
        c0 = members[0]
        E, k = len(members), c0.k
        const = member_values(members, lambda c: [c.lower, -c.upper])
        jac = np.zeros((E, 2, c0.n))
        jac[:, 0, k], jac[:, 1, k] = -1.0, 1.0
        dt = np.zeros((E, 2))
        sign = np.array([-1.0, 1.0])

        def kernel(X_i, X_j, t):
            return Batch(X_i[:, k][:, None] * sign + const, jac, None, dt)
        return kernel

    def describe(self):
        return {**super().describe(), 'state': self.state, 'lower': self.lower,
                'upper': self.upper}
