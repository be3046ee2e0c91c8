"""Coordination constraints on an edge ``(i, j)`` or on one vehicle.

Every constraint is a stack of scalar rows. An *equality* row is ``Phi = 0`` (paper eq. (9)),
an *inequality* row is ``g <= 0`` (paper Sec. III-B.2); a two-sided band is two rows. For each
row a constraint gives its value, its Jacobian in both vehicles' states and its explicit time
derivative, so that along a motion

    d/dt value = J_i p_i' + J_j p_j' + dt            (paper eqs. (10), (13)).

``Omega_E`` / ``Omega_I`` are the stacked Jacobians and ``T_E = -dt`` (paper eq. (12)).

Velocity-level rows (``order = 1``, e.g. a reference speed ``cos th dx + sin th dy = v_r(t)``)
are affine codistributions with no state function behind them: their "value" is 0 and the
row reads ``J p' + dt = 0`` with ``dt = -v_r(t)``.

Two evaluations of the same formulas, tested against each other on every family
(``test/test_layout.py``):

* ``evaluate`` (one edge, plain Python floats: the single follower's hot path);
* ``compile_batch(members)`` (every edge of a family at once, numpy over arrays of edges: the
  compiled row layout of :mod:`coord_ros.core.layout`). The base class falls back to a loop
  over ``evaluate``; families override it with array formulas.

``compute_*`` return numpy arrays for users and tests.
"""
from abc import ABC, abstractmethod
import sys
from typing import NamedTuple

import numpy as np

from coord_ros.core.declarations import Param  # noqa: F401  (re-exported for families)
from coord_ros.core.errors import ConstraintError, ModelError
from coord_ros.core.pair_family import Picked


class Copies(Picked):
    """The constraints ``source[order[k]]``, renamed copies of a few representatives (a pair
    family's members, :mod:`coord_ros.core.pair_family`): ``reps``, and ``index`` with
    member ``k`` a copy of ``reps[index[k]]``. A family's parameters are read once per
    representative (:func:`member_values`), and a member is taken from ``source`` only when
    it is indexed or iterated (a task's lazy constraints make it then)."""

    def __init__(self, source, order, reps, index):
        super().__init__(source, order)
        self.reps, self.index = tuple(reps), np.asarray(index, dtype=np.int64)


def member_values(members, read):
    """``read(c)`` of every constraint of ``members`` as an array (first axis the members):
    once per representative of :class:`Copies`, else once per member."""
    if isinstance(members, Copies):
        return np.array([read(c) for c in members.reps], dtype=float)[members.index]
    return np.array([read(c) for c in members], dtype=float)


#: Largest bound or parameter magnitude a constraint accepts (squares must stay finite).
MAX_MAGNITUDE = 1e9

EQUALITY = 'equality'
INEQUALITY = 'inequality'


class Evaluation(NamedTuple):
    """One evaluation of a constraint's rows at ``(p_i, p_j, t)``.

    Attributes:
        value: row values, length ``r`` (``Phi`` or ``g``) [the constraint's units].
        jac_i: ``r`` rows of ``n_i`` partial derivatives in vehicle i's state.
        jac_j: ``r`` rows of ``n_j`` partial derivatives in vehicle j's state (``None`` for a
            single-vehicle constraint).
        dt: explicit time derivatives ``d value / dt`` at fixed states, length ``r``.
    """

    value: list
    jac_i: list
    jac_j: list
    dt: list


class Batch(NamedTuple):
    """One evaluation of ``E`` edges of a family at once (arrays; see :class:`Evaluation`).

    Attributes:
        value: shape ``(E, r)``; jac_i: ``(E, r, n_i)``; jac_j: ``(E, r, n_j)`` or ``None``;
        dt: ``(E, r)``.
    """

    value: np.ndarray
    jac_i: np.ndarray
    jac_j: object
    dt: np.ndarray


