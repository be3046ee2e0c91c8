"""The row rule: what one constraint row imposes on a motion, for every consumer of rows (the
centralized motion QP, the distributed filter, a tree's follower and its generated step, the
feasibility systems), and the one assembly of a QP's rows from it.

With ``d/dt g_k = J p' + dt_k`` (the row's rate, :mod:`coord_ros.core.layout`) and ``rate_k``
the part of it that does not depend on the deciding inputs (``dt_k``, the known vehicles'
``J p'``, the deciding vehicles' ``J f0``):

* an inequality row in mode ``'barrier'`` (every row, a control barrier function):
  ``J F u <= -(rate_k + alpha (g_k + margin))``, the row's *allowance*;
* in mode ``'nagumo'`` (the paper, Theorems 1-3 on the active set ``chi(P)``): the same with
  ``alpha = 0``, on the rows with ``g_k >= -active_tol`` only (:func:`nagumo_active`);
* an equality row: ``J F u = -(rate_k + k Phi_k)`` (drift correction, gain ``drift_gain``);
* a pair row kept by the *reciprocal split* (the distributed filter; a tree's pairs off its
  edges): each side imposes ``share`` of the allowance on its own motion, ``share =
  SPLIT_SHARE``, that is ``share alpha`` and ``share dt_k`` in place of ``alpha`` and
  ``dt_k``; the halves add up to the row (Wang, Ames and Egerstedt 2017).

:func:`assemble` turns a fill of rows (their input rows, values, rates, gains and margins, the
shares already in the gains and rates) into ``(A, b, G, h)``; the generated follower step
writes the same formulas out as text through :class:`Source`.
"""
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from coord_ros.core.deadlock import DeadlockOptions

BARRIER = 'barrier'
NAGUMO = 'nagumo'
#: each side's share of a pair row's allowance in the reciprocal split: both halves kept,
#: the row holds
SPLIT_SHARE = 0.5


