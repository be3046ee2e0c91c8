"""Relative-position (formation) equality, possibly time-varying (paper eq. (9))."""
import numpy as np

from coord_ros.core.constraints.base import (
    Batch, Constraint, EQUALITY, Evaluation, state_indices, zeros)
from coord_ros.core.declarations import OFFSET, Param
from coord_ros.core.expressions import time_function


class RelativePosition(Constraint):
    """``p_i - p_j - o(t) = 0`` in the plane, two rows ``x`` and ``y`` [m].

    ``o(t) = (o_x(t), o_y(t))`` are formulas of ``t`` (numbers for a rigid formation);
    ``T_E = -dPhi/dt = o'(t)``.
    """

    kind = EQUALITY
    type_name = 'relative_position'
    units = 'm'
    row_labels = ('x', 'y')
    params = (Param('offset', OFFSET, unit='m', doc='[o_x, o_y], numbers or formulas of t'),)
    doc = '`p_i - p_j = o(t)` (formation, eq. 9); a unicycle pair also needs a heading equality'
    rows_doc = '`x`, `y` equalities [m]'

    def __init__(self, name, vehicles, models, offset):
        super().__init__(name, vehicles, models)
        self.pos_i = state_indices(name, models[0], 'x', 'y')
        self.pos_j = state_indices(name, models[1], 'x', 'y')
        self.n_i, self.n_j = models[0].n_states, models[1].n_states
        self.offset_text = [str(o) for o in offset]
        self._offset = [time_function(o, f'{name}: offset') for o in offset]

    def evaluate(self, p_i, p_j=None, t=0.0):
        values, rows_i, rows_j, dts = [], [], [], []
        for k in range(2):
            fn, dfn = self._offset[k]
            values.append(p_i[self.pos_i[k]] - p_j[self.pos_j[k]] - fn(t))
            ji, jj = zeros(self.n_i), zeros(self.n_j)
            ji[self.pos_i[k]], jj[self.pos_j[k]] = 1.0, -1.0
            rows_i.append(ji)
            rows_j.append(jj)
            dts.append(-dfn(t))
        return Evaluation(values, rows_i, rows_j, dts)

    @classmethod
    def compile_batch(cls, members):
        c0 = members[0]
        E = len(members)
        (ix, iy), (jx, jy) = c0.pos_i, c0.pos_j
        jac_i, jac_j = np.zeros((E, 2, c0.n_i)), np.zeros((E, 2, c0.n_j))
        jac_i[:, 0, ix], jac_i[:, 1, iy] = 1.0, 1.0
        jac_j[:, 0, jx], jac_j[:, 1, jy] = -1.0, -1.0
        fns = [fn for c in members for fn in c._offset]      # (fn, dfn) per row, edge-major
        value, dt = np.zeros((E, 2)), np.zeros((E, 2))

        def kernel(X_i, X_j, t):
            off = np.array([[fn(t), dfn(t)] for fn, dfn in fns]).reshape(E, 2, 2)
            value[:, 0] = X_i[:, ix] - X_j[:, jx] - off[:, 0, 0]
            value[:, 1] = X_i[:, iy] - X_j[:, jy] - off[:, 1, 0]
            dt[:] = -off[:, :, 1]
            return Batch(value, jac_i, jac_j, dt)
        return kernel

    def offset_at(self, t):
        """``(o_x(t), o_y(t))`` [m]."""
        return tuple(fn(t) for fn, _ in self._offset)

    def describe(self):
        return {**super().describe(), 'offset': self.offset_text}
