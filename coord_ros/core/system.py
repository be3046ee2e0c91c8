"""The mixed (in)equality systems of Theorems 2 and 3, stacked at one state.

Theorem 2 (undirected graph, all vehicles)::

    Omega_K P' = T_K,   Omega_E P' = T_E,   Omega_I P' <= T_I  on chi(P)

Theorem 3 (leader-follower tree, follower j of leader i, leader motion p_i' known)::

    Omega_Kj p_j' = T_Kj
    dPhi_ij/dp_j p_j' = -dPhi_ij/dp_i p_i' - dPhi_ij/dt
    dI_ij/dp_j   p_j' <= -dI_ij/dp_i p_i' - dI_ij/dt        on chi(P)

(``T_I = -dI/dt``; 0 for the paper's time-invariant inequalities.)
"""
from dataclasses import dataclass

import numpy as np

from coord_ros.core.active_set import active_set, ACTIVE_TOL
from coord_ros.core.constraints.base import Constraint
from coord_ros.core.layout import RowLayout, state_layout


@dataclass(frozen=True)
class MixedSystem:
    """``A x = b`` (named rows), ``G x <= h`` (named active rows) over named variables.

    Attributes:
        variables: names of the entries of ``x`` (a velocity ``P'``).
        A, b, eq_names: the equality rows (kinematics first, then coordination equalities).
        G, h, ineq_names: the *active* inequality rows.
        constraint_of: row name -> constraint name (kinematics rows map to themselves).
        singularities: sentences from constraints that hit a singular configuration.
        limit_names: the rows of ``G`` that are input limits (the last ones), not active rows.
    """

    variables: tuple
    A: np.ndarray
    b: np.ndarray
    eq_names: tuple
    G: np.ndarray
    h: np.ndarray
    ineq_names: tuple
    singularities: tuple = ()
    limit_names: tuple = ()


def _kinematic_rows(task, vids, states, n, offsets):
    """``Omega_K``, ``T_K`` of each vehicle in ``vids``, placed at its state columns."""
    blocks, rhs, names = [], [], []
    for vid, off in zip(vids, offsets):
        omega, tk = task.by_id[vid].model.codistribution(states[vid])
        block = np.zeros((omega.shape[0], n))
        block[:, off:off + omega.shape[1]] = omega
        blocks.append(block)
        rhs.extend(tk)
        names.extend(f'kinematics:{vid}[{k}]' for k in range(omega.shape[0]))
    return blocks, rhs, names


def limit_name(vid, name, op, bound):
    """The name of an input limit, ``'<id>.<input> <= ub'`` (``coord check``'s conflicts,
    a relaxed step's reason)."""
    return f'{vid}.{name} {op} {bound:g}'


def limit_rows(task, vids, states, n, offsets):
    """The deciding vehicles' input limits ``lb <= u <= ub`` as rows in their velocities:
    for an admissible ``p'``, ``u = W (p' - f0)`` with ``W F = I`` (the model's input map),
    so ``W_k p' <= ub_k + W_k f0`` and ``-W_k p' <= -lb_k - W_k f0``. Named
    ``'<id>.<input> <= ub'`` / ``'<id>.<input> >= lb'`` (infinite bounds give no row).
    Returns ``(rows (R, n), right sides, names)``."""
    parts, rhs, names = [], [], []          # (first column, the row's entries there)
    for vid, off in zip(vids, offsets):
        v = task.by_id[vid]
        p = states[vid]
        W = v.model.input_map(p)
        w0 = W @ v.model.drift(p)
        for k, name in enumerate(v.model.input_names):
            for sign, bound, op in ((1.0, v.input_upper[k], '<='),
                                    (-1.0, v.input_lower[k], '>=')):
                if not np.isfinite(bound):
                    continue
                parts.append((off, sign * W[k]))
                rhs.append(sign * (bound - w0[k]))
                names.append(limit_name(vid, name, op, bound))
    # one array, filled in place: a fleet's 4,000 limit rows over 3,000 states are 96 MB,
    # not three copies of it
    rows = np.zeros((len(parts), n))
    for r, (off, entries) in enumerate(parts):
        rows[r, off:off + entries.size] = entries
    return rows, rhs, names


