"""A pair family: the constraints of one ``between: all`` line as arrays.

A line such as ``separation`` between all pairs of a thousand vehicles gives half a million
constraints that differ only in their vehicles (and, between models, in the batch kernel
that evaluates them). A member is made, one object, when a consumer asks for it: the
task's constraints are a :class:`Constraints` sequence in which the family stands for its
members. What reads all of them (the task's checks of names and vehicles, the row layout's
grouping of constraints into batch kernels and slots and its kernels' parameters, the
deadlock crowd's pair table, the recording's family layout, the simulator's row owners and
the summary) reads this description instead: which vehicles each member couples, as index
arrays, and which representative it is a renamed copy of; so ``coord sim`` of a thousand
vehicles makes none of its half a million members. A consumer walks a task's constraints as
:meth:`~coord_ros.core.task.Task.spans`: each family's members at once, the rest one by one.
:func:`check_against` compares the description with the members it describes;
``test_pair_family.py`` compares every consumer's fast path with its general path.
"""
import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class PairFamily:
    """The members ``constraints[start:start + size]`` of a task, one ``between: all`` line.

    Attributes:
        name: the line's name (each member's ``family``).
        start: the position of the first member in the task's constraints.
        ids: the vehicle ids the pair indices refer to.
        i, j: ``(M,)`` int arrays: member ``k`` couples ``ids[i[k]]`` and ``ids[j[k]]``.
        shape: ``(M,)`` int array: member ``k`` is ``reps[shape[k]]`` renamed (equal
            ``batch_key``: one kernel evaluates them together).
        reps: one member per shape, each the first member of its shape.
        names: every member's name, in order.
        makers: per shape, ``(name, vehicles) -> member`` (its representative's
            ``Constraint.renamer``): the members are then made when first asked for
            (:meth:`member`, :class:`Constraints`), not when the line is read; empty when
            the members were made by whoever made this.
        patterned: whoever made this says that member ``k`` is named
            ``f'{name}_{ids[i[k]]}_{ids[j[k]]}'`` and that no two members couple the same
            pair (as a scenario's ``between: all`` line makes them): :class:`NameBook` then
            knows the names distinct without hashing each.
    """

    name: str
    start: int
    ids: tuple
    i: np.ndarray
    j: np.ndarray
    shape: np.ndarray
    reps: tuple
    names: tuple
    makers: tuple = ()
    patterned: bool = False
    _made: list = field(default_factory=list, repr=False)

    def member(self, k):
        """Member ``k`` (``0 <= k < size``), made on first asking (then kept: the same
        object every time)."""
        made, have = self._cache()
        if not have[k]:
            made[k] = self.makers[self.shape[k]](
                self.names[k], (self.ids[self.i[k]], self.ids[self.j[k]]))
            have[k] = True
        return made[k]

    def members(self, lo=0, hi=None):
        """Members ``lo..hi`` as a list, the ones not made yet made in one pass."""
        hi = self.size if hi is None else hi
        made, have = self._cache()
        todo = np.flatnonzero(~have[lo:hi]) + lo
        if todo.size:
            ids, names, makers = self.ids, self.names, self.makers
            made[todo] = [makers[s](names[q], (ids[x], ids[y])) for q, s, x, y in zip(
                todo.tolist(), self.shape[todo].tolist(), self.i[todo].tolist(),
                self.j[todo].tolist())]
            have[todo] = True
        return made[lo:hi].tolist()

    def _cache(self):
        """The members made so far and which they are (the representatives made)."""
        if not self._made:
            made = np.full(self.size, None, dtype=object)
            have = np.zeros(self.size, dtype=bool)
            for k, rep in zip(self.first_of_shape().tolist(), self.reps):
                made[k] = rep
                have[k] = True
            self._made.extend((made, have))
        return self._made[0], self._made[1]

    @property
    def size(self):
        return len(self.names)

    @property
    def stop(self):
        return self.start + len(self.names)

    def index_of(self, name):
        """The index of the member named ``name``, or -1. A :attr:`patterned` family over ids
        without ``'_'`` reads it from the name (``base_a_b``: which pair, then where that
        pair stands, one pass over the pair arrays); any other looks through the names."""
        prefix = f'{self.name}_'
        if self.patterned and name.startswith(prefix):
            a, _, b = name[len(prefix):].partition('_')
            if '_' not in b and not any('_' in vid for vid in self.ids):
                where = {vid: k for k, vid in enumerate(self.ids)}
                ia, ib = where.get(a), where.get(b)
                if ia is None or ib is None:
                    return -1
                hit = np.flatnonzero((self.i == ia) & (self.j == ib))
                return int(hit[0]) if hit.size and self.names[hit[0]] == name else -1
        try:
            return self.names.index(name)
        except ValueError:
            return -1

    def first_of_shape(self):
        """The member index at which each representative stands."""
        _, first = np.unique(self.shape, return_index=True)
        return first

    def member_rows(self):
        """``(M,)`` every member's row count."""
        return np.array([rep.n_rows for rep in self.reps], dtype=np.int64)[self.shape]

    def members_with(self, key):
        """The indices of the members whose ``batch_key`` is ``key``, in order."""
        shapes = [s for s, rep in enumerate(self.reps) if rep.batch_key() == key]
        return np.flatnonzero(np.isin(self.shape, shapes))

    def row_names(self):
        """Every member's row names, in order (``name`` or ``name.label``)."""
        labels = self.reps[0].row_labels
        if labels == ('',):
            return self.names
        return tuple(n if not lab else f'{n}.{lab}' for n in self.names for lab in labels)

    def describes(self, constraints):
        """Whether ``constraints`` holds these members where this says (the representatives
        in their places, the first and last member's name and vehicles): a family kept for
        other constraints than it was made for is dropped, not trusted."""
        if self.stop > len(constraints) or not self.names:
            return False
        first = self.first_of_shape()
        if len(first) != len(self.reps):
            return False
        for k, rep in zip(first, self.reps):
            if constraints[self.start + int(k)] is not rep:
                return False
        for k in (0, self.size - 1):
            c = constraints[self.start + k]
            if (c.name != self.names[k]
                    or c.vehicles != (self.ids[self.i[k]], self.ids[self.j[k]])):
                return False
        return True


