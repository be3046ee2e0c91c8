"""Heading constraints between two vehicles (paper eqs. (22)-(23), ERRATA item 1)."""
from coord_ros.core.angles import wrap
from coord_ros.core.constraints.base import (
    check_bounds, Constraint, EQUALITY, Evaluation, INEQUALITY, state_indices, zeros)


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


class Heading(_HeadingPair):
    """Heading offset ``Phi2 = wrap(th_i - th_j - delta) = 0`` [rad].

    Codistribution ``dth_i - dth_j`` (ERRATA item 1; the paper prints ``th_i dth_i - ...``).
    """

    kind = EQUALITY
    type_name = 'heading'
    units = 'rad'

    def __init__(self, name, vehicles, models, offset=0.0):
        super().__init__(name, vehicles, models)
        self.offset = float(offset)

    def evaluate(self, p_i, p_j=None, t=0.0):
        ji, jj = self.rows(1.0)
        return Evaluation([wrap(p_i[self.th_i] - p_j[self.th_j] - self.offset)], [ji], [jj],
                          [0.0])

    def describe(self):
        return {**super().describe(), 'offset': self.offset}


class HeadingBand(_HeadingPair):
    """Heading band ``delta- <= wrap(th_i - th_j) <= delta+`` as two rows [rad] (eq. (23)).

    Codistribution ``+-(dth_i - dth_j)`` (ERRATA item 1).
    """

    kind = INEQUALITY
    type_name = 'heading_band'
    units = 'rad'
    row_labels = ('lower', 'upper')

    def __init__(self, name, vehicles, models, lower, upper):
        super().__init__(name, vehicles, models)
        self.lower, self.upper = check_bounds(name, lower, upper, 'heading')

    def evaluate(self, p_i, p_j=None, t=0.0):
        diff = wrap(p_i[self.th_i] - p_j[self.th_j])
        ui, uj = self.rows(1.0)
        li, lj = self.rows(-1.0)
        return Evaluation([self.lower - diff, diff - self.upper], [li, ui], [lj, uj],
                          [0.0, 0.0])

    def describe(self):
        return {**super().describe(), 'lower': self.lower, 'upper': self.upper}
