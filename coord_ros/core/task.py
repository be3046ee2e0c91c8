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
from coord_ros.core.pair_family import Constraints, families_of, NameBook, runs
from coord_ros.core.row_rule import SPLIT_SHARE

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


@dataclass(frozen=True)
class KeptRows:
    """What one vehicle of a tree keeps (Theorem 3, and the pair rows off the tree's edges):
    its constraints, the known vehicles they read (its leader first, then its partners), each
    split row's share, and the partners whose motion it is given (whole rows)."""

    vid: str
    constraints: tuple
    leader: Optional[str]
    partners: tuple
    shares: dict
    whole: frozenset
    n_states: dict

    @property
    def known(self):
        return ((self.leader,) if self.leader is not None else ()) + self.partners

    def known_velocity(self, leader_velocity, partner_velocities=None):
        """The known vehicles' velocities stacked: the leader's, then each partner's (zero
        for a split row's partner, whose motion its own half covers); None without any."""
        if not self.known:
            return None
        parts = [] if self.leader is None else [np.asarray(leader_velocity, dtype=float)]
        for p in self.partners:
            if p in self.whole:
                if partner_velocities is None or p not in partner_velocities:
                    raise CoordError(f'{self.vid} keeps whole rows with {p}: its velocity '
                                     'is needed')
                parts.append(np.asarray(partner_velocities[p], dtype=float))
            else:
                parts.append(np.zeros(self.n_states[p]))
        return np.concatenate(parts)