class NameBook:
    """The names given so far, to find the first one given twice: plain names in a set, and
    pair families by their pattern where they have one.

    A :attr:`PairFamily.patterned` family over ids without ``'_'`` (a vehicle id holds
    letters, digits and ``'_'``) names member ``k`` ``base_a_b``: the name splits from its
    right into ``base``, ``a`` and ``b``. Its names are then distinct, and none equals a
    member of such a family of another ``base``; a name of any other kind can equal one of
    its members only if it starts with ``base_``. So a family of half a million pairs is
    checked against the few names with that prefix, not hashed name by name (which cost
    ~0.1 s a pass at N = 1000). Any other family is checked name by name."""

    def __init__(self):
        self._names = set()
        self._families = []            # patterned families, known distinct from the rest
        self._sets = {}                # a family's names and places, made when a prefix hits

    def add(self, names):
        """Add ``names``; returns the first that was given before (or twice), else None."""
        for name in names:
            if name in self._names or any(self._member(f, name) for f in self._families):
                return name
            self._names.add(name)
        return None

    def add_family(self, family, names=None):
        """Add a family's member names (``names``: its row names instead, the same
        pattern); returns the first given before, else None."""
        names = family.names if names is None else names
        if not (family.patterned and names is family.names and not any(
                '_' in vid for vid in family.ids) and all(
                f.name != family.name for f in self._families)):
            return self.add(names)
        prefix = f'{family.name}_'
        hits = [n for n in self._names if n.startswith(prefix)]
        if hits:
            at = self._index(family)
            hits = [n for n in hits if n in at]
            if hits:                            # the first in the family's order
                return min(hits, key=at.__getitem__)
        self._families.append(family)
        return None

    def _member(self, family, name):
        return name.startswith(f'{family.name}_') and name in self._index(family)

    def _index(self, family):
        """``{name: k}`` of a family's members, made when a name with its prefix comes."""
        key = id(family)
        if key not in self._sets:
            self._sets[key] = {n: k for k, n in enumerate(family.names)}
        return self._sets[key]


#: members made, or taken, at a time when a long run of constraints is iterated
CHUNK = 4096


