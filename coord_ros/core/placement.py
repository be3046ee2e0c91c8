"""Placing an initial state on its equality rows.

An initial state written by hand is rarely exactly on its equalities (an equilateral triangle
written with ``0.866`` for ``sqrt(3)/2`` is off its distance rows by about 1e-4 m^2). Within
``PLACE_TOL`` of them, the state is moved onto the state equality rows ``Phi(P) = 0`` by
Gauss-Newton steps of least norm,

    P <- P - J(P)^+ Phi(P),

(``J^+`` the pseudo-inverse of the rows' Jacobian, filled by the compiled
:class:`~coord_ros.core.layout.RowLayout`, computed as the least-norm least-squares solution
by LSQR), the smallest move that puts a linearised row on
zero; a few steps reach ``INITIAL_TOL``. The caller reports each vehicle's move and refuses a
state farther off than ``PLACE_TOL`` (a typo, not a rounding).
"""
from typing import NamedTuple

import numpy as np
from scipy.sparse.linalg import lsqr

from coord_ros.core.constraints import EQUALITY
from coord_ros.core.layout import RowLayout

#: Up to this residual [row units] an initial state is placed on its equality rows.
PLACE_TOL = 1e-2
#: Gauss-Newton steps at most.
PLACE_STEPS = 20


class Placement(NamedTuple):
    """The state moved onto the equality rows.

    Attributes:
        state: the placed stacked state, or None when the steps did not reach ``tol``.
        before, after: the largest ``|Phi|`` before and after [row units].
        moved: ``{vehicle id: |p_new - p_old|}`` [state units] of every vehicle that moved.
    """

    state: object
    before: float
    after: float
    moved: dict


def state_equalities(task):
    """The task's state equality constraints (order 0), the rows a placement puts on zero."""
    return task.select(lambda c: c.kind == EQUALITY and c.order == 0)


def residuals(task, P, t=0.0, constraints=None):
    """``[(row name, Phi)]`` of the state equality rows at ``P``."""
    states = task.split(np.asarray(P, dtype=float))
    out = []
    for c in state_equalities(task) if constraints is None else constraints:
        ev = task.evaluate_states(c, states, t)
        out.extend(zip(c.row_names, (float(v) for v in ev.value)))
    return out


def place(task, P, t=0.0, tol=1e-9, steps=PLACE_STEPS):
    """Move ``P`` onto the task's state equality rows (module docstring): a
    :class:`Placement`."""
    P0 = np.asarray(P, dtype=float)
    constraints = state_equalities(task)
    if not constraints:
        return Placement(P0.copy(), 0.0, 0.0, {})
    # the rows and their sparse Jacobian over the stacked state, as every consumer of rows
    # fills them (slots in task order: the layout's X is the task's P)
    layout = RowLayout(task, constraints, task.ids, inputs=False, sparse=True)

    def rows(X):
        fill = layout.fill(X, t, jac=True)
        return fill.values.copy(), fill.jac

    X = P0.copy()
    phi, J = rows(X)
    before = float(np.max(np.abs(phi)))
    for _ in range(steps):
        if np.max(np.abs(phi)) <= tol:
            break
        step = lsqr(J, phi, atol=1e-15, btol=1e-15, iter_lim=10 * J.shape[1])[0]
        if not np.all(np.isfinite(step)):
            break
        X = X - step
        phi, J = rows(X)
    after = float(np.max(np.abs(phi)))
    moved = {}
    for vid, sl in task.state_slices.items():
        d = float(np.linalg.norm(X[sl] - P0[sl]))
        if d > 0.0:
            moved[vid] = d
    return Placement(X if after <= tol else None, before, after, moved)


def describe(placement):
    """One line saying how far each vehicle was moved to place the state."""
    moved = ', '.join(f'{vid} {d:.2g}' for vid, d in placement.moved.items()) or 'none'
    return (f'placed the initial state on its equality rows (largest residual '
            f'{placement.before:.2g} -> {placement.after:.2g}); moved [state units]: {moved}')


def as_dict(placement):
    """The placement as JSON for a run's summary (None: not placed)."""
    if placement is None:
        return None
    return {'residual_before': placement.before, 'residual_after': placement.after,
            'moved': dict(placement.moved)}
