"""A coordination task: vehicles, the graph and the constraints on its edges (paper Sec. II-C).

Array layout (one for the whole package): the stacked state ``P`` lists the vehicles in task
order, each in its model's state order (``x, y, theta[, phi]``); the stacked input vector
lists them in the same order, each in its model's input order.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from coord_ros.core.constraints import EQUALITY
from coord_ros.core.errors import CoordError
from coord_ros.core.models import VehicleModel

UNDIRECTED = 'undirected'
LEADER_FOLLOWER = 'leader_follower'


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of a task.

    Attributes:
        id: unique name, also its ROS namespace later.
        model: its control-affine model.
        initial: initial state, in the model's state order.
        input_lower, input_upper: input bounds (``-inf``/``inf`` where unbounded).
        nominal: formulas of ``t`` for nominal inputs, by input name (centralized tasks).
        leader: the id of its leader in a leader-follower tree (``None`` for a root).
    """

    id: str
    model: VehicleModel
    initial: tuple
    input_lower: tuple = ()
    input_upper: tuple = ()
    nominal: dict = field(default_factory=dict)
    leader: Optional[str] = None

    def __post_init__(self):
        m = self.model.n_inputs
        if not self.input_lower:
            object.__setattr__(self, 'input_lower', (-np.inf,) * m)
        if not self.input_upper:
            object.__setattr__(self, 'input_upper', (np.inf,) * m)


class Task:
    """Vehicles + constraints + graph kind (``'undirected'`` or ``'leader_follower'``)."""

    def __init__(self, vehicles, constraints, graph=UNDIRECTED):
        if graph not in (UNDIRECTED, LEADER_FOLLOWER):
            raise CoordError(f"graph must be '{UNDIRECTED}' or '{LEADER_FOLLOWER}', got {graph!r}")
        self.vehicles = tuple(vehicles)
        self.constraints = tuple(constraints)
        self.graph = graph
        self.ids = tuple(v.id for v in self.vehicles)
        if len(set(self.ids)) != len(self.ids):
            raise CoordError('vehicle ids must be unique')
        self.by_id = {v.id: v for v in self.vehicles}
        self.state_slices, self.input_slices = {}, {}
        s = u = 0
        for v in self.vehicles:
            self.state_slices[v.id] = slice(s, s + v.model.n_states)
            self.input_slices[v.id] = slice(u, u + v.model.n_inputs)
            s += v.model.n_states
            u += v.model.n_inputs
        self.n_states, self.n_inputs = s, u
        for c in self.constraints:
            for vid in c.vehicles:
                if vid not in self.by_id:
                    raise CoordError(f'constraint {c.name} names unknown vehicle {vid!r}')
        names = [n for c in self.constraints for n in c.row_names]
        if len(set(names)) != len(names):
            raise CoordError('constraint names must be unique')
        self.order = self._tree_order() if graph == LEADER_FOLLOWER else self.ids

    @property
    def variables(self):
        """Names of the stacked state ``P``: ``'<vehicle>.<state>'``."""
        return tuple(f'{v.id}.{s}' for v in self.vehicles for s in v.model.state_names)

    @property
    def input_names(self):
        return tuple(f'{v.id}.{u}' for v in self.vehicles for u in v.model.input_names)

    def initial_state(self):
        return np.concatenate([np.asarray(v.initial, dtype=float) for v in self.vehicles])

    def split(self, P):
        """``{id: p_i}`` views of the stacked state."""
        return {vid: P[sl] for vid, sl in self.state_slices.items()}

    def evaluate_states(self, c, states, t):
        """Evaluate a constraint at the per-vehicle states ``{id: p}``."""
        p_j = states[c.vehicles[1]] if len(c.vehicles) == 2 else None
        return c.evaluate(states[c.vehicles[0]], p_j, t)

    def row_names(self, kind=None):
        return tuple(n for c in self.constraints if kind in (None, c.kind) for n in c.row_names)

    # leader-follower structure -------------------------------------------------------------
    def _tree_order(self):
        children = {vid: [] for vid in self.ids}
        roots = []
        for v in self.vehicles:
            if v.leader is None:
                roots.append(v.id)
            elif v.leader not in self.by_id:
                raise CoordError(f'vehicle {v.id}: unknown leader {v.leader!r}')
            else:
                children[v.leader].append(v.id)
        if not roots:
            raise CoordError(f'the leader relation has a cycle through {", ".join(self.ids)} '
                             '(a tree needs a root: a vehicle with no leader)')
        order = []
        stack = list(reversed(roots))
        while stack:
            vid = stack.pop()
            order.append(vid)
            stack.extend(reversed(children[vid]))
        if len(order) != len(self.ids):
            cyc = sorted(set(self.ids) - set(order))
            raise CoordError(f'the leader relation has a cycle through {", ".join(cyc)}')
        for c in self.constraints:
            if len(c.vehicles) == 2:
                a, b = c.vehicles
                if self.by_id[b].leader != a and self.by_id[a].leader != b:
                    raise CoordError(f'constraint {c.name} couples {a} and {b}, but neither '
                                     f'leads the other (in a leader-follower tree every edge '
                                     f'joins a follower to its leader)')
        return tuple(order)

    def responsible(self, vid):
        """Constraints vehicle ``vid`` keeps in a tree: those with its leader and its own."""
        v = self.by_id[vid]
        out = []
        for c in self.constraints:
            if c.vehicles == (vid,):
                out.append(c)
            elif vid in c.vehicles and len(c.vehicles) == 2:
                other = c.vehicles[0] if c.vehicles[1] == vid else c.vehicles[1]
                if other == v.leader:
                    out.append(c)
        return tuple(out)

    def equalities(self):
        return tuple(c for c in self.constraints if c.kind == EQUALITY)
