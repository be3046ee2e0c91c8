"""Neighbour pruning and exact decomposition of the motion QP."""
import dataclasses
from pathlib import Path
import sys

import numpy as np
import pytest

from coord_ros.core.centralized import CentralizedController
from coord_ros.core.constraints import Distance, Separation
from coord_ros.core.decomposition import solve_blocks, split, worth_splitting
from coord_ros.core.models import SingleIntegrator, Unicycle
from coord_ros.core.motion import (make_motion, MotionOptions, MotionProgram, relax,
                                   solve_motion)
from coord_ros.core.pruning import (bind_radius, PairIndex, PairPruner, reach_radius,
                                    speed_bound)
from coord_ros.core.qp import solve
from coord_ros.core.simulation import Simulator
from coord_ros.core.task import Task, UNDIRECTED, Vehicle
sys.path.insert(0, str(Path(__file__).parents[1] / 'bench'))
from fleet import crowd  # noqa: E402


def pair_distances(task, P):
    """Every pair's distance at stacked state ``P``, brute force: ``(i, j, d)``."""
    xy = np.array([P[task.state_slices[v].start:task.state_slices[v].start + 2]
                   for v in task.ids])
    i, j = np.triu_indices(len(xy), 1)
    return i, j, np.hypot(*(xy[i] - xy[j]).T)


@pytest.mark.parametrize('mode', ['barrier', 'nagumo'])
def test_no_admissible_motion_binds_a_row_beyond_the_bind_radius(mode):
    """At any distance past ``bind_radius``, the largest ``dg/dt`` that inputs within the
    limits can give (both vehicles closing head-on at full speed) stays below the barrier's
    allowance (barrier), or the row is not imposed (Nagumo); just inside it, some motion
    reaches the allowance, so the radius is not loose by more than that."""
    options = MotionOptions(mode=mode, alpha=5.0, margin=1e-3, active_tol=1e-3)
    r = 0.3
    for s_i, s_j in ((0.5, 0.5), (1.0, 0.2), (2.0, 2.0)):
        S = s_i + s_j
        d_bind = bind_radius(r, S, options)
        assert d_bind > r
        for d in (d_bind * (1 + 1e-9), d_bind * 1.01, d_bind * 2):
            g = 0.5 * (r * r - d * d)
            rate = d * S                               # the largest dg/dt: head-on
            if mode == 'barrier':
                assert rate < -options.alpha * (g + options.margin)
            else:
                assert g < -options.active_tol
        d = d_bind * (1 - 1e-6)
        g = 0.5 * (r * r - d * d)
        if mode == 'barrier':
            assert d * S >= -options.alpha * (g + options.margin)
        else:
            assert g >= -options.active_tol
    assert bind_radius(r, np.inf, options) == np.inf
    assert reach_radius(1.0, 2.0, 0.1) == pytest.approx(1.2)


def test_speed_bounds_of_the_built_in_models():
    si = Vehicle('a', SingleIntegrator(), (0.0, 0.0), (-0.3, -0.4), (0.3, 0.1))
    uni = Vehicle('b', Unicycle(), (0.0, 0.0, 0.0), (-0.7, -3.0), (0.5, 3.0))
    free = Vehicle('c', SingleIntegrator(), (0.0, 0.0))
    assert speed_bound(si) == pytest.approx(0.5)
    assert speed_bound(uni) == pytest.approx(0.7)
    assert speed_bound(free) == np.inf


def _run(task, options, steps, dt=0.02, watch=None):
    sim = Simulator(task, options, dt)
    layout = sim.controller.program.layout
    if watch is not None and layout.pruner is not None:
        pruner = layout.pruner
        query = pruner.present

        def present(X, t):
            before = pruner.refreshes
            edges = query(X, t)
            watch.append((np.array(X, copy=True), t, np.array(edges, copy=True),
                          pruner.refreshes > before))
            return edges
        pruner.present = present
    return sim.run(steps), layout


@pytest.mark.parametrize('model,refresh,seed', [('single_integrator', 0.0, 1),
                                                ('single_integrator', 0.1, 2),
                                                ('unicycle', 0.0, 3),
                                                ('unicycle', 0.1, 4)])