def layout_system(layout, X, t, known_velocity=None, active_tol=ACTIVE_TOL, variables=None,
                  limits=False):
    """The mixed system of a :class:`~coord_ros.core.layout.RowLayout` at stacked states
    ``X``: kinematics of the deciding vehicles, then the layout's equality rows, then its
    active inequality rows (and, with ``limits``, the deciding vehicles' input limits, see
    :func:`limit_rows`), over the deciding vehicles' stacked velocity."""
    task = layout.task
    fill = layout.fill(X, t, known_velocity, jac=True, inputs=False)
    rhs = -fill.const
    n = layout.n_x_decided
    ne = layout.n_eq
    mask = active_set(fill.values[ne:], active_tol)
    # only the equality rows and the active inequality rows become dense: a pair family's
    # rows are mostly far from binding (half a million rows over thousands of states)
    J = fill.jac.tocsr() if hasattr(fill.jac, 'tocsr') else np.asarray(fill.jac)
    keep = np.concatenate([np.arange(ne), ne + np.flatnonzero(mask)])
    J = J[keep]
    J = J.toarray() if hasattr(J, 'toarray') else np.array(J)
    rhs = np.concatenate([rhs[:ne], rhs[ne:][mask]])
    states = {vid: X[sl] for vid, sl in layout.state_slices.items()}
    blocks, tk, names = _kinematic_rows(task, layout.decide, states, n,
                                        [layout.state_slices[v].start for v in layout.decide])
    A = np.vstack(blocks + [J[:ne]]) if blocks or ne else np.zeros((0, n))
    b = np.concatenate([np.asarray(tk, dtype=float), rhs[:ne]])
    ineq = layout.ineq_names
    sing = []
    # a singular configuration matters for the rows in the system only (an inactive pair's
    # cannot be one: a separation at zero distance is violated, so active)
    for k in np.unique(layout.row_owner[keep]):
        c = layout.constraints[k]
        if type(c).singularity is Constraint.singularity:
            continue
        sl = [X[layout.state_slices[v]] for v in c.vehicles]
        msg = c.singularity(sl[0], sl[1] if len(sl) == 2 else None, t)
        if msg:
            sing.append(msg)
    variables = variables or tuple(f'{v}.{s}' for v in layout.decide
                                   for s in task.by_id[v].model.state_names)
    G, h = J[ne:].reshape(-1, n), rhs[ne:]
    gnames = tuple(ineq[k] for k in np.flatnonzero(mask))
    lnames = ()
    if limits:
        rows, lrhs, lnames = limit_rows(task, layout.decide, states, n,
                                        [layout.state_slices[v].start for v in layout.decide])
        if len(rows):
            G = np.vstack([G, rows]) if G.shape[0] else rows
            h = np.concatenate([h, lrhs])
            gnames = gnames + tuple(lnames)
        lnames = tuple(lnames)
    return MixedSystem(variables, A.reshape(-1, n), b, tuple(names) + layout.eq_names,
                       G, h, gnames, tuple(sing), lnames)


def centralized_system(task, P, t=0.0, active_tol=ACTIVE_TOL, limits=False):
    """Theorem 2's system for all vehicles of ``task`` at stacked state ``P`` (``limits``:
    with the input limits, :func:`limit_rows`), over the task's shared sparse
    :func:`~coord_ros.core.layout.state_layout`: a pair family's half a million rows are
    never one dense matrix."""
    return layout_system(state_layout(task), np.asarray(P, dtype=float), t, None, active_tol,
                         task.variables, limits)


def without_limits(system):
    """``system`` (built with ``limits``) with its input-limit rows left out: the paper's
    system at the same state (the limit rows are the last rows of ``G``)."""
    import dataclasses
    k = len(system.limit_names)
    if not k:
        return system
    m = system.G.shape[0] - k
    return dataclasses.replace(system, G=system.G[:m], h=system.h[:m],
                               ineq_names=system.ineq_names[:m], limit_names=())


def follower_system(task, vid, P, leader_velocity=None, t=0.0, active_tol=ACTIVE_TOL,
                    limits=False, partner_velocities=None):
    """Theorem 3's system of vehicle ``vid`` given its leader's velocity ``p_i'`` (``limits``:
    with its input limits, :func:`limit_rows`).

    For a root (no leader) only its own constraints (e.g. references) appear. The tree's pair
    rows off its edges that ``vid`` keeps (:meth:`~coord_ros.core.task.Task.off_edge`) are
    rows like the others: a split row's half (``Omega_I p' <= -dt / 2``, the partner's motion
    its own half's business), a whole row given the partner's velocity in
    ``partner_velocities``.
    """
    kept = task.kept(vid)
    layout = RowLayout(task, kept.constraints, (vid,), kept.known, inputs=False, sparse=False,
                       shares=kept.shares)
    states = task.split(np.asarray(P, dtype=float))
    kv = kept.known_velocity(leader_velocity, partner_velocities)
    return layout_system(layout, layout.stack(states), t, kv, active_tol, limits=limits)