class Constraint(ABC):
    """Base of all constraints.

    Attributes:
        name: unique name in a scenario, e.g. ``'band_leader_f1'``.
        vehicles: the ids it couples: ``(i, j)`` or ``(i,)``.
        kind: ``'equality'`` or ``'inequality'``.
        order: 0 for state (holonomic) constraints, 1 for velocity-level ones.
        row_labels: suffix of each row (``('lower', 'upper')``); ``('',)`` for one row.
        units: unit of the row values, for reports.
    """

    # the attributes every constraint sets in slots; '__dict__' keeps any other attribute a
    # subclass sets working (its dict is made on first use), so a family made of hundreds of
    # thousands of pairs (``between: all``) costs no dict per pair where its class has slots
    __slots__ = ('name', 'vehicles', 'models', 'family', '_key', '__dict__')

    kind = EQUALITY
    order = 0
    #: rows far-apart pairs cannot bind, left out of the motion QP by neighbour pruning
    #: (:mod:`coord_ros.core.pruning`); such a class gives ``bind_radius(closing_speed,
    #: options)`` and ``bind_radii(members, closing_speeds, options)`` (a family's at once)
    #: and a kernel that takes ``sel``
    prunable = False
    type_name = 'constraint'
    units = ''
    row_labels = ('',)
    #: declared parameters (:class:`~coord_ros.core.declarations.Param`), in scenario order
    params = ()
    #: the roles of its vehicles, in order (``between: [i, j]``, ``target``/``observer``...)
    roles = ('i', 'j')
    #: the meaning and the rows, one line each (the documentation's table)
    doc = ''
    rows_doc = ''

    def __init__(self, name, vehicles, models):
        if len(vehicles) != len(models) or len(vehicles) not in (1, 2):
            raise ConstraintError(f'{name}: a constraint couples one or two vehicles')
        if len(vehicles) == 2 and vehicles[0] == vehicles[1]:
            raise ConstraintError(f'{name}: a constraint needs two different vehicles, '
                                  f'got {vehicles[0]!r} twice')
        self.name = str(name)
        # interned: the ids of a family of half a million pairs are the same few strings
        self.vehicles = tuple(sys.intern(str(v)) for v in vehicles)
        self.models = _shared(tuple(models))
        #: the scenario line a pairwise family (``between: all``) was made from, or None
        self.family = None

    def renamed(self, name, vehicles):
        """This constraint on other vehicles of the same models, as ``name``: what a pair
        family makes of its first pair of each pair of models (no attribute but the name and
        the vehicles depends on the vehicles themselves)."""
        return self.renamer()(name, vehicles)

    def renamer(self, family=None):
        """A function ``(name, vehicles) -> constraint`` making :meth:`renamed` copies of this
        one, each of ``family``: its attributes are read once and stored by code made for its
        slots (as ``dataclasses`` makes its ``__init__``), 0.4 us a copy instead of 2 for a
        loop of ``setattr``, for a family of half a million."""
        cls = type(self)
        state = [(slot, getattr(self, slot)) for slot in _slots(cls)
                 if slot not in ('name', 'vehicles', 'family') and hasattr(self, slot)]
        extra = dict(self.__dict__)
        args = ''.join(f', _v{k}=_v{k}' for k in range(len(state)))
        body = ''.join(f'    out.{slot} = _v{k}\n' for k, (slot, _) in enumerate(state))
        source = (f'def make(name, vehicles, _new=_new, _cls=_cls, _extra=_extra, '
                  f'_family=_family{args}):\n'
                  '    if len(vehicles) == 2 and vehicles[0] == vehicles[1]:\n'
                  '        _twice(name, vehicles)\n'
                  '    out = _new(_cls)\n' + body +
                  '    if _extra:\n'
                  '        out.__dict__.update(_extra)\n'
                  '    out.name = str(name)\n'
                  '    out.vehicles = tuple(vehicles)\n'
                  '    out.family = _family\n'
                  '    return out\n')
        scope = {'_new': cls.__new__, '_cls': cls, '_extra': extra, '_twice': _twice,
                 '_family': family,
                 **{f'_v{k}': value for k, (_, value) in enumerate(state)}}
        exec(source, scope)
        return scope['make']

    @classmethod
    def of(cls, *vehicles, name=None, **params):
        """This constraint on task :class:`~coord_ros.core.task.Vehicle` objects, their models
        taken from them: ``Separation.of(a, b, distance=0.5)`` is ``Separation('separation_a_b',
        ('a', 'b'), (a.model, b.model), distance=0.5)``."""
        ids = tuple(v.id for v in vehicles)
        name = name if name is not None else '_'.join((cls.type_name,) + ids)
        return cls(name, ids, tuple(v.model for v in vehicles), **params)

    @property
    def n_rows(self):
        return len(self.row_labels)

    @property
    def row_names(self):
        """Full row names: ``name`` or ``name.label``."""
        if self.row_labels == ('',):
            return (self.name,)
        return tuple(self.name if not lab else f'{self.name}.{lab}' for lab in self.row_labels)

    @abstractmethod
    def evaluate(self, p_i, p_j=None, t=0.0):
        """Values, Jacobians and time derivatives of all rows, as an :class:`Evaluation`."""

    def batch_key(self):
        """Constraints with equal keys are evaluated together by one :meth:`compile_batch`
        kernel: the class, the vehicles' state layouts and the row labels by default (kept
        once asked: a pair family's half a million members share it)."""
        try:
            return self._key
        except AttributeError:
            self._key = (type(self), tuple(m.state_names for m in self.models),
                         self.row_labels, self.kind)
            return self._key

    @classmethod
    def compile_batch(cls, members):
        """A kernel ``(X_i, X_j, t) -> Batch`` for the constraints ``members`` (equal
        :meth:`batch_key`), with ``X_i`` of shape ``(E, n_i)`` (``X_j`` ``None`` if unary).
        A :attr:`prunable` family's kernel also takes ``sel``: the members (indices) that
        the rows of ``X_i``, ``X_j`` are, a subset.

        This default loops over :meth:`evaluate`; families override it with array formulas.
        """
        members = tuple(members)

        def kernel(X_i, X_j, t, sel=None):
            chosen = members if sel is None else [members[k] for k in sel]
            evs = [c.evaluate(X_i[e], None if X_j is None else X_j[e], t)
                   for e, c in enumerate(chosen)]
            jac_j = (None if X_j is None
                     else np.array([ev.jac_j for ev in evs], dtype=float))
            return Batch(np.array([ev.value for ev in evs], dtype=float),
                         np.array([ev.jac_i for ev in evs], dtype=float), jac_j,
                         np.array([ev.dt for ev in evs], dtype=float))
        return kernel

    def report(self, values):
        """Extra ``summary.json`` fields from this constraint's recorded row values
        ``(K, r)`` (e.g. a separation's smallest distance); none by default."""
        return {}

    def singularity(self, p_i, p_j=None, t=0.0):
        """A sentence naming the singularity hit at this state, or ``None``."""
        return None

    def describe(self):
        """Parameters as a plain dict (what a scenario file would say)."""
        return {'type': self.type_name, 'name': self.name, 'vehicles': list(self.vehicles)}

    # numpy views, for users and tests -------------------------------------------------------
    def compute_value(self, p_i, p_j=None, t=0.0):
        """Row values as an array of shape ``(r,)``."""
        return np.array(self.evaluate(p_i, p_j, t).value, dtype=float)

    def compute_jacobian(self, p_i, p_j=None, t=0.0):
        """``(J_i, J_j)`` of shapes ``(r, n_i)``, ``(r, n_j)`` (``J_j`` is None if unary)."""
        ev = self.evaluate(p_i, p_j, t)
        jac_j = None if ev.jac_j is None else np.array(ev.jac_j, dtype=float)
        return np.array(ev.jac_i, dtype=float), jac_j

    def compute_time_derivative(self, p_i, p_j=None, t=0.0):
        """Explicit ``d value / dt`` of shape ``(r,)``."""
        return np.array(self.evaluate(p_i, p_j, t).dt, dtype=float)

    def rate(self, p_i, pdot_i, p_j=None, pdot_j=None, t=0.0):
        """``d value / dt`` along the motion ``(pdot_i, pdot_j)`` (paper eqs. (10), (13))."""
        ev = self.evaluate(p_i, p_j, t)
        out = np.array(ev.jac_i, dtype=float) @ np.asarray(pdot_i, dtype=float)
        if ev.jac_j is not None:
            out = out + np.array(ev.jac_j, dtype=float) @ np.asarray(pdot_j, dtype=float)
        return out + np.array(ev.dt, dtype=float)

    def __repr__(self):
        return f'{type(self).__name__}({self.name!r}, {self.vehicles})'