def test_a_pruned_pair_never_comes_closer_than_its_distance_and_the_motion_is_unchanged(
        model, refresh, seed):
    """Crowds of 36 at one vehicle per m^2 driving to random goals for 3 s: at every step,
    by brute force over all 630 pairs, no pair is closer than 0.3 m; every pair left out of
    the QP at a refresh was farther apart than its reach, and stayed beyond the bind radius
    until the next refresh; the trajectory equals the unpruned run's (1e-9)."""
    task = crowd(36, model, seed=seed)
    options = MotionOptions(prune_refresh=refresh, decompose=False)
    watch = []
    rec, layout = _run(task, options, 150, watch=watch)
    assert layout.pruner is not None and layout.pruner.n_edges == 36 * 35 // 2
    base, _ = _run(task, dataclasses.replace(options, prune=False), 150)
    assert rec.steps_done == base.steps_done == 151      # 150 steps and the final state
    np.testing.assert_allclose(rec.states, base.states, atol=1e-9, rtol=0)
    for P in rec.states[:rec.steps_done + 1]:
        assert pair_distances(task, P)[2].min() >= 0.3 - 1e-9
    pruner = layout.pruner
    speed = np.array([speed_bound(v) for v in task.vehicles])
    d_bind = np.array([bind_radius(0.3, speed[a] + speed[b], options)
                       for a, b in zip(pruner.slot_i, pruner.slot_j)])
    kept_any = 0
    for k, (X, t, edges, refreshed) in enumerate(watch):
        left = np.setdiff1d(np.arange(pruner.n_edges), edges)
        kept_any += edges.size
        # edges are numbered in the layout's pair order: map them to (slot_i, slot_j)
        d_edge = np.hypot(*(X[pruner.pos[pruner.slot_i]] - X[pruner.pos[pruner.slot_j]]).T)
        assert np.all(d_edge[left] > d_bind[left]), (k, t)
        if refreshed:
            assert np.all(d_edge[left] > pruner.reach[left]), (k, t)
    assert 0 < kept_any < len(watch) * pruner.n_edges    # it did leave pairs out
    looks = sum(w[3] for w in watch)
    assert looks == (len(watch) if refresh == 0 else pytest.approx(3.0 / refresh, abs=2))


def test_pruned_rows_are_the_full_layouts_rows_of_the_pairs_in_reach():
    """The pruned path (``_pair_fill``: the kernel on the edges in reach) gives, row by row,
    the same ``G`` and ``h`` as the full layout for those pairs, and the rows it leaves out
    are exactly the pairs beyond reach."""
    task = crowd(40, 'unicycle', seed=5)
    P = task.initial_state()
    nom = np.random.default_rng(0).uniform(-0.5, 0.5, task.n_states)
    pruned = MotionProgram(task, task.ids, options=MotionOptions(decompose=False))
    full = MotionProgram(task, task.ids, options=MotionOptions(prune=False, decompose=False))
    a = pruned.build(P, 0.0, nom)
    b = full.build(P, 0.0, nom)
    dense = (lambda M: M.toarray() if hasattr(M, 'toarray') else np.asarray(M))
    rows_b = {n: k for k, n in enumerate(b.ineq_names)}
    assert set(a.ineq_names) < set(b.ineq_names)
    pick = [rows_b[n] for n in a.ineq_names]
    np.testing.assert_allclose(dense(a.qp.G), dense(b.qp.G)[pick], atol=1e-12)
    np.testing.assert_allclose(a.qp.h, b.qp.h[pick], atol=1e-12)
    np.testing.assert_allclose(dense(a.qp.H), dense(b.qp.H), atol=1e-12)
    lay = pruned.layout
    reach = dict(zip(zip(lay.pruner.slot_i.tolist(), lay.pruner.slot_j.tolist()),
                     lay.pruner.reach))
    i, j, d = pair_distances(task, P)
    inside = {f'sep_v{a}_v{b}' for a, b, dd in zip(i, j, d) if dd <= reach[(a, b)]}
    assert set(a.ineq_names) == inside


