"""What a run records of its constraint rows, step by step.

A small task records every row at every step (``rows: all``). A fleet's pair family (a
``between: all`` line of separation, or a ``vehicle: all`` line of obstacle clearance) has
``N (N - 1) / 2`` rows, almost all of them far from binding at any instant: recorded row by
row it is the whole cost of a long run (half a million rows at N = 1000). With
``rows: families`` such a family is recorded as what users read of it:

* per recorded step: its largest row value ``g`` (the closest pair; for a separation
  ``|a| = sqrt(r^2 - 2 g)``), which row that is, and how many of its rows are active;
* per family, over every step: its largest row value and the row holding it (the run's
  closest pair);
* per row, over every step: its largest value (each pair's closest approach) where that
  pair came within the largest bind radius of the family (``-inf`` where it never did).

Only the rows of pairs close together are evaluated at a step
(:meth:`~coord_ros.core.layout.RowLayout.near`: within the largest bind radius, or the
smallest doubling of it that finds a pair of the family; one k-d tree query, rarely two or
three): a row left out is farther apart than its bind radius, so below its active tolerance
and not violated, and, for a separation line (one ``r``: its rows fall with distance), below
the family's closest pair, which is exact. The rows of every other constraint are recorded
in full, as with ``rows: all``; ``rows: none`` records no row per step (the summary's
figures are still every step's).

:func:`family_stats` is the one reduction of rows to a family's figures: both ways of
recording use it, and ``coord plot`` applies it to a run recorded with every row.
"""
from dataclasses import dataclass

import numpy as np

#: ``coord sim --record-rows``: every row, the pair families summarised, or no row.
ROW_MODES = ('auto', 'all', 'families', 'none')
#: ``auto`` records every row up to this many rows (a fleet of about 60 with separation
#: between all pairs; 100 vehicles' 4950 rows made a 51 MB CSV of 20 s that took 8 s to
#: write), the families beyond.
ALL_ROWS_MAX = 2000


def rows_mode(mode, n_rows):
    """The way ``mode`` (one of :data:`ROW_MODES`) records a task of ``n_rows`` rows."""
    if mode not in ROW_MODES:
        raise ValueError(f"rows must be one of {', '.join(ROW_MODES)}, got {mode!r}")
    if mode == 'auto':
        return 'all' if n_rows <= ALL_ROWS_MAX else 'families'
    return mode


def family_stats(family, rows, values, n_families, active_tol):
    """A family's figures from some of its rows: per family the largest value (``-inf``
    where none is given), the row holding it (the first of equal ones; ``-1``: none) and
    how many are at least
    ``-active_tol`` (active). ``family``: the family index of each given row, ``rows``: the
    rows (any numbering), ``values``: their values (NaN counts as not given)."""
    best = np.full(n_families, -np.inf)
    arg = np.full(n_families, -1, dtype=np.int64)
    active = np.zeros(n_families, dtype=np.int64)
    values = np.asarray(values, dtype=float)
    ok = ~np.isnan(values)
    family, rows, values = family[ok], rows[ok], values[ok]
    if values.size:
        # by family, then by value, then the first row among equal values (ties: a
        # symmetric crowd has many pairs at one distance)
        order = np.lexsort((-rows, values, family))
        f = family[order]
        last = np.r_[f[1:] != f[:-1], True]            # each family's largest
        best[f[last]] = values[order][last]
        arg[f[last]] = rows[order][last]
        active = np.bincount(family[values >= -active_tol], minlength=n_families)
    return best, arg, active


@dataclass(frozen=True)
class FamilyLayout:
    """Which rows of a task are recorded as families.

    Attributes:
        names: the families (a scenario line's ``family`` name).
        constraint: per family, one of its constraints (its type's ``report`` reads a
            value of any of them: a line has one distance).
        of_row: per row (the task's row order) its family index, ``-1`` for a row recorded
            in full.
        size: per family, its row count.
    """

    names: tuple
    constraint: tuple
    of_row: np.ndarray
    size: np.ndarray


