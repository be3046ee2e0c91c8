"""A control-affine model written down as formulas: ``p' = f0(p) + F(p) u``.

The drift and the input vector fields are strings in the state names (parsed safely by
:mod:`coord_ros.core.expressions`) compiled into fast numeric functions. Its codistribution is
the numerical annihilator of ``F`` (:mod:`coord_ros.core.codistribution`).
"""
import functools

import numpy as np

from coord_ros.core.declarations import FORMULA_LIST, FORMULA_ROWS, NAMES, Param, STRING
from coord_ros.core.errors import ExpressionError, ModelError
from coord_ros.core.expressions import compile_vector, parse
from coord_ros.core.models.base import VehicleModel

_RESERVED = {'t', 'pi', 'e'}


@functools.lru_cache(maxsize=256)
def _compile(drift, fields, states):
    """``(f0, F)`` functions of the states, once per distinct set of formulas (a fleet of
    vehicles with one generic model compiles it once)."""
    return (compile_vector([parse(d, states) for d in drift], states),
            compile_vector([parse(v, states) for v in fields], states))


class GenericModel(VehicleModel):
    """A model given by formulas.

    Args:
        states: state names, e.g. ``['x', 'y', 'theta']``.
        inputs: input names, e.g. ``['v', 'omega']``.
        fields: the input matrix ``F`` as ``n`` rows of ``l`` formulas.
        drift: ``n`` formulas for ``f0`` (default: zeros).
        heading: the name of its heading state, if it has one: how its inputs carry planar
            motion (:mod:`coord_ros.core.models.planar`) is then looked for along it;
            default: found from the fields.
    """

    kind = 'generic'
    params = (Param('states', NAMES, doc='state names'), Param('inputs', NAMES, doc='input names'),
              Param('fields', FORMULA_ROWS, doc='F: one row per state, one formula per input'),
              Param('drift', FORMULA_LIST, default=None, default_text='zeros',
                    doc='f0: one formula per state'),
              Param('heading', STRING, default=None, default_text='found',
                    doc='the state its motion runs along, if it has one (else found from '
                        'the fields)'))
    doc = "`p' = f0(p) + F(p) u` written as formulas of its states (below)"

    def __init__(self, states, inputs, fields, drift=None, heading=None):
        states = tuple(str(s) for s in states)
        inputs = tuple(str(u) for u in inputs)
        if not states:
            raise ModelError('generic: states must name at least one state')
        if not inputs:
            raise ModelError('generic: inputs must name at least one input')
        for name in states + inputs:
            if not name.isidentifier() or name in _RESERVED:
                raise ModelError(f'generic: {name!r} is not usable as a state or input name')
        if len(set(states)) != len(states) or len(set(inputs)) != len(inputs):
            raise ModelError('generic: state and input names must be unique')
        n, m = len(states), len(inputs)
        drift = ['0'] * n if drift is None else list(drift)
        if len(drift) != n:
            raise ModelError(f'generic: drift needs {n} entries (one per state), got {len(drift)}')
        if len(fields) != n or any(len(row) != m for row in fields):
            raise ModelError(f'generic: fields must be {n} rows (states) of {m} entries (inputs)')
        if heading is not None and heading not in states:
            raise ModelError(f'generic: heading {heading!r} is not one of its states '
                             f'({", ".join(states)})')
        self._heading = heading
        self.state_names = states
        self.input_names = inputs
        self._text = {'drift': [str(d) for d in drift],
                      'fields': [[str(v) for v in row] for row in fields]}
        try:
            self._f0, self._F = _compile(tuple(self._text['drift']),
                                         tuple(v for row in self._text['fields'] for v in row),
                                         states)
        except ExpressionError as exc:
            raise ModelError(f'generic: {exc}') from None
        self._shape = (n, m)
        rank = np.linalg.matrix_rank(self.input_matrix(np.full(n, 0.1234)))
        if rank < m:
            raise ModelError(f'generic: the input vector fields are linearly dependent '
                             f'(rank {rank} < {m} inputs) at a test state')

    def heading_state(self):
        return self._heading

    def drift(self, p):
        return np.array(self._f0(*p), dtype=float)

    def input_matrix(self, p):
        return np.array(self._F(*p), dtype=float).reshape(self._shape)

    def describe(self):
        out = {'model': self.kind, 'states': list(self.state_names),
               'inputs': list(self.input_names), **self._text}
        if self._heading is not None:
            out['heading'] = self._heading
        return out