def random_fleet(rng, n):
    """Single integrators and unicycles scattered (some close, some far), separation between
    pairs within 1.5 m, a few distance equalities: a QP of several blocks."""
    vehicles, models = [], []
    xy = rng.uniform(0, np.sqrt(n) * 1.2, (n, 2))
    for k in range(n):
        if k % 2:
            m = Unicycle()
            vehicles.append(Vehicle(f'v{k}', m, (xy[k, 0], xy[k, 1], rng.uniform(-3, 3)),
                                    (-1.0, -2.0), (1.0, 2.0)))
        else:
            m = SingleIntegrator()
            vehicles.append(Vehicle(f'v{k}', m, (xy[k, 0], xy[k, 1]), (-1.0, -1.0),
                                    (1.0, 1.0)))
        models.append(m)
    constraints = []
    for a in range(n):
        for b in range(a + 1, n):
            d = np.hypot(*(xy[a] - xy[b]))
            if d < 1.5:
                constraints.append(Separation(f'sep_{a}_{b}', (f'v{a}', f'v{b}'),
                                              (models[a], models[b]), min(0.2, 0.5 * d)))
            if b == a + 1 and a % 7 == 0 and d < 2.0:
                constraints.append(Distance(f'dist_{a}_{b}', (f'v{a}', f'v{b}'),
                                            (models[a], models[b]), d))
    return Task(vehicles, constraints, UNDIRECTED)


@pytest.mark.parametrize('seed', range(6))
def test_the_decomposed_solve_equals_the_whole_solve(seed):
    """On random fleets of 30-60 vehicles the QP falls apart into several blocks, and the
    block-by-block solution equals DAQP's solution of the whole QP to 1e-9."""
    rng = np.random.default_rng(seed)
    task = random_fleet(rng, int(rng.integers(30, 61)))
    options = MotionOptions(prune=False, solver='daqp')
    program = MotionProgram(task, task.ids, options=options)
    P = task.initial_state()
    nom = rng.uniform(-1.5, 1.5, task.n_states)
    problem = program.build(P, 0.0, nom)
    blocks = split(problem.qp)
    assert blocks.n_blocks > 3
    whole = solve(problem.qp, 'daqp')
    assert whole.found
    x, status, _, _ = solve_blocks(problem.qp, 'daqp', lambda q, s: relax(q, s, 1e4))
    assert status == 'optimal'
    np.testing.assert_allclose(x, whole.x, atol=1e-9, rtol=0)


def test_a_block_without_a_motion_relaxes_alone():
    """Two far-apart pairs; one pair's rows cannot all hold (a separation larger than the
    distance they must keep): that block is relaxed, the other keeps its hard solution."""
    m = SingleIntegrator()
    vehicles = [Vehicle(f'v{k}', m, xy, (-1.0, -1.0), (1.0, 1.0))
                for k, xy in enumerate([(0, 0), (1, 0), (10, 0), (10.5, 0), (20, 0), (30, 0),
                                        (40, 0), (50, 0)])]
    cons = [Distance('d01', ('v0', 'v1'), (m, m), 1.0),
            Separation('s01', ('v0', 'v1'), (m, m), 1.5),
            Separation('s23', ('v2', 'v3'), (m, m), 0.4)]
    task = Task(vehicles, cons, UNDIRECTED)
    options = MotionOptions(prune=False)
    program = MotionProgram(task, task.ids, options=options)
    nom = np.zeros(task.n_states)
    nom[4] = -1.0                                   # v2 drives towards v3
    problem = program.build(task.initial_state(), 0.0, nom)
    x, status, _, _ = solve_blocks(problem.qp, 'daqp', lambda q, s: relax(q, s, 1e4))
    motion = make_motion(problem, x, status, 'daqp', 0.0)
    assert motion.status == 'relaxed' and set(motion.slack) == {'s01'}
    # the other block alone: its hard solution
    sub = MotionProgram(Task(vehicles[2:4], [cons[2]], UNDIRECTED), ('v2', 'v3'),
                        options=dataclasses.replace(options, decompose=False))
    alone = solve_motion(sub.build(task.initial_state()[4:8], 0.0, nom[4:8]), options)
    np.testing.assert_allclose(motion.inputs[4:8], alone.inputs, atol=1e-9)