_SHARED = {}


def _twice(name, vehicles):
    raise ConstraintError(f'{name}: a constraint needs two different vehicles, '
                          f'got {vehicles[0]!r} twice')


_SLOTS = {}


def _slots(cls):
    """Every slot of ``cls`` and its bases but ``__dict__`` (what :meth:`Constraint.renamed`
    copies)."""
    try:
        return _SLOTS[cls]
    except KeyError:
        names = [n for k in cls.__mro__ for n in getattr(k, '__slots__', ())
                 if n not in ('__dict__', '__weakref__')]
        return _SLOTS.setdefault(cls, tuple(dict.fromkeys(names)))


def _shared(value):
    """One tuple object for equal small tuples (state indices, model pairs) across the pairs of
    a large family, instead of one per pair."""
    return _SHARED.setdefault(value, value)


def state_indices(name, model, *states):
    """Indices of named states in a model, or a :class:`ConstraintError` naming the need."""
    try:
        return _shared(tuple(model.index(s) for s in states))
    except ModelError as exc:
        raise ConstraintError(f'{name}: needs states {", ".join(states)}: {exc}') from None


def check_bounds(name, lower, upper, what):
    """Validate an interval ``lower < upper`` of finite numbers."""
    try:
        lower, upper = float(lower), float(upper)
    except (TypeError, ValueError):
        raise ConstraintError(f'{name}: {what} bounds must be numbers') from None
    if not (np.isfinite(lower) and np.isfinite(upper)):
        raise ConstraintError(f'{name}: {what} bounds must be finite')
    if max(abs(lower), abs(upper)) > MAX_MAGNITUDE:
        raise ConstraintError(f'{name}: {what} bounds beyond {MAX_MAGNITUDE:g} are not supported')
    if not lower < upper:
        raise ConstraintError(f'{name}: {what} lower bound {lower} must be below the upper '
                              f'bound {upper}')
    return lower, upper


def zeros(n):
    return [0.0] * n


def batch_buffers(E, r, n_i, n_j):
    """Zeroed Jacobian buffers ``(E, r, n_i)``, ``(E, r, n_j)`` for a kernel to fill."""
    return np.zeros((E, r, n_i)), (None if n_j is None else np.zeros((E, r, n_j)))
