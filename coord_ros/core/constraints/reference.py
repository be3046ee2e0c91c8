"""Time-varying reference inputs of one vehicle as velocity-level equalities.

The paper's leader (Sec. VI-E): ``cos th dx + sin th dy = v_r(t)``, ``dth = u_r(t)``. In
general, with ``W`` the model's input map (``W F = I``), input ``k`` follows ``r_k(t)`` through
the affine codistribution row ``W_k p' = r_k(t) + W_k f0`` (``W_k f0 = 0`` for drift-free
models); i.e. ``J = W_k`` and ``dt = -(r_k(t) + W_k f0)``.
"""
from coord_ros.core.constraints.base import Constraint, EQUALITY, Evaluation
from coord_ros.core.declarations import INPUTS, Param
from coord_ros.core.errors import ConstraintError
from coord_ros.core.expressions import time_function


class InputReference(Constraint):
    """Inputs of one vehicle tied to formulas of ``t`` [input units]."""

    kind = EQUALITY
    order = 1
    type_name = 'reference'
    params = (Param('inputs', INPUTS, doc='input name -> formula of t'),)
    roles = ('vehicle',)
    doc = ("inputs tied to formulas of t (the paper's leader, Sec. VI-E); as a vehicle's "
           '`reference`')
    rows_doc = 'one equality per input [input units]'
    units = 'input units'

    def __init__(self, name, vehicles, models, inputs):
        super().__init__(name, vehicles, models)
        model = models[0]
        if not inputs:
            raise ConstraintError(f'{name}: a reference names at least one input')
        unknown = [k for k in inputs if k not in model.input_names]
        if unknown:
            raise ConstraintError(f'{name}: {vehicles[0]} ({model.kind}) has no input '
                                  f'{unknown[0]!r} (its inputs: {", ".join(model.input_names)})')
        self.inputs = {str(k): str(v) for k, v in inputs.items()}
        self.model = model
        self._index = [model.input_names.index(k) for k in inputs]
        self._fn = [time_function(v, f'{name}: {k}')[0] for k, v in inputs.items()]
        self.row_labels = tuple(inputs)
        self._drift_free = getattr(model, 'drift_free', False)

    def evaluate(self, p_i, p_j=None, t=0.0):
        W = self.model.input_map(p_i)
        rows = W[self._index].tolist()
        if self._drift_free:
            dts = [-fn(t) for fn in self._fn]
        else:
            w0 = (W @ self.model.drift(p_i)).tolist()
            dts = [-(fn(t) + w0[k]) for k, fn in zip(self._index, self._fn)]
        return Evaluation([0.0] * len(rows), rows, None, dts)

    def reference(self, t):
        """The reference inputs at ``t``, in row order."""
        return [fn(t) for fn in self._fn]

    def describe(self):
        return {**super().describe(), 'inputs': dict(self.inputs)}