def test_crowd_controller_steps_with_pruning_and_blocks_equal_the_plain_controller():
    """The public API on a 310-vehicle crowd (620 inputs: the whole QP would go to a sparse
    solver, so the default controller prunes and solves blocks): its motions equal those of
    the whole unpruned QP solved by DAQP over 8 steps (1e-8)."""
    task = crowd(310, 'single_integrator', seed=7)
    assert worth_splitting('auto', task.n_inputs) and not worth_splitting('daqp', 620)
    a = CentralizedController(task, MotionOptions())
    b = CentralizedController(task, MotionOptions(prune=False, decompose=False,
                                                  solver='daqp'))
    P = task.initial_state()
    for k in range(8):
        ma, mb = a.step(P, 0.02 * k), b.step(P, 0.02 * k)
        assert ma.status == mb.status == 'optimal'
        np.testing.assert_allclose(ma.inputs, mb.inputs, atol=1e-8, rtol=0)
        P = P + 0.02 * ma.velocities


@pytest.mark.parametrize('model', ['single_integrator', 'unicycle'])
def test_conflict_levels_of_near_pairs_equal_those_of_every_pair(model):
    """Deadlock detection's time-to-contact levels: looking only at the pairs a k-d tree finds
    within ``r + 2 max|w| horizon`` gives the levels of all 1,770 pairs, at several states
    and horizons."""
    from coord_ros.core.deadlock import (compile_crowd, conflict_levels, conflict_reach,
                                         intended_velocity, near_pairs, NEAR_PAIRS)
    task = crowd(60, model, seed=8)
    c = compile_crowd(task)
    assert c.pair_r_one == 0.3
    per_pair = dataclasses.replace(c, pair_r_one=None)
    assert c.pair_i.size < NEAR_PAIRS or near_pairs(c) is not None
    from coord_ros.core.pruning import PairPruner
    near = PairPruner(c.pair_i, c.pair_j, np.full(c.pair_i.size, np.inf),
                      np.stack([c.ix, c.iy], axis=1))
    rng = np.random.default_rng(3)
    P = task.initial_state()
    some = 0
    for k in range(10):
        u = rng.uniform(-0.5, 0.5, task.n_inputs)
        w = intended_velocity(c, P, u)
        for horizon in (0.5, 2.0, 8.0):
            full = conflict_levels(c, P, w, horizon)
            np.testing.assert_array_equal(conflict_levels(c, P, w, horizon, near), full)
            edges, *offsets = near.within(P, conflict_reach(c, w, horizon), offsets=True)
            np.testing.assert_array_equal(
                conflict_levels(c, P, w, horizon, near, edges, offsets), full)
            # the one reach of pairs of one distance is every pair's own
            assert isinstance(conflict_reach(c, w, horizon), float)
            np.testing.assert_array_equal(
                np.broadcast_to(conflict_reach(c, w, horizon), c.pair_r.shape),
                conflict_reach(per_pair, w, horizon))
            np.testing.assert_array_equal(conflict_levels(per_pair, P, w, horizon, near),
                                          full)
            some += int(np.count_nonzero(full))
        P = P + 0.1 * rng.normal(size=P.size)
    assert some > 0


def test_the_k_d_tree_and_the_all_edges_pass_find_the_same_pairs(monkeypatch):
    """``PairPruner.within``: the k-d tree (large pair sets; its pairs mapped to edges by the
    table, or by binary search where the table would be too large) and the one pass over
    every edge (small ones) give the same edges, for one reach and for a reach per edge."""
    from coord_ros.core.pruning import PairPruner
    task = crowd(80, 'unicycle', seed=9)
    program = MotionProgram(task, task.ids, options=MotionOptions())
    pruner = program.layout.pruner
    assert isinstance(pruner, PairPruner) and pruner._table is not None
    from coord_ros.core import pruning
    monkeypatch.setattr(pruning, 'TABLE_MAX', 0)       # the same edges, by binary search
    searched = PairPruner(pruner.slot_i, pruner.slot_j, pruner.reach, pruner.pos)
    assert searched._table is None and searched._keys is not None
    rng = np.random.default_rng(1)
    P = task.initial_state()
    found = 0
    for k in range(5):
        X = P + rng.normal(scale=0.3, size=P.size)
        for reach in (0.9, pruner.reach, rng.uniform(0.2, 2.0, pruner.n_edges)):
            a = pruner.within(X, reach, tree=True)
            b = pruner.within(X, reach, tree=False)
            np.testing.assert_array_equal(a, b)
            for tree in (True, False):        # and each found edge's offsets, both ways
                edges, dx, dy = pruner.within(X, reach, tree=tree, offsets=True)
                np.testing.assert_array_equal(edges, b)
                (xi, yi), (xj, yj) = (pruner.pos[pruner.slot_i[b]].T,
                                      pruner.pos[pruner.slot_j[b]].T)
                np.testing.assert_array_equal(dx, X[xi] - X[xj])
                np.testing.assert_array_equal(dy, X[yi] - X[yj])
            np.testing.assert_array_equal(searched.within(X, reach, tree=True), b)
            found += a.size
    assert found > 0


