"""What models and constraint families say about themselves: their parameters and roles.

A model class or constraint family declares its parameters as :class:`Param` (name, kind,
unit, bounds, default, doc) and, for a constraint, the roles of its vehicles (``('i', 'j')``,
``('target', 'observer')``, ``('vehicle',)``). The scenario loader validates a file against
these declarations (unknown keys with "did you mean", types, bounds, missing keys), the
vehicle node declares its model parameters from them, and the tables of
``docs/scenarios.md`` are generated from them (:func:`constraint_table`, :func:`model_table`;
``test/test_docs.py`` checks that the document holds the generated tables).

Adding a constraint family is one module (a :class:`~coord_ros.core.constraints.Constraint`
subclass with ``type_name``, ``params``, ``roles``, ``doc``, ``rows_doc`` and its ``evaluate``)
plus one line in the registry of :mod:`coord_ros.core.constraints`; a model likewise in
:mod:`coord_ros.core.models`.
"""
from dataclasses import dataclass

#: Marks a parameter without a default (it must be given).
REQUIRED = type('Required', (), {'__repr__': lambda self: 'REQUIRED'})()

NUMBER = 'number'            # a finite number
FORMULA = 'formula'          # a formula (string) or a number
OFFSET = 'offset'            # two formulas of t: [o_x, o_y]
INPUTS = 'inputs'            # a mapping input name -> formula of t
STRING = 'string'            # a non-empty string
NAMES = 'names'              # a list of names
FORMULA_LIST = 'formula_list'    # a list of formulas
FORMULA_ROWS = 'formula_rows'    # a list of rows of formulas


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    Attributes:
        name: the key in a scenario file (and the node parameter's name).
        kind: one of ``number, formula, offset, inputs, string, names, formula_list,
            formula_rows``.
        unit: its unit, e.g. ``'m'`` (empty if none).
        doc: one line for the documentation and the node parameter's description.
        default: its value when not given (``REQUIRED``: it must be given).
        low, high: bounds of a number (``None``: unbounded); ``open_low`` / ``open_high``
            exclude the bound itself.
        choices: the values a string may take (empty: any).
        default_text: how the documentation names the default (when not its value).
    """

    name: str
    kind: str = NUMBER
    unit: str = ''
    doc: str = ''
    default: object = REQUIRED
    low: object = None
    high: object = None
    open_low: bool = False
    open_high: bool = False
    choices: tuple = ()
    default_text: str = ''

    @property
    def required(self):
        return self.default is REQUIRED

    def bounds_text(self):
        """``'> 0'``, ``'in (0, pi)'``, ``''``..."""
        lo = None if self.low is None else ('(' if self.open_low else '[') + _num(self.low)
        hi = None if self.high is None else _num(self.high) + (')' if self.open_high else ']')
        if lo and hi:
            return f'in {lo}, {hi}'
        if lo:
            return ('> ' if self.open_low else '>= ') + _num(self.low)
        if hi:
            return ('< ' if self.open_high else '<= ') + _num(self.high)
        return ''

    def check_number(self, value):
        """A sentence saying why ``value`` is out of bounds, or ``None``."""
        if self.low is not None and (value < self.low or (self.open_low and value == self.low)):
            return f'must be {self.bounds_text()}, got {value}'
        if self.high is not None and (value > self.high or
                                      (self.open_high and value == self.high)):
            return f'must be {self.bounds_text()}, got {value}'
        return None

    def markdown(self):
        """``name`` [unit] bounds (default ...), for the documentation's tables."""
        text = f'`{self.name}`'
        if self.unit:
            text += f' [{self.unit}]'
        bounds = self.bounds_text()
        if bounds:
            text += f' {bounds}'
        if self.choices:
            text += ': ' + ' or '.join(f'`{c}`' for c in self.choices)
        if not self.required:
            text += f' (default {self.default_text or _num(self.default)})'
        return text


def _num(x):
    import math
    if isinstance(x, float) and abs(x - math.pi) < 1e-12:
        return 'pi'
    return f'{x:g}' if isinstance(x, (int, float)) else str(x)


def constraint_table(registry):
    """The constraint families of ``registry`` as a markdown table (docs/scenarios.md)."""
    lines = ['| type | vehicles | parameters | rows | meaning (paper) |', '|---|---|---|---|---|']
    for name, cls in registry.items():
        roles = ', '.join(f'`{r}`' for r in cls.roles)
        if getattr(cls, 'min_vehicles', len(cls.roles)) < len(cls.roles):
            roles += f' (or `{cls.roles[0]}` alone)'
        params = ', '.join(p.markdown() for p in cls.params) or '-'
        lines.append(f'| `{name}` | {roles} | {params} | {cls.rows_doc} | {cls.doc} |')
    return '\n'.join(lines)


def model_table(registry):
    """The models of ``registry`` as a markdown table (docs/scenarios.md)."""
    lines = ['| model | states | inputs | parameters | what |', '|---|---|---|---|---|']
    for name, cls in registry.items():
        states = ', '.join(cls.state_names) or 'given by `states`'
        inputs = ', '.join(cls.input_names) or 'given by `inputs`'
        params = ', '.join(p.markdown() for p in cls.params) or '-'
        lines.append(f'| `{name}` | {states} | {inputs} | {params} | {cls.doc} |')
    return '\n'.join(lines)
