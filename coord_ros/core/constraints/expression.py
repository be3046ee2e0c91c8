"""User-written constraints: a formula in both vehicles' states and ``t``, symbolic Jacobian.

States are named with the suffix ``_i`` (first vehicle) and ``_j`` (second), e.g.
``(x_i - x_j)**2 + (y_i - y_j)**2 - 4``. An equality reads ``expr = 0``, an inequality
``expr <= 0``. Jacobians and ``d/dt`` come from sympy and are compiled once per distinct
formula and state layout (1,225 pair constraints with one formula compile once), both for
floats (one edge) and for numpy arrays (every edge of the formula at once).
"""
import functools

import numpy as np

from coord_ros.core.constraints.base import (
    Batch, Constraint, EQUALITY, Evaluation, INEQUALITY)
from coord_ros.core.declarations import FORMULA, Param, STRING
from coord_ros.core.errors import ConstraintError, ExpressionError
from coord_ros.core.expressions import compile_vector, parse, sympy


@functools.lru_cache(maxsize=1024)
def _compile(text, symbols):
    """``(float function, numpy function)`` of ``[expr, d expr / d symbol...]``."""
    expr = parse(text, symbols)
    sp = sympy()
    syms = [sp.Symbol(n, real=True) for n in symbols]
    exprs = [expr] + [sp.diff(expr, s) for s in syms]
    return compile_vector(exprs, symbols), sp.lambdify(syms, tuple(exprs), modules='numpy')


@functools.lru_cache(maxsize=1024)
def _reads(text, symbols):
    """The symbols a formula reads (a set of names)."""
    return {str(s) for s in parse(text, symbols).free_symbols}


class ExpressionConstraint(Constraint):
    """One row ``expr(p_i, p_j, t) = 0`` or ``<= 0`` [user units]."""

    type_name = 'expression'
    params = (Param('expr', FORMULA, doc='a formula of the states and t'),
              Param('kind', STRING, default=INEQUALITY, choices=(INEQUALITY, EQUALITY)))
    min_vehicles = 1
    doc = ('a formula in `x_i, y_i, theta_i, ..., x_j, ..., t` (`i`, `j`: the order of '
           '`between`); `expr <= 0` or `= 0`; symbolic Jacobian')
    rows_doc = '1 [user units]'

    def __init__(self, name, vehicles, models, expr, kind=INEQUALITY):
        super().__init__(name, vehicles, models)
        if kind not in (EQUALITY, INEQUALITY):
            raise ConstraintError(f"{name}: kind must be 'equality' or 'inequality', got {kind!r}")
        self.kind = kind
        self.expr_text = str(expr)
        suffixes = ('_i', '_j')[:len(vehicles)]
        names = [[s + suf for s in m.state_names] for m, suf in zip(models, suffixes)]
        symbols = [n for group in names for n in group] + ['t']
        if not isinstance(expr, (str, int, float)) or isinstance(expr, bool):
            raise ConstraintError(f'{name}: expected a formula or a number, got {expr!r}')
        try:
            self._fn, self._vec = _compile(expr, tuple(symbols))
        except ExpressionError as exc:
            raise ConstraintError(f'{name}: {exc}') from None
        self._sizes = [len(g) for g in names]
        #: whether the formula reads the second vehicle's states (a pair's formula does)
        self.couples = len(vehicles) == 2 and bool(
            set(names[1]) & _reads(self.expr_text, tuple(symbols)))

    def evaluate(self, p_i, p_j=None, t=0.0):
        args = list(p_i) + ([] if p_j is None else list(p_j)) + [t]
        out = self._fn(*args)
        value, grads = float(out[0]), [float(g) for g in out[1:]]
        n_i = self._sizes[0]
        jac_j = [grads[n_i:n_i + self._sizes[1]]] if len(self._sizes) == 2 else None
        return Evaluation([value], [grads[:n_i]], jac_j, [grads[-1]])

    def batch_key(self):
        return super().batch_key() + (self.expr_text,)

    @classmethod
    def compile_batch(cls, members):
        c0 = members[0]
        vec, sizes = c0._vec, c0._sizes
        E, n_i = len(members), sizes[0]

        def kernel(X_i, X_j, t):
            cols = list(X_i.T) + ([] if X_j is None else list(X_j.T)) + [np.full(E, t)]
            out = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (E,))
                            for v in vec(*cols)], axis=1)
            jac_j = out[:, None, 1 + n_i:1 + n_i + sizes[1]] if len(sizes) == 2 else None
            return Batch(out[:, :1], out[:, None, 1:1 + n_i], jac_j, out[:, -1:])
        return kernel

    def describe(self):
        return {**super().describe(), 'expr': self.expr_text, 'kind': self.kind}
