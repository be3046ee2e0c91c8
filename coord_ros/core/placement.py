"""Placing an initial state on its equality rows.

An initial state written by hand is rarely exactly on its equalities (an equilateral triangle
written with ``0.866`` for ``sqrt(3)/2`` is off its distance rows by about 1e-4 m^2). Within
``PLACE_TOL`` of them, the state is moved onto the state equality rows ``Phi(P) = 0`` by
Gauss-Newton steps of least norm,

    P <- P - J(P)^+ Phi(P),

(``J^+`` the pseudo-inverse of the rows' Jacobian, computed as the least-norm least-squares
solution by LSQR over the sparse Jacobian), the smallest move that puts a linearised row on
zero; a few steps reach ``INITIAL_TOL``. The caller reports each vehicle's move and refuses a
state farther off than ``PLACE_TOL`` (a typo, not a rounding).
"""
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import lsqr

from coord_ros.core.constraints import EQUALITY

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
    return [c for c in task.constraints if c.kind == EQUALITY and c.order == 0]


def residuals(task, P, t=0.0, constraints=None):
    """``[(row name, Phi)]`` of the state equality rows at ``P``."""
    states = task.split(np.asarray(P, dtype=float))
    out = []
    for c in state_equalities(task) if constraints is None else constraints:
        ev = task.evaluate_states(c, states, t)
        out.extend(zip(c.row_names, (float(v) for v in ev.value)))
    return out


def _rows(task, constraints, P, t):
    """``Phi(P)`` and its sparse Jacobian over the stacked state."""
    states = task.split(P)
    values, r, c, d = [], [], [], []
    row = 0
    for con in constraints:
        ev = task.evaluate_states(con, states, t)
        sides = [(ev.jac_i, con.vehicles[0])]
        if ev.jac_j is not None:
            sides.append((ev.jac_j, con.vehicles[1]))
        for jac, vid in sides:
            start = task.state_slices[vid].start
            J = np.asarray(jac, dtype=float)
            k, n = np.nonzero(np.ones_like(J, dtype=bool))
            r.append(row + k)
            c.append(start + n)
            d.append(J[k, n])
        values.extend(float(v) for v in ev.value)
        row += len(ev.value)
    J = sp.csr_matrix((np.concatenate(d), (np.concatenate(r), np.concatenate(c))),
                      shape=(row, task.n_states))
    return np.array(values), J


def place(task, P, t=0.0, tol=1e-9, steps=PLACE_STEPS):
    """Move ``P`` onto the task's state equality rows (module docstring): a
    :class:`Placement`."""
    P0 = np.asarray(P, dtype=float)
    constraints = state_equalities(task)
    if not constraints:
        return Placement(P0.copy(), 0.0, 0.0, {})
    X = P0.copy()
    phi, J = _rows(task, constraints, X, t)
    before = float(np.max(np.abs(phi)))
    for _ in range(steps):
        if np.max(np.abs(phi)) <= tol:
            break
        step = lsqr(J, phi, atol=1e-15, btol=1e-15, iter_lim=10 * J.shape[1])[0]
        if not np.all(np.isfinite(step)):
            break
        X = X - step
        phi, J = _rows(task, constraints, X, t)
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