@pytest.mark.parametrize('model', ['single_integrator', 'unicycle'])
def test_the_pairs_in_contact_give_the_contacts_of_every_pair(model):
    """``in_contact`` keeps, of the pairs handed to it, only those near contact; touching
    and the contact normals read from those alone are what every pair gives, at states
    squeezed so that many pairs touch, and no pair in contact is left out."""
    from coord_ros.core.deadlock import (compile_crowd, contact_normals, in_contact,
                                         intended_velocity, SLIDE_REACH, touching, TOUCH)
    from coord_ros.core.pruning import PairPruner
    task = crowd(60, model, seed=8)
    c = compile_crowd(task)
    every = np.arange(c.pair_i.size)
    rng = np.random.default_rng(5)
    P0 = task.initial_state()
    squeezed = 0
    for k in range(8):
        P = P0.copy()
        scale = 0.35 + 0.025 * k                  # from overlapping to barely touching
        P[c.ix], P[c.iy] = scale * P0[c.ix], scale * P0[c.iy]
        P = P + 0.02 * rng.normal(size=P.size)
        touch = in_contact(c, P, every)
        near = PairPruner(c.pair_i, c.pair_j, np.full(c.pair_i.size, np.inf),
                          np.stack([c.ix, c.iy], axis=1))
        edges, *offsets = near.within(P, c.pair_r + 0.5, offsets=True)
        np.testing.assert_array_equal(in_contact(c, P, edges, offsets), touch)
        gap = np.hypot(P[c.ix[c.pair_i]] - P[c.ix[c.pair_j]],
                       P[c.iy[c.pair_i]] - P[c.iy[c.pair_j]]) - c.pair_r
        np.testing.assert_array_equal(touch, np.flatnonzero(gap <= max(TOUCH, SLIDE_REACH)
                                                            + 1e-9))
        assert 0 < touch.size < every.size
        squeezed += touch.size
        np.testing.assert_array_equal(touching(c, P, None, touch), touching(c, P))
        w = intended_velocity(c, P, rng.uniform(-0.5, 0.5, task.n_inputs))
        np.testing.assert_array_equal(contact_normals(c, P, w, 0.0, None, None, touch),
                                      contact_normals(c, P, w))
    assert squeezed > 100


def test_pairs_of_several_distances_keep_a_reach_each():
    from coord_ros.core.deadlock import compile_crowd, conflict_reach
    from coord_ros.core.scenario import parse_scenario
    doc = {'name': 'three', 'graph': 'undirected', 'dt': 0.05, 'duration': 1.0,
           'vehicles': [{'id': v, 'model': 'single_integrator', 'initial': [2.0 * k, 0.0],
                         'nominal': {'goal': [2.0 * k, 3.0]}} for k, v in enumerate('abc')],
           'constraints': [{'type': 'separation', 'name': 'ab', 'between': ['a', 'b'],
                            'distance': 0.3},
                           {'type': 'separation', 'name': 'bc', 'between': ['b', 'c'],
                            'distance': 0.5}]}
    c = compile_crowd(parse_scenario(doc, 'three').task)
    assert c.pair_r_one is None
    w = np.array([[0.5, 0.0], [0.0, 0.0], [0.0, 0.0]])
    reach = conflict_reach(c, w, 2.0)
    np.testing.assert_allclose(reach, (c.pair_r + 2.0) * (1 + 1e-9) + 1e-12)
    assert sorted(c.pair_r.tolist()) == [0.3, 0.5]


