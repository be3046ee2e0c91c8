"""User-written constraints: a formula in both vehicles' states and ``t``, symbolic Jacobian.

States are named with the suffix ``_i`` (first vehicle) and ``_j`` (second), e.g.
``(x_i - x_j)**2 + (y_i - y_j)**2 - 4``. An equality reads ``expr = 0``, an inequality
``expr <= 0``. Jacobians and ``d/dt`` come from sympy and are compiled once.
"""
import sympy

from coord_ros.core.constraints.base import Constraint, EQUALITY, Evaluation, INEQUALITY
from coord_ros.core.errors import ConstraintError, ExpressionError
from coord_ros.core.expressions import compile_vector, parse


class ExpressionConstraint(Constraint):
    """One row ``expr(p_i, p_j, t) = 0`` or ``<= 0`` [user units]."""

    type_name = 'expression'

    def __init__(self, name, vehicles, models, expr, kind=INEQUALITY):
        super().__init__(name, vehicles, models)
        if kind not in (EQUALITY, INEQUALITY):
            raise ConstraintError(f"{name}: kind must be 'equality' or 'inequality', got {kind!r}")
        self.kind = kind
        self.expr_text = str(expr)
        suffixes = ('_i', '_j')[:len(vehicles)]
        names = [[s + suf for s in m.state_names] for m, suf in zip(models, suffixes)]
        symbols = [n for group in names for n in group] + ['t']
        try:
            expr = parse(expr, symbols)
        except ExpressionError as exc:
            raise ConstraintError(f'{name}: {exc}') from None
        syms = [sympy.Symbol(n, real=True) for n in symbols]
        grads = [sympy.diff(expr, s) for s in syms]
        self._fn = compile_vector([expr] + grads, symbols)
        self._sizes = [len(g) for g in names]

    def evaluate(self, p_i, p_j=None, t=0.0):
        args = list(p_i) + ([] if p_j is None else list(p_j)) + [t]
        out = self._fn(*args)
        value, grads = float(out[0]), [float(g) for g in out[1:]]
        n_i = self._sizes[0]
        jac_j = [grads[n_i:n_i + self._sizes[1]]] if len(self._sizes) == 2 else None
        return Evaluation([value], [grads[:n_i]], jac_j, [grads[-1]])

    def describe(self):
        return {**super().describe(), 'expr': self.expr_text, 'kind': self.kind}