class Constraints(Sequence):
    """A task's constraints in order, where a pair family (with its ``makers``) stands for
    its members until one is asked for: index, slice, iterate and ``len`` as a tuple, a
    member made the first time it is reached (in chunks when iterated). What passes over
    every constraint reads the family instead (:meth:`~coord_ros.core.task.Task.spans`), so
    that ``coord sim`` of a thousand vehicles never makes its half a million members."""

    def __init__(self, items):
        """``items``: constraints and :class:`PairFamily` objects in order, each family
        standing for its members (its ``start`` must be where they begin)."""
        self._parts, self._starts, plain, n = [], [], [], 0
        for x in items:
            if isinstance(x, PairFamily):
                if plain:
                    self._parts.append(tuple(plain))
                    self._starts.append(n - len(plain))
                    plain = []
                if x.start != n or not x.makers:
                    raise ValueError(f'family {x.name} cannot stand for its members at {n} '
                                     f'(it starts at {x.start}; makers: {len(x.makers)})')
                self._parts.append(x)
                self._starts.append(n)
                n += x.size
            else:
                plain.append(x)
                n += 1
        if plain:
            self._parts.append(tuple(plain))
            self._starts.append(n - len(plain))
        self._n = n

    def __len__(self):
        return self._n

    def spans(self):
        """The constraints as runs ``(lo, hi, family)`` (:func:`runs`): each family standing
        for its members, and the stretches between read one by one (``None``)."""
        return runs([p for p in self._parts if isinstance(p, PairFamily)], self._n)

    def _part(self, k):
        q = bisect.bisect_right(self._starts, k) - 1
        return self._parts[q], self._starts[q]

    def __getitem__(self, k):
        if isinstance(k, slice):
            lo, hi, step = k.indices(self._n)
            if step != 1:
                return tuple(self[q] for q in range(lo, hi, step))
            out = []
            while lo < hi:
                part, start = self._part(lo)
                stop = min(hi, start + len(part) if isinstance(part, tuple) else
                           start + part.size)
                out.extend(part[lo - start:stop - start] if isinstance(part, tuple)
                           else part.members(lo - start, stop - start))
                lo = stop
            return tuple(out)
        k = int(k)
        if k < 0:
            k += self._n
        if not 0 <= k < self._n:
            raise IndexError('constraint index out of range')
        part, start = self._part(k)
        return part[k - start] if isinstance(part, tuple) else part.member(k - start)

    def __iter__(self):
        for part in self._parts:
            if isinstance(part, tuple):
                yield from part
                continue
            for lo in range(0, part.size, CHUNK):
                yield from part.members(lo, min(part.size, lo + CHUNK))

    def __add__(self, other):
        return tuple(self) + tuple(other)

    def __radd__(self, other):
        return tuple(other) + tuple(self)

    def __eq__(self, other):
        if isinstance(other, (tuple, Constraints)):
            return len(self) == len(other) and all(a is b or a == b
                                                   for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None


class Picked(Sequence):
    """``source[order[k]]`` for each ``k``: constraints in another order (a layout's,
    equalities first), or a run of them, with nothing taken from ``source`` until it is
    indexed, sliced or iterated (a run of ``source`` in order by slices of it, in chunks)."""

    def __init__(self, source, order):
        self._source, self._order = source, np.asarray(order, dtype=np.int64)
        n = self._order.size
        first = int(self._order[0]) if n else 0
        self._run = (first if n and int(self._order[-1]) == first + n - 1
                     and np.array_equal(self._order, np.arange(first, first + n)) else None)

    def __len__(self):
        return int(self._order.size)

    def __getitem__(self, k):
        if isinstance(k, slice):
            lo, hi, step = k.indices(len(self))
            if self._run is not None and step == 1:
                return tuple(self._source[self._run + lo:self._run + max(lo, hi)])
            return tuple(self._source[q] for q in self._order[k].tolist())
        return self._source[int(self._order[k])]

    def __iter__(self):
        if self._run is None:
            return (self._source[q] for q in self._order.tolist())
        return (c for lo in range(0, len(self), CHUNK)
                for c in self[lo:lo + CHUNK])


def check_against(family, constraints):
    """Every member of ``family`` as the description says (name, vehicles, batch key, family
    name): the full comparison :meth:`PairFamily.describes` samples. Raises
    ``AssertionError`` naming the first member that differs (tests and debugging)."""
    keys = [rep.batch_key() for rep in family.reps]
    for k in range(family.size):
        c = constraints[family.start + k]
        want = (family.names[k], (family.ids[family.i[k]], family.ids[family.j[k]]),
                keys[family.shape[k]], family.name)
        got = (c.name, c.vehicles, c.batch_key(), c.family)
        if got != want:
            raise AssertionError(f'member {k} of {family.name}: {got} != {want}')


def families_of(families, constraints):
    """The ``families`` that describe ``constraints``, ordered by their first member, none
    overlapping."""
    kept, end = [], 0
    for f in sorted(families, key=lambda f: f.start):
        if f.start >= end and f.describes(constraints):
            kept.append(f)
            end = f.stop
    return tuple(kept)


def runs(families, n):
    """The constraint positions ``0..n`` as runs: ``(start, stop, family or None)``, the
    stretches no family covers as ``None`` runs, in order."""
    out, at = [], 0
    for f in families:
        if f.start > at:
            out.append((at, f.start, None))
        out.append((f.start, f.stop, f))
        at = f.stop
    if at < n:
        out.append((at, n, None))
    return out


def pair_columns(task, accept, value):
    """The two-vehicle constraints of ``task`` that ``accept(c)`` takes, in task order, as
    arrays: their vehicles' positions in ``task.ids`` ``(i, j)`` and ``value(c)`` of each; a
    family's members from its arrays (``accept`` and ``value`` asked of its
    representatives, which its members share but for the name and vehicles)."""
    index = {vid: k for k, vid in enumerate(task.ids)}
    ii, jj, vv = [], [], []
    for lo, hi, family in task.spans():
        if family is not None:
            if accept(family.reps[0]):
                at = np.array([index[vid] for vid in family.ids], dtype=np.int64)
                ii.append(at[family.i])
                jj.append(at[family.j])
                vv.append(np.array([value(rep) for rep in family.reps], dtype=float)
                          [family.shape])
            continue
        part = [c for c in task.constraints[lo:hi] if len(c.vehicles) == 2 and accept(c)]
        ii.append(np.array([index[c.vehicles[0]] for c in part], dtype=np.int64))
        jj.append(np.array([index[c.vehicles[1]] for c in part], dtype=np.int64))
        vv.append(np.array([value(c) for c in part], dtype=float))
    if not ii:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    return np.concatenate(ii), np.concatenate(jj), np.concatenate(vv)