class Task:
    """Vehicles + constraints + graph kind (``'undirected'`` or ``'leader_follower'``).

    ``families``: :class:`~coord_ros.core.pair_family.PairFamily` descriptions of runs of
    ``constraints`` (a ``between: all`` line's pairs), read instead of their members by what
    passes over every constraint; one that does not describe ``constraints`` is dropped.
    """

    def __init__(self, vehicles, constraints, graph=UNDIRECTED, families=()):
        if graph not in (UNDIRECTED, LEADER_FOLLOWER):
            raise CoordError(f"graph must be '{UNDIRECTED}' or '{LEADER_FOLLOWER}', got {graph!r}")
        self.vehicles = tuple(vehicles)
        # a Constraints sequence stays one: its families' members are made when asked for
        self.constraints = (constraints if isinstance(constraints, Constraints)
                            else tuple(constraints))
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
        self.families = families_of(families, self.constraints)
        names, twice = NameBook(), None
        for lo, hi, family in runs(self.families, len(self.constraints)):
            if family is not None:
                unknown = [k for k, vid in enumerate(family.ids) if vid not in self.by_id]
                if unknown:
                    k = int(np.flatnonzero((family.i == unknown[0])
                                           | (family.j == unknown[0]))[0])
                    raise CoordError(f'constraint {family.names[k]} names unknown vehicle '
                                     f'{family.ids[unknown[0]]!r}')
                twice = twice or names.add_family(family, family.row_names())
                continue
            for c in self.constraints[lo:hi]:
                for vid in c.vehicles:
                    if vid not in self.by_id:
                        raise CoordError(f'constraint {c.name} names unknown vehicle {vid!r}')
                twice = twice or names.add(c.row_names)
        if twice is not None:
            raise CoordError(f'constraint names must be unique ({twice!r} twice)')
        self._by_vehicle, self._yields = None, {}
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

    def spans(self):
        """The constraints as runs ``(lo, hi, family)``: a
        :class:`~coord_ros.core.pair_family.PairFamily` whose members ``constraints[lo:hi]``
        are read as its arrays, or ``family`` None for a stretch to read one by one."""
        return runs(self.families, len(self.constraints))

    def select(self, test):
        """The constraints ``test(c)`` accepts, in order. A family's members are looked at
        only when ``test`` accepts one of its representatives: ``test`` must not tell
        members apart by their names or vehicle ids (their lengths, kinds, types and
        parameters it may read)."""
        out = []
        for lo, hi, family in self.spans():
            if family is None or any(test(rep) for rep in family.reps):
                out.extend(c for c in self.constraints[lo:hi] if test(c))
        return out

    def constraint_names(self):
        """Every constraint's name, in order."""
        out = []
        for lo, hi, family in self.spans():
            out.extend(family.names if family is not None else
                       [c.name for c in self.constraints[lo:hi]])
        return out

    def row_names(self, kind=None):
        return tuple(n for c in self.constraints if kind in (None, c.kind) for n in c.row_names)

    # leader-follower structure -------------------------------------------------------------
    def _tree_order(self):
        """The vehicles in deciding order: each after its leader and after every partner
        whose motion it needs (a pair row off the tree's edges that the partner cannot give
        way on, :meth:`off_edge`); a root first. Checks the tree's edges."""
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
            if len(c.vehicles) != 2 or self._on_edge(c):
                continue
            a, b = c.vehicles
            if c.kind == EQUALITY:
                raise CoordError(f'constraint {c.name} couples {a} and {b}, but neither '
                                 'leads the other: in a leader-follower tree an equality '
                                 'joins a follower to its leader (an inequality between '
                                 'other vehicles is split between them)')
            if not (self.can_yield(a) or self.can_yield(b)):
                raise CoordError(f'constraint {c.name} couples {a} and {b}, and neither can '
                                 'give way (a root, or inputs fixed by a reference): no '
                                 'vehicle of the tree can keep it')
        return self._deciding_order(order)

    def _on_edge(self, c):
        a, b = c.vehicles
        return self.by_id[b].leader == a or self.by_id[a].leader == b

    def _deciding_order(self, dfs):
        """``dfs`` (roots first, each subtree in turn) reordered so that a vehicle comes after
        the partners it takes whole rows from (Kahn's algorithm, ties in ``dfs`` order)."""
        rank = {vid: k for k, vid in enumerate(dfs)}
        after = {vid: set() for vid in dfs}
        for vid in dfs:
            leader = self.by_id[vid].leader
            if leader is not None:
                after[vid].add(leader)
            after[vid].update(p for _, share, p in self.off_edge(vid) if share == 1.0)
        if not any(len(a) > (self.by_id[v].leader is not None) for v, a in after.items()):
            return tuple(dfs)
        import heapq
        waiting = {vid: len(a) for vid, a in after.items()}
        before = {vid: [] for vid in dfs}
        for vid, a in after.items():
            for p in a:
                before[p].append(vid)
        ready = [rank[v] for v, n in waiting.items() if n == 0]
        heapq.heapify(ready)
        order = []
        while ready:
            vid = dfs[heapq.heappop(ready)]
            order.append(vid)
            for nxt in before[vid]:
                waiting[nxt] -= 1
                if waiting[nxt] == 0:
                    heapq.heappush(ready, rank[nxt])
        if len(order) != len(dfs):
            stuck = sorted(set(dfs) - set(order))
            raise CoordError('the pair rows off the edges of the tree make a cycle of '
                             'vehicles that each need the motion of another first: '
                             f'{", ".join(stuck)}')
        return tuple(order)

    @property
    def _naming(self):
        """Each vehicle's constraints, in constraint order (what a tree's rules read; built
        on first use, so that a large undirected task does not pay for it)."""
        if self._by_vehicle is None:
            self._by_vehicle = {vid: [] for vid in self.ids}
            for c in self.constraints:
                for vid in dict.fromkeys(c.vehicles):
                    self._by_vehicle[vid].append(c)
        return self._by_vehicle

    def can_yield(self, vid):
        """Whether vehicle ``vid`` gives way on a pair row off the tree's edges: not a root
        (its motion is what its subtree follows) and not a vehicle whose inputs its own
        equalities fix (a reference)."""
        if vid not in self._yields:
            v = self.by_id[vid]
            fixed = sum(c.n_rows for c in self._naming[vid]
                        if c.vehicles == (vid,) and c.kind == EQUALITY)
            self._yields[vid] = v.leader is not None and fixed < v.model.n_inputs
        return self._yields[vid]

    def off_edge(self, vid):
        """The pair rows of a tree that name ``vid`` but join no follower to its leader, as
        ``(constraint, share, partner)`` for the ones ``vid`` keeps: ``share`` 1/2 when both
        give way (the reciprocal split: each keeps half of the row's allowance, the
        partner's state known, its motion not), 1 when the partner cannot
        (:meth:`can_yield`; ``vid`` then keeps the whole row given the partner's motion).
        Empty in an undirected task."""
        if self.graph != LEADER_FOLLOWER or not self.can_yield(vid):
            return ()
        out = []
        for c in self._naming[vid]:
            if len(c.vehicles) != 2 or self._on_edge(c):
                continue
            other = c.vehicles[0] if c.vehicles[1] == vid else c.vehicles[1]
            out.append((c, SPLIT_SHARE if self.can_yield(other) else 1.0, other))
        return tuple(out)

    def kept(self, vid):
        """The :class:`KeptRows` of vehicle ``vid`` in a tree: :meth:`responsible` and
        :meth:`off_edge` together."""
        off = self.off_edge(vid)
        leader = self.by_id[vid].leader
        partners = tuple(dict.fromkeys(p for _, _, p in off if p != leader))
        return KeptRows(vid, self.responsible(vid) + tuple(c for c, _, _ in off), leader,
                        partners, {c.name: s for c, s, _ in off if s != 1.0},
                        frozenset(p for _, s, p in off if s == 1.0),
                        {p: self.by_id[p].model.n_states for p in partners})

    def responsible(self, vid):
        """Constraints vehicle ``vid`` keeps whole in a tree (Theorem 3): those with its
        leader and its own; the rows off the tree's edges are :meth:`off_edge`."""
        v = self.by_id[vid]
        out = []
        for c in self._naming[vid]:
            if c.vehicles == (vid,):
                out.append(c)
            elif vid in c.vehicles and len(c.vehicles) == 2:
                other = c.vehicles[0] if c.vehicles[1] == vid else c.vehicles[1]
                if other == v.leader:
                    out.append(c)
        return tuple(out)

    def equalities(self):
        return tuple(c for c in self.constraints if c.kind == EQUALITY)