def family_layout(task, prunable):
    """The families of ``task`` whose rows are recorded by family: the rows of a pair or
    every-vehicle line (``Constraint.family``) of a prunable layout family
    (``prunable``: a mask over :func:`~coord_ros.core.layout.state_layout`'s families)."""
    from coord_ros.core.layout import state_layout
    layout = state_layout(task)
    names, first, index = [], [], {}
    of_layout = np.full(layout.n_rows, -1, dtype=np.int64)
    # a member of one of the task's pair families: its family read from the arrays (where
    # the task's constraints stand in the layout: given_index), the others one by one
    fams = task.families if layout.given is task.constraints else ()
    if fams:
        starts = np.array([f.start for f in fams], dtype=np.int64)
        stops = np.array([f.stop for f in fams], dtype=np.int64)
        # a row's constraint in the given order; None: its own row number (the layout keeps
        # the given order, a row each: the usual pair-family case, no half-million gather)
        given = (None if layout.constraints is layout.given
                 and layout.n_rows == len(layout.given)
                 else layout.given_index[layout.row_owner])
    for q, f in enumerate(layout.families):
        if not prunable[q]:
            continue
        E = len(f.constraints)
        # runs of this family's edges inside the task's pair families: (first, stop, k)
        runs = []
        if fams:
            at = f.rows[:, 0] if given is None else given[f.rows[:, 0]]
            if given is None and E and int(at[-1]) - int(at[0]) + 1 == E:
                # consecutive constraints: each pair family's overlap with them is a run
                a = int(at[0])
                for k in range(len(fams)):
                    lo, hi = max(a, int(starts[k])), min(a + E, int(stops[k]))
                    if lo < hi:
                        runs.append((lo - a, hi - a, k))
                inside = np.zeros(E, dtype=bool)
                for lo, hi, _ in runs:
                    inside[lo:hi] = True
            else:
                fi = np.searchsorted(starts, at, side='right') - 1
                inside = (fi >= 0) & (at < stops[np.maximum(fi, 0)])
        else:
            inside = np.zeros(E, dtype=bool)
        # (first edge, family name) of each family met here, in the order they are met
        met = [(lo, fams[k].name) for lo, _, k in runs]
        if not runs and inside.any():
            seen, pos = np.unique(fi[inside], return_index=True)
            edge = np.flatnonzero(inside)[pos]
            met += [(int(e), fams[int(k)].name) for e, k in zip(edge, seen)]
        outside = np.flatnonzero(~inside).tolist()
        label = np.full(E, -1, dtype=np.int64)
        named = [(e, f.constraints[e].family) for e in outside]
        met += [(e, name) for e, name in named if name is not None]
        for e, name in sorted(met):
            if name not in index:
                index[name] = len(names)
                names.append(name)
                first.append(f.constraints[e])
        if runs:
            for lo, hi, k in runs:
                label[lo:hi] = index[fams[k].name]
        elif inside.any():
            ids = np.array([index.get(fam.name, -1) for fam in fams], dtype=np.int64)
            label[inside] = ids[fi[inside]]
        for e, name in named:
            if name is not None:
                label[e] = index[name]
        of_layout[f.rows] = label[:, None]
    of_row = of_layout[layout.report]
    size = np.bincount(of_row[of_row >= 0], minlength=len(names))
    return FamilyLayout(tuple(names), tuple(first), of_row, size)