@dataclass(frozen=True)
class MotionOptions:
    """Settings of the motion QP.

    Attributes:
        mode: ``'barrier'`` (``dg/dt <= -alpha (g + margin)`` on every row) or ``'nagumo'``
            (the paper: ``dg/dt <= 0`` on rows with ``g >= -active_tol``).
        alpha: barrier gain [1/s].
        margin: barrier back-off: rows are driven to ``g <= -margin`` [row units], which absorbs
            the sampling error of a zero-order hold.
        active_tol: Nagumo mode's active-set width [row units].
        drift_gain: ``k`` in ``dPhi/dt = -k Phi`` [1/s].
        slack_weight: weight of the squared slack in the relaxed QP.
        regularization: ``eps``, keeps the Hessian positive definite.
        sample_time: the period [s] over which inputs are held; ``> 0`` imposes the state
            equality rows on the end of the held step (module docstring); 0: continuous time.
        sample_iterations: Newton steps of that correction (each one QP solve).
        solver: QP solver name (the registry of :mod:`coord_ros.core.qp.solvers`).
        solver_settings: forwarded to the solver.
        deadlock: :class:`~coord_ros.core.deadlock.DeadlockOptions` (detection and
            resolution of a crowd's deadlock, centralized steps).
        prune: leave out of the QP the rows of far-apart pairs of a prunable family
            (separation), which cannot bind it (:mod:`coord_ros.core.pruning`); the motion
            is the same.
        prune_refresh: seconds between looks at which pairs are in reach (0: every step);
            a longer interval widens the reach radius by the pair's closing speed times it.
        decompose: solve the QP as its independent blocks (the vehicles coupled by its
            rows, :mod:`coord_ros.core.decomposition`); the motion is the same.
        distributed: an undirected task of inequalities only is run by the distributed
            filter instead (:mod:`coord_ros.core.distributed`: each vehicle its own QP with
            half of each pair row's allowance).
    """

    mode: str = BARRIER
    alpha: float = 5.0
    margin: float = 1e-3
    active_tol: float = 1e-3
    drift_gain: float = 5.0
    slack_weight: float = 1e4
    regularization: float = 1e-6
    sample_time: float = 0.0
    sample_iterations: int = 2
    solver: str = 'auto'
    solver_settings: dict = field(default_factory=dict)
    deadlock: DeadlockOptions = DeadlockOptions()
    prune: bool = True
    prune_refresh: float = 0.0
    decompose: bool = True
    distributed: bool = False

    def __post_init__(self):
        if not (isinstance(self.sample_iterations, int) and self.sample_iterations >= 1):
            raise ValueError(f'sample_iterations must be a whole number >= 1, '
                             f'got {self.sample_iterations!r}')
        if self.mode not in (BARRIER, NAGUMO):
            raise ValueError(f"mode must be '{BARRIER}' or '{NAGUMO}', got {self.mode!r}")
        for name in ('alpha', 'margin', 'active_tol', 'drift_gain', 'slack_weight',
                     'regularization', 'sample_time', 'prune_refresh'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')

    @property
    def nagumo(self):
        """Whether inequality rows hold by Nagumo's condition on the active set (else every
        row is a barrier)."""
        return self.mode == NAGUMO


def allowance(gain, values, margin, rate):
    """``-(rate + gain (values + margin))``: the most a row's motion part ``J F u`` may be
    (inequality) or must be (equality) [row units / s]; arrays of equal shape, numbers, or
    :class:`Source` text."""
    return -rate - gain * (values + margin)


def nagumo_active(values, active_tol):
    """The rows Nagumo's condition applies to: ``g >= -active_tol`` (a boolean mask, or the
    test as :class:`Source` text)."""
    if isinstance(values, Source):
        return values >= -active_tol
    return np.asarray(values) >= -active_tol


class Rows(NamedTuple):
    """A QP's constraint rows in the deciding inputs (:func:`assemble`).

    Attributes:
        A, b: the equality rows ``A u = b``.
        G, h: the imposed inequality rows ``G u <= h``; ``values``: their ``g``.
        keep: ``None`` when every inequality row given is imposed, else the boolean mask of
            the imposed ones among them (Nagumo's active set).
    """

    A: object
    b: np.ndarray
    G: object
    h: np.ndarray
    values: np.ndarray
    keep: object


def assemble(A, G, values, rate, gain, margin, n_eq, mode, active_tol, order=None):
    """The rows of one motion QP by the row rule (module docstring).

    Args:
        A, G: the equality and inequality rows in the inputs (``J F``; dense, sparse, or
            ``(R, m)`` per-vehicle rows), ``G`` in the order of ``order``.
        values, rate, gain, margin: per row (``g``, ``rate``, the gain with the row's share,
            the margin); the first ``n_eq`` rows are equalities.
        mode, active_tol: the row rule's mode and Nagumo's active-set width.
        order: the rows of ``G`` among all (default: rows ``n_eq, n_eq + 1, ...``).

    Returns:
        :class:`Rows`; ``b`` and ``h`` are new arrays (the caller may change them).
    """
    # the allowance of the rows returned alone: with pruning ``order`` is the few rows in
    # reach of the half a million a pair family holds (the others keep stale values)
    def rows(x, sel):                  # a per-row array's rows ``sel``; a number as it is
        return x[sel] if np.ndim(x) else x
    eq = slice(0, n_eq)
    ineq = slice(n_eq, None) if order is None else order
    b = allowance(rows(gain, eq), values[eq], rows(margin, eq), rows(rate, eq))
    g = values[ineq]
    h = allowance(rows(gain, ineq), g, rows(margin, ineq), rows(rate, ineq))
    keep = None
    if mode != BARRIER:
        mask = nagumo_active(g, active_tol)
        if not np.all(mask):
            keep = mask
            G, h, g = G[mask], h[mask], g[mask]
    return Rows(A, b, G, h, np.array(g), keep)


class Source(str):
    """Python source text of a number, for writing the row rule out as straight-line code
    (:mod:`coord_ros.core.follower_codegen`): arithmetic on it, or between it and numbers,
    gives the text of that arithmetic, so :func:`allowance` and :func:`nagumo_active` written
    once produce both the bulk numbers and the generated step's formulas."""

    #: numpy numbers defer to the reflected operators below
    __array_ufunc__ = None

    @staticmethod
    def _text(x):
        """An operand's text, parenthesised (a Source may be any expression)."""
        return f'({x})' if isinstance(x, Source) else repr(float(x))

    def _op(self, op, other, swap=False):
        a, b = self._text(self), self._text(other)
        return Source(f'({b} {op} {a})' if swap else f'({a} {op} {b})')

    def __add__(self, other):
        return self._op('+', other)

    def __radd__(self, other):
        return self._op('+', other, True)

    def __sub__(self, other):
        return self._op('-', other)

    def __rsub__(self, other):
        return self._op('-', other, True)

    def __mul__(self, other):
        return self._op('*', other)

    def __rmul__(self, other):
        return self._op('*', other, True)

    def __neg__(self):
        return Source(f'(-({self}))')

    def __ge__(self, other):
        return self._op('>=', other)

    __hash__ = str.__hash__
