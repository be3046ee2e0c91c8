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
from coord_ros.core.constraints import EQUALITY


@dataclass(frozen=True)
class MixedSystem:
    """``A x = b`` (named rows), ``G x <= h`` (named active rows) over named variables.

    Attributes:
        variables: names of the entries of ``x`` (a velocity ``P'``).
        A, b, eq_names: the equality rows (kinematics first, then coordination equalities).
        G, h, ineq_names: the *active* inequality rows.
        inactive: names of the inequality rows left out (not active).
        constraint_of: row name -> constraint name (kinematics rows map to themselves).
        singularities: sentences from constraints that hit a singular configuration.
    """

    variables: tuple
    A: np.ndarray
    b: np.ndarray
    eq_names: tuple
    G: np.ndarray
    h: np.ndarray
    ineq_names: tuple
    inactive: tuple = ()
    singularities: tuple = ()


def _kinematic_rows(vehicle, p):
    omega, tk = vehicle.model.codistribution(p)
    names = [f'kinematics:{vehicle.id}[{k}]' for k in range(omega.shape[0])]
    return omega, tk, names


class _Stack:
    """Collects named equality rows and the active inequality rows into a MixedSystem."""

    def __init__(self, n, active_tol):
        self.n, self.active_tol = n, active_tol
        self.A, self.b, self.eq_names = [], [], []
        self.G, self.h, self.ineq_names, self.inactive, self.sing = [], [], [], [], []

    def equalities(self, rows, rhs, names):
        self.A.append(np.asarray(rows, dtype=float).reshape(len(names), self.n))
        self.b.extend(rhs)
        self.eq_names.extend(names)

    def constraint(self, c, ev, rows, rhs, p_i, p_j, t):
        """Add a constraint's rows (``rows`` already in the system's variables)."""
        msg = c.singularity(p_i, p_j, t)
        if msg:
            self.sing.append(msg)
        rows = np.asarray(rows, dtype=float).reshape(c.n_rows, self.n)
        if c.kind == EQUALITY:
            return self.equalities(rows, rhs, c.row_names)
        mask = active_set(ev.value, self.active_tol)
        for k, name in enumerate(c.row_names):
            if mask[k]:
                self.G.append(rows[k])
                self.h.append(rhs[k])
                self.ineq_names.append(name)
            else:
                self.inactive.append(name)

    def system(self, variables):
        n = self.n
        return MixedSystem(variables, np.vstack(self.A) if self.A else np.zeros((0, n)),
                           np.asarray(self.b, dtype=float), tuple(self.eq_names),
                           np.vstack(self.G) if self.G else np.zeros((0, n)),
                           np.asarray(self.h, dtype=float), tuple(self.ineq_names),
                           tuple(self.inactive), tuple(self.sing))


def centralized_system(task, P, t=0.0, active_tol=ACTIVE_TOL):
    """Theorem 2's system for all vehicles of ``task`` at stacked state ``P``."""
    P = np.asarray(P, dtype=float)
    states = task.split(P)
    n = task.n_states
    stack = _Stack(n, active_tol)
    for v in task.vehicles:
        omega, tk, names = _kinematic_rows(v, states[v.id])
        block = np.zeros((omega.shape[0], n))
        block[:, task.state_slices[v.id]] = omega
        stack.equalities(block, tk, names)
    for c in task.constraints:
        ev = task.evaluate_states(c, states, t)
        rows = np.zeros((c.n_rows, n))
        rows[:, task.state_slices[c.vehicles[0]]] = ev.jac_i
        p_j = None
        if ev.jac_j is not None:
            rows[:, task.state_slices[c.vehicles[1]]] = ev.jac_j
            p_j = states[c.vehicles[1]]
        stack.constraint(c, ev, rows, -np.asarray(ev.dt, dtype=float),
                         states[c.vehicles[0]], p_j, t)
    return stack.system(task.variables)


def follower_system(task, vid, P, leader_velocity=None, t=0.0, active_tol=ACTIVE_TOL):
    """Theorem 3's system of vehicle ``vid`` given its leader's velocity ``p_i'``.

    For a root (no leader) only its own constraints (e.g. references) appear.
    """
    P = np.asarray(P, dtype=float)
    states = task.split(P)
    v = task.by_id[vid]
    stack = _Stack(v.model.n_states, active_tol)
    omega, tk, names = _kinematic_rows(v, states[vid])
    stack.equalities(omega, tk, names)
    for c in task.responsible(vid):
        ev = task.evaluate_states(c, states, t)
        p_j = states[c.vehicles[1]] if len(c.vehicles) == 2 else None
        own, other = (ev.jac_i, ev.jac_j) if c.vehicles[0] == vid else (ev.jac_j, ev.jac_i)
        rhs = -np.asarray(ev.dt, dtype=float)
        if other is not None:
            rhs = rhs - np.asarray(other, dtype=float) @ np.asarray(leader_velocity, dtype=float)
        stack.constraint(c, ev, own, rhs, states[c.vehicles[0]], p_j, t)
    return stack.system(tuple(f'{vid}.{s}' for s in v.model.state_names))
