"""A pair family: the constraints of one ``between: all`` line as arrays.

A line such as ``separation`` between all pairs of a thousand vehicles gives half a million
constraints that differ only in their vehicles (and, between models, in the batch kernel
that evaluates them). They are still made, one object each, for the consumers that ask for
one; what reads all of them (the task's checks of names and vehicles, the row layout's
grouping of constraints into batch kernels and slots, the deadlock crowd's pair table, the
recording's family layout, the simulator's row owners and the summary) reads this
description instead: which vehicles each member couples, as index arrays, and which
representative it is a renamed copy of. A consumer walks a task's constraints as
:meth:`~coord_ros.core.task.Task.spans`: each family's members at once, the rest one by one.
:func:`check_against` compares the description with the members it describes;
``test_pair_family.py`` compares every consumer's fast path with its general path.
"""
from dataclasses import dataclass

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
    """

    name: str
    start: int
    ids: tuple
    i: np.ndarray
    j: np.ndarray
    shape: np.ndarray
    reps: tuple
    names: tuple

    @property
    def size(self):
        return len(self.names)

    @property
    def stop(self):
        return self.start + len(self.names)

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