class RowRecorder:
    """Evaluates and reduces a task's rows each step for the simulator's
    :class:`~coord_ros.core.simulation.Recording` (module docstring).

    Args:
        task: the task.
        options: the controller's :class:`~coord_ros.core.motion.MotionOptions` (the bind
            radii of the pair families).
        active_tol: the row value from which a row counts as active.
        rows: one of :data:`ROW_MODES`.
    """

    def __init__(self, task, options, active_tol, rows='auto'):
        from coord_ros.core.layout import state_layout
        self.layout = layout = state_layout(task)
        self.mode = rows_mode(rows, layout.n_rows)
        self.active_tol = float(active_tol)
        n = layout.n_rows
        self.is_eq = layout.is_eq[layout.report]
        if self.mode == 'all':
            prunable = np.array([getattr(type(f.constraints[0]), 'prunable', False)
                                 for f in layout.families], dtype=bool)
        else:
            prunable = layout.near(task.initial_state(), 0.0, options)[0]
        self.options = options
        self.families = family_layout(task, prunable)
        of_row = self.families.of_row
        compact = of_row >= 0 if self.mode != 'all' else np.zeros(n, dtype=bool)
        #: the rows recorded in full at each recorded step (the task's row order)
        self.value_rows = (np.arange(n) if self.mode == 'all' else
                           np.zeros(0, dtype=np.int64) if self.mode == 'none' else
                           np.flatnonzero(~compact))
        # the rows evaluated in full each step: every one not found by distance
        self._full = np.flatnonzero(~compact)
        self._full_pos = layout.report[self._full]
        # families evaluated by distance whose rows are not all compact: their other rows
        # (a pair written out) come from the family kernel on those edges alone
        self._skip = None
        self._extra = []
        if self.mode != 'all':
            self._skip = np.asarray(prunable, dtype=bool)
            col = {int(p): k for k, p in enumerate(self._full_pos)}
            of_layout = np.full(n, -1, dtype=np.int64)
            of_layout[layout.report] = of_row
            for q, f in enumerate(layout.families):
                if not self._skip[q]:
                    continue
                sel = np.flatnonzero(of_layout[f.rows[:, 0]] < 0)
                if sel.size:
                    self._extra.append((q, sel, np.array([[col[int(p)] for p in r]
                                                          for r in f.rows[sel]])))
            self._from_layout = np.full(n, -1, dtype=np.int64)
            self._from_layout[layout.report] = np.arange(n)
        self._family_rows = np.flatnonzero(of_row >= 0)
        self.reset()
        self._eq_full = self.is_eq[self._full]

    def reset(self):
        """Forget the run so far (new arrays: a finished run's recording keeps its own)."""
        #: per row, the largest value over the run (``|Phi|`` for an equality)
        self.peak = np.full(self.layout.n_rows, -np.inf)
        #: per family, its largest row value over the run and the row holding it
        self.family_peak = np.full(self.n_families, -np.inf)
        self.family_peak_row = np.full(self.n_families, -1, dtype=np.int64)

    @property
    def n_families(self):
        return len(self.families.names)

    def step(self, X, V, t):
        """Evaluate the rows at ``(X, t)`` with velocities ``V``: ``(values of value_rows,
        their active flags, (family best, its row, active count), largest equality
        residual, largest inequality value)``; updates :attr:`peak`."""
        lay, of_row = self.layout, self.families.of_row
        if self.mode == 'all':
            full = lay.record(X, V, t)
            rows = self._family_rows
            vals = full[rows]
        else:
            full = lay.record(X, V, t, rows=self._full_pos, skip=self._skip)
            for q, sel, cols in self._extra:
                f = lay.families[q]
                b = f.kernel(*f.states(X, sel), t, sel)
                full[cols] = b.value
            _, near_rows, near_vals, inside = lay.near(X, t, self.options)
            rows = self._from_layout[near_rows]
            keep = of_row[rows] >= 0
            rows, vals = rows[keep], near_vals[keep]
            # a pair's closest approach: from the steps it is within the bind radius, where
            # every step looks at it (farther, only the steps that widen the search do)
            inside = inside[keep]
            sure = rows[inside]
            self.peak[sure] = np.fmax(self.peak[sure], vals[inside])
        eq = self._eq_full
        with np.errstate(invalid='ignore'):
            size = np.where(eq, np.abs(full), full)
        self.peak[self._full] = np.fmax(self.peak[self._full], size)
        families = family_stats(of_row[rows], rows, vals, self.n_families, self.active_tol)
        best, arg, _ = families
        higher = best > self.family_peak
        self.family_peak[higher], self.family_peak_row[higher] = best[higher], arg[higher]
        worst_eq = _nanmax(size[eq], 0.0)
        worst_in = max(_nanmax(size[~eq], -np.inf), _nanmax(vals, -np.inf))
        values = full if self.mode != 'none' else full[:0]
        with np.errstate(invalid='ignore'):
            active = ~self.is_eq[self.value_rows] & (values >= -self.active_tol)
        return values, active, families, worst_eq, worst_in


def _nanmax(a, empty):
    """The largest non-NaN entry of ``a``, or ``empty``."""
    if not a.size:
        return empty
    m = np.nanmax(a) if not np.all(np.isnan(a)) else empty
    return float(m)