def test_the_layouts_of_one_task_share_its_row_plan_and_pair_index():
    """A centralized controller's layout and the state layout (the check, the recording)
    over one task's vehicles read one row plan and prune from one pair index (kept for any
    pruner over the same edges); each gives what the same layout compiled first, on a task
    of its own, gives: the rows, their values and constants, the input rows of the pairs
    in reach, the pairs the recording finds."""
    from coord_ros.core.layout import state_layout
    from fleet import with_obstacles
    options = MotionOptions(prune_refresh=0.1)
    make = (lambda: with_obstacles(crowd(40, 'unicycle', seed=3), m=6))
    task = make()
    state = state_layout(task)
    motion = MotionProgram(task, task.ids, options=options).layout
    P = task.initial_state()
    near = state.near(P, 0.0, options)
    assert motion.report is state.report and motion.names is state.names
    assert motion.row_owner is state.row_owner and motion.order is state.order
    for f, g in zip(motion.families, state.families):
        assert f.rows is g.rows and f.side_i is g.side_i and f.kernel is not g.kernel
    assert state._near[3].index is motion.pruner.index
    assert np.any(state._near[3].reach != motion.pruner.reach)   # the refresh's widening
    with pytest.raises(ValueError):
        motion.report[0] = 0                                   # shared: read-only
    # each compiled first, alone
    own_motion = MotionProgram(make(), task.ids, options=options).layout
    own_state = state_layout(make())
    own_near = own_state.near(P, 0.0, options)
    V = np.linspace(-0.3, 0.4, motion.n_x)
    for a, b in ((motion, own_motion), (state, own_state)):
        assert a.names == b.names and np.array_equal(a.report, b.report)
        fa = a.fill(P, 0.2, known_velocity=None)
        fb = b.fill(P, 0.2, known_velocity=None)
        assert np.array_equal(fa.values, fb.values) and np.array_equal(fa.const, fb.const)
        if a is motion:
            assert fa.pair_rows.size and np.array_equal(fa.pair_rows, fb.pair_rows)
            for x, y in zip(fa.pair_G, fb.pair_G):
                assert np.array_equal(x, y)
        assert np.array_equal(a.record(P, V[:a.n_x], 0.2), b.record(P, V[:b.n_x], 0.2))
    assert motion.pruner.index is own_motion.pruner.index       # the same edges: one index
    assert all(np.array_equal(x, y) for x, y in zip(near, own_near))
    assert near[1].size


def test_a_pair_index_is_shared_by_pruners_over_the_same_edges_alone():
    """Pruners over equal edges (other arrays, other reach) share one index; edges that
    differ only in the middle (the index's key looks at a few ends) get their own, and
    each finds its own pairs in reach, as every edge's distance does."""
    rng = np.random.default_rng(4)
    n = 12
    i, j = (e[:40] for e in np.triu_indices(n, 1))     # 40 of the 66 pairs
    pos = np.column_stack([2 * np.arange(n), 2 * np.arange(n) + 1])
    X = rng.uniform(0.0, 3.0, 2 * n)
    a = PairPruner(i, j, np.full(i.size, 1.0), pos)
    b = PairPruner(i.copy(), j.copy(), np.full(i.size, 2.0), pos)
    assert a.index is b.index and isinstance(a.index, PairIndex)
    ci, cj = i.copy(), j.copy()
    ci[20], cj[20] = 8, 11                  # a middle edge for another (not among the 40)
    c = PairPruner(ci, cj, np.full(ci.size, 2.0), pos)
    assert c.index is not a.index and c.n_edges == i.size
    for p, edges_i, edges_j, r in ((a, i, j, 1.0), (b, i, j, 2.0), (c, ci, cj, 2.0)):
        d = np.hypot(X[2 * edges_i] - X[2 * edges_j], X[2 * edges_i + 1] - X[2 * edges_j + 1])
        want = np.flatnonzero(d <= r)
        assert want.size and np.array_equal(p.within(X, r, tree=True), want)
