"""The distributed filter: every vehicle its own QP, solved in bulk."""
from pathlib import Path
import sys

import numpy as np
import pytest
import yaml

from coord_ros.core.controller import make_controller
from coord_ros.core.distributed import DistributedController
from coord_ros.core.errors import CoordError, ScenarioError
from coord_ros.core.motion import MotionOptions
from coord_ros.core.qp import QP, solve
from coord_ros.core.qp.batch import solve_batch
from coord_ros.core.scenario import load_scenario, parse_scenario
from coord_ros.core.simulation import Simulator
sys.path.insert(0, str(Path(__file__).parents[1] / 'bench'))
from fleet import crowd  # noqa: E402
from helpers import each_vehicle_equals_bulk, random_small_qps, sparse_rows  # noqa: E402

SCEN = Path(__file__).parents[1] / 'config' / 'scenarios'


@pytest.mark.parametrize('m', [1, 2])
def test_the_bulk_solver_equals_daqp_on_many_small_qps(m):
    """1,000 random QPs of ``m`` variables and 0-9 rows (padding rows all zero), many with
    active rows: the bulk enumeration's solutions equal DAQP's to 1e-9; the infeasible ones
    are reported, and DAQP finds none for them either."""
    rng = np.random.default_rng(m)
    N, K = 1000, 9
    H, f, G, h = random_small_qps(rng, N, K, m)
    rows = rng.integers(0, K + 1, N)
    for n in range(N):
        G[n, rows[n]:] = 0.0
        h[n, rows[n]:] = 1.0
    u, found = solve_batch(H, f, G, h)
    active = 0
    for n in range(N):
        sol = solve(QP(H[n], f[n], np.zeros((0, m)), np.zeros(0), G[n], h[n],
                       np.full(m, -np.inf), np.full(m, np.inf)), 'daqp')
        assert bool(sol.found) == bool(found[n]), n
        if found[n]:
            np.testing.assert_allclose(u[n], sol.x, atol=1e-9, rtol=0, err_msg=str(n))
            active += int(np.any(np.abs(G[n] @ u[n] - h[n]) < 1e-9))
    assert active > 100 and found.sum() > 500 and (~found).sum() > 10


def padded_qps(seed, m, N=4000, K=14):
    """``(rng, (H, f, G, h))``: ``N`` random problems of ``m`` variables and ``K`` rows,
    some of each problem's rows (anywhere among them) padding, all zero."""
    rng = np.random.default_rng(seed)
    H, f, G, h = random_small_qps(rng, N, K, m)
    for n in range(N):
        pad = rng.choice(K, size=int(rng.integers(0, K + 1)), replace=False)
        G[n, pad], h[n, pad] = 0.0, 1.0
    return rng, (H, f, G, h)


@pytest.mark.parametrize('m', [1, 2])
def test_the_solver_in_rounds_equals_every_candidate_at_once(m):
    """4,000 random problems of 0-14 real rows with padding rows anywhere among them: the
    rounds (unconstrained, one row, the vertices of a broken row) give the enumeration's
    answer exactly, and say infeasible where it does."""
    from coord_ros.core.qp.batch import enumerate_batch
    _, (H, f, G, h) = padded_qps(10 + m, m)
    (u, found), (ref, ref_found) = solve_batch(H, f, G, h), enumerate_batch(H, f, G, h)
    np.testing.assert_array_equal(found, ref_found)
    np.testing.assert_allclose(u[found], ref[found], atol=1e-12, rtol=0)
    assert 0.3 < found.mean() < 0.9


@pytest.mark.parametrize('m', [1, 2])
def test_a_warm_start_gives_the_answer_of_every_candidate_at_once(m):
    """4,000 random problems (padding rows anywhere), then each moved a little as the next
    step moves it: warm-started from the rows that were active, and from rows drawn at
    random (wrong ones among them), the answers and the infeasible ones are the
    enumeration's; the warm rows alone solve most of the moved problems."""
    from coord_ros.core.qp.batch import _inverse, _warm, enumerate_batch
    rng, (H, f, G, h) = padded_qps(20 + m, m)
    N, K = G.shape[:2]
    u, found, act = solve_batch(H, f, G, h, active=True)
    ref, ref_found = enumerate_batch(H, f, G, h)
    np.testing.assert_array_equal(found, ref_found)
    np.testing.assert_allclose(u[found], ref[found], atol=1e-12, rtol=0)
    assert (act[found, 0] >= 0).mean() > 0.3 and (act[~found] < 0).all()
    n, k = np.nonzero(act >= 0)                 # the rows named are the active ones
    slack = np.einsum('nm,nm->n', G[n, act[n, k]], u[n]) - h[n, act[n, k]]
    assert np.abs(slack).max() < 1e-9
    if m == 1:
        assert (act[:, 1] < 0).all()
    f2 = f + rng.normal(size=f.shape) * 1e-3
    h2 = h + np.where(G.any(axis=2), rng.normal(size=h.shape) * 1e-3, 0.0)
    ref, ref_found = enumerate_batch(H, f2, G, h2)
    drawn = rng.integers(-1, K, size=(N, 2))
    for warm in (act, drawn):
        u2, found2 = solve_batch(H, f2, G, h2, warm=warm)
        np.testing.assert_array_equal(found2, ref_found)
        np.testing.assert_allclose(u2[found2], ref[found2], atol=1e-12, rtol=0)
    Hinv = _inverse(H)
    u0 = -np.einsum('nij,nj->ni', Hinv, f2)
    hit = _warm(H, f2, G, h2, Hinv, u0, act, np.ones(N, dtype=bool), np.zeros((N, m)))
    assert hit.sum() > 0.8 * (act[:, 0] >= 0).sum()


def test_the_kkt_residual_by_blocks_equals_one_nnls():
    """The balance test of a held group, split into the blocks of inputs its rows couple,
    equals one NNLS over the whole group (random block patterns, 400 cases)."""
    from scipy.optimize import nnls
    from coord_ros.core.deadlock import kkt_residual
    rng = np.random.default_rng(5)
    for _ in range(400):
        R, C = int(rng.integers(1, 12)), int(rng.integers(1, 10))
        G = sparse_rows(rng, R, C, fewest=1)
        f = rng.normal(size=C)
        _, res = nnls(G.T, -f)
        assert kkt_residual(G, f, np.arange(R), np.arange(C)) == pytest.approx(
            res / np.linalg.norm(f), abs=1e-9)


def cone_cases(rng, n, K, c):
    """``n`` NNLS problems of ``c`` columns and up to ``K`` rows, the hard ones among them:
    rows repeated, collinear, opposite (a line, a half-plane), all zero, and pulls on a
    row's ray, at the origin or along an axis."""
    A = rng.normal(size=(n, K, c))
    p = rng.normal(size=(n, c))
    for k in range(n):
        kind = k % 8
        if K < (2 if kind in (1, 2) else 1) and kind != 4:
            continue
        if kind == 1:                                    # a repeated, scaled row
            A[k, 1] = 2.5 * A[k, 0]
        elif kind == 2:                                  # opposite rows: a line
            A[k, 1] = -0.7 * A[k, 0]
        elif kind == 3:                                  # the pull on a row's ray
            p[k] = 1.3 * A[k, 0]
        elif kind == 4:                                  # the pull at the origin
            p[k] = 0.0
        elif kind == 5:                                  # rows that are zero (padding)
            A[k, int(rng.integers(1, K + 1)):] = 0.0
        elif kind == 6 and c == 2:                       # rows along one axis
            A[k, :, 1] = 0.0
            p[k, 0] = 0.0
        elif kind == 7:                                  # few rows against the pull
            A[k] = -np.abs(A[k]) * np.sign(p[k])
    return A, p


@pytest.mark.parametrize('c', [1, 2])
def test_the_closed_form_cone_distance_equals_nnls(c):
    """The bulk closed form of a one- or two-input block's balance fit equals scipy's NNLS on
    4,000 problems of 0-7 rows, the degenerate ones included (to 1e-10), and a held group
    of such blocks with larger ones beside them gives the NNLS of the whole group."""
    from scipy.optimize import nnls
    from coord_ros.core.deadlock import kkt_residual
    from coord_ros.core.planar_cone import cone_distances
    rng = np.random.default_rng(10 + c)
    for K in range(8):
        A, p = cone_cases(rng, 500, K, c)
        d = cone_distances(A, p)
        ref = np.array([nnls(A[k].T, p[k])[1] if K else np.linalg.norm(p[k])
                        for k in range(len(p))])
        np.testing.assert_allclose(d, ref, atol=1e-10, rtol=0)
        assert (d < 1e-12).mean() > 0.05 and (d > 1e-3).mean() > 0.05   # both kinds met
    for _ in range(100):               # a group: blocks of one, two and three inputs
        blocks = [cone_cases(rng, 1, int(rng.integers(1, 6)), int(rng.integers(1, 4)))
                  for _ in range(int(rng.integers(1, 8)))]
        R = sum(a.shape[1] for a, _ in blocks)
        C = sum(a.shape[2] for a, _ in blocks)
        G, pull = np.zeros((R, C)), np.concatenate([q[0] for _, q in blocks])
        r = k = 0
        for a, _ in blocks:
            G[r:r + a.shape[1], k:k + a.shape[2]] = a[0]
            r, k = r + a.shape[1], k + a.shape[2]
        perm_r, perm_c = rng.permutation(R), rng.permutation(C)
        G, pull = G[perm_r][:, perm_c], pull[perm_c]
        norm = np.linalg.norm(pull)
        if norm == 0.0:
            continue
        assert kkt_residual(G, -pull, np.arange(R), np.arange(C)) == pytest.approx(
            nnls(G.T, pull)[1] / norm, abs=1e-9)


def test_every_held_groups_balance_in_one_pass_equals_its_own_nnls():
    """Several held groups at once (disjoint rows and inputs, some rows left out, a group
    whose pull is zero), their matrix dense or sparse: each group's residual from the one
    pass equals one NNLS of that group alone (200 cases)."""
    from scipy.optimize import nnls
    from scipy.sparse import csr_matrix
    from coord_ros.core.deadlock import kkt_residuals
    rng = np.random.default_rng(21)
    for _ in range(200):
        n_groups = int(rng.integers(1, 6))
        sizes = [(int(rng.integers(1, 6)), int(rng.integers(1, 5))) for _ in range(n_groups)]
        R, C = sum(r for r, _ in sizes), sum(c for _, c in sizes)
        G, f = np.zeros((R + 3, C + 2)), rng.normal(size=C + 2)
        col_group = np.zeros(C, dtype=int)
        r = c = 0
        want = []
        for g, (nr, nc) in enumerate(sizes):
            G[r:r + nr, c:c + nc] = sparse_rows(rng, nr, nc, fewest=1)
            if g == 1:
                f[c:c + nc] = 0.0
            col_group[c:c + nc] = g
            pull = -f[c:c + nc]
            norm = np.linalg.norm(pull)
            want.append(nnls(G[r:r + nr, c:c + nc].T, pull)[1] / norm if norm else 0.0)
            r, c = r + nr, c + nc
        G[R:, :] = rng.normal(size=(3, C + 2))            # rows no group takes
        perm, rows = rng.permutation(C), rng.permutation(R)
        for matrix in (G, csr_matrix(G)):           # dense, and as the filters hold it
            got = kkt_residuals(matrix, f, rows, perm, col_group[perm], n_groups)
            np.testing.assert_allclose(got, want, atol=1e-9, rtol=0)


def _distributed(name):
    """A distributed scenario with held groups: the swap of 100 (half unicycles) or the
    shipped doorway (obstacle rows, one-vehicle rows among the pairs)."""
    if name == 'swap100':
        from coord_ros.swarms import antipodal_swap
        doc = antipodal_swap(100, 'mixed', duration=30.0, dt=0.05)
    else:
        doc = yaml.safe_load((SCEN / f'{name}.yaml').read_text())
    doc['controller']['distributed'] = True
    return parse_scenario(doc, name)


@pytest.mark.parametrize('name,steps', [('swap100', 600), ('doorway_six', 900)])
def test_each_vehicles_own_rows_give_the_stacked_matrixs_tight_rows_and_balance(
        name, steps, monkeypatch):
    """The distributed filter hands deadlock detection its rows as :class:`OwnRows` (each
    vehicle's rows on its own inputs, no matrix over all inputs). At every step of the run
    that looks for held groups, the tight rows equal those of the same rows stacked into one
    sparse matrix, and each vehicle's balance, and that of random unions of vehicles (the
    cone fit over whole vehicles), equal :func:`kkt_residuals` of that matrix to 1e-12;
    then the whole run observed through the stacked matrix ends in the same state with the
    same deadlock episodes."""
    from types import SimpleNamespace
    from coord_ros.core import deadlock
    from coord_ros.core.deadlock import kkt_residuals, OwnRows, TIGHT
    rng = np.random.default_rng(3)
    seen = {'calls': 0, 'rows': 0, 'low': 0, 'high': 0}
    observe = deadlock.DeadlockHandler.observe

    def compared(self, t, p_nom, p, problem, u):
        if not callable(problem):
            return observe(self, t, p_nom, p, problem, u)

        def check(due):
            own = problem(due)
            assert isinstance(own, OwnRows)
            G = own.stacked()
            tight = own.tight(u)
            np.testing.assert_array_equal(tight, np.flatnonzero(G @ u - own.h >= -TIGHT))
            crowd = self.crowd
            who = np.flatnonzero(due)
            cols = np.concatenate([crowd.iu[k] + np.arange(crowd.nu[k]) for k in who])
            alone = np.repeat(np.arange(who.size), crowd.nu[who])
            merged = rng.integers(0, max(1, who.size // 3), who.size)[alone]
            for group, n in ((alone, who.size), (merged, int(merged.max()) + 1)):
                # whole vehicles, each in one group: the cone fit's path, not the blocks'
                assert own._whole_vehicles(own._owner_of[cols], cols, group) is not None
                got = own.balance(tight, cols, group, n)
                want = kkt_residuals(G, own.f, tight, cols, group, n)
                np.testing.assert_allclose(got, want, atol=1e-12, rtol=0)
                seen['low'] += int((want < 0.2).sum())
                seen['high'] += int((want > 0.5).sum())
            seen['calls'] += 1
            seen['rows'] += tight.size
            return own
        return observe(self, t, p_nom, p, check, u)

    monkeypatch.setattr(deadlock.DeadlockHandler, 'observe', compared)
    sim = Simulator.from_scenario(_distributed(name))
    rec = sim.run(steps)
    assert isinstance(sim.controller, DistributedController)
    assert seen['calls'] >= 20 and seen['rows'] > 0 and seen['low'] > 0 and seen['high'] > 0
    log = sim.controller.deadlock_log()

    def stacked(self, t, p_nom, p, problem, u):
        if callable(problem):
            own = problem

            def problem(due):
                rows = own(due)
                return SimpleNamespace(qp=SimpleNamespace(G=rows.stacked(), h=rows.h,
                                                          f=rows.f),
                                       ineq_names=rows.ineq_names)
        return observe(self, t, p_nom, p, problem, u)

    monkeypatch.setattr(deadlock.DeadlockHandler, 'observe', stacked)
    sim2 = Simulator.from_scenario(_distributed(name))
    rec2 = sim2.run(steps)
    np.testing.assert_array_equal(rec2.states[:rec2.steps_done], rec.states[:rec.steps_done])
    assert [(d.vehicles, d.rows, d.start, d.end) for d in sim2.controller.deadlock_log()] == [
        (d.vehicles, d.rows, d.start, d.end) for d in log]


@pytest.mark.parametrize('model', ['single_integrator', 'unicycle'])
def test_every_pair_row_holds_when_every_vehicle_keeps_its_half(model):
    """A 36-vehicle crowd driving to random goals for 8 s under the distributed filter: by
    brute force over every pair at every step, none closer than 0.3 m; every step optimal.
    Single integrators get most of the way (median distance to goal at most a third of the
    start; the centralized filter: about the same). Unicycles at this density do not (both
    filters stall part of the crowd: BENCHMARKS.md), so only safety is asserted."""
    task = crowd(36, model, seed=3)
    rec = Simulator(task, MotionOptions(distributed=True), 0.02).run(400)
    assert isinstance(Simulator(task, MotionOptions(distributed=True), 0.02).controller,
                      DistributedController)
    n = len(task.ids)
    xy = rec.states[:rec.steps_done].reshape(rec.steps_done, n, -1)[:, :, :2]
    i, j = np.triu_indices(n, 1)
    d = np.hypot(*(xy[:, i] - xy[:, j]).transpose(2, 0, 1))
    assert d.min() >= 0.3 - 1e-9
    assert np.all(rec.status[:rec.steps_done] == 0)
    if model == 'single_integrator':
        goals = np.array([v.nominal['goal'] for v in task.vehicles])
        start = np.hypot(*(xy[0] - goals).T)
        end = np.hypot(*(xy[-1] - goals).T)
        assert np.median(end) <= np.median(start) / 3


def test_the_halves_sum_to_the_centralized_rows():
    """Each vehicle's kept rows are the halves of the centralized QP's pair rows: summing the
    two halves of each pair (their input rows side by side) gives the centralized row."""
    task = crowd(30, 'unicycle', seed=4)
    P = task.initial_state()
    dist = DistributedController(task, MotionOptions(distributed=True))
    lay = dist.layout
    f0, F = lay.fields(P)
    owner, A, rhs, ids = dist._rows(P, 0.0, f0.copy(), F.copy())
    from coord_ros.core.motion import MotionProgram
    central = MotionProgram(task, task.ids, options=MotionOptions(decompose=False))
    problem = central.build(P, 0.0, np.zeros(task.n_states))
    dense = (lambda M: M.toarray() if hasattr(M, 'toarray') else np.asarray(M))
    G, h = dense(problem.qp.G), problem.qp.h
    row_of = {name: k for k, name in enumerate(problem.ineq_names)}
    assert ids.size == 2 * len(row_of)            # two halves of every pair row in reach
    for r in np.unique(ids):
        halves = np.flatnonzero(ids == r)
        assert halves.size == 2
        g = np.zeros(task.n_inputs)
        for k in halves:
            s = owner[k]
            g[lay.input_offset[s]:lay.input_offset[s] + lay.n_slot_inputs[s]] += \
                A[k, :lay.n_slot_inputs[s]]
        k = row_of[lay.names[r]]
        np.testing.assert_allclose(g, G[k], atol=1e-12)
        assert rhs[halves].sum() == pytest.approx(h[k], abs=1e-12)


def test_an_undirected_equality_needs_the_coordinator():
    raw = yaml.safe_load((SCEN / 'swap_twenty.yaml').read_text())
    raw['controller']['distributed'] = True
    scenario = parse_scenario(raw, 'swap.yaml')
    assert isinstance(make_controller(scenario.task, scenario.options), DistributedController)
    a, b = raw['vehicles'][0]['initial'], raw['vehicles'][1]['initial']
    raw['constraints'].append({'type': 'distance', 'between': ['u00', 'u01'],
                               'distance': float(np.hypot(a[0] - b[0], a[1] - b[1]))})
    with pytest.raises(ScenarioError, match='controller.distributed.*centralized coordinator'):
        parse_scenario(raw, 'swap.yaml')
    raw['controller']['distributed'] = False
    task = parse_scenario(raw, 'swap.yaml').task           # the coordinator takes it
    with pytest.raises(CoordError, match='distance_u00_u01 is an equality.*coordinator'):
        DistributedController(task, MotionOptions(distributed=True))
    tree = load_scenario(SCEN / 'three_unicycles_leader_follower.yaml')
    with pytest.raises(CoordError, match='leader-follower tree'):
        DistributedController(tree.task, MotionOptions(distributed=True))
    raw = yaml.safe_load((SCEN / 'three_unicycles_leader_follower.yaml').read_text())
    raw.setdefault('controller', {})['distributed'] = True
    with pytest.raises(ScenarioError, match='controller.distributed.*leader-follower tree'):
        parse_scenario(raw, 'tree.yaml')


def test_distributed_swap_twenty_keeps_every_pair_and_arrives():
    """The shipped 20-unicycle swap with ``distributed: true``: every pair apart at every
    step, and every vehicle at its goal (within the scenario's 0.05 m) after 20 s. Slower
    than the centralized filter (every goal by 16.4 s here against 9.2 s: each side keeps
    half of a pair's allowance), so the scenario's own 16 s are not enough; deadlock
    handling runs on the distributed steps as on the centralized ones."""
    raw = yaml.safe_load((SCEN / 'swap_twenty.yaml').read_text())
    raw['controller']['distributed'] = True
    scenario = parse_scenario(raw, 'swap.yaml')
    sim = Simulator.from_scenario(scenario)
    rec = sim.run(int(round(20.0 / scenario.dt)))
    n = len(scenario.task.ids)
    xy = rec.states[:rec.steps_done].reshape(rec.steps_done, n, -1)[:, :, :2]
    i, j = np.triu_indices(n, 1)
    assert np.hypot(*(xy[:, i] - xy[:, j]).transpose(2, 0, 1)).min() >= 0.3 - 1e-9
    goals = np.array([v.nominal['goal'] for v in scenario.task.vehicles])
    assert np.hypot(*(xy[-1] - goals).T).max() <= scenario.goal_tolerance


def test_a_vehicle_whose_halves_cannot_hold_is_relaxed_alone_within_its_limits():
    """Two single integrators already inside their separation (0.2 m apart, 0.5 required) with
    speed limits too tight to restore it at the barrier's rate: each is ``relaxed`` (with a
    reason), its inputs stay within its limits and push it away from the other; a third,
    far away, keeps its optimal nominal motion."""
    from coord_ros.core.constraints import Separation
    from coord_ros.core.models import SingleIntegrator
    from coord_ros.core.task import Task, UNDIRECTED, Vehicle
    m = SingleIntegrator()
    vs = [Vehicle('a', m, (0.0, 0.0), (-0.05, -0.05), (0.05, 0.05)),
          Vehicle('b', m, (0.2, 0.0), (-0.05, -0.05), (0.05, 0.05)),
          Vehicle('c', m, (9.0, 9.0), (-1.0, -1.0), (1.0, 1.0))]
    task = Task(vs, [Separation('s_ab', ('a', 'b'), (m, m), 0.5),
                     Separation('s_ac', ('a', 'c'), (m, m), 0.5)], UNDIRECTED)
    ctl = DistributedController(task, MotionOptions(distributed=True))
    step = ctl.step(task.initial_state(), 0.0, nominal=np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.4]))
    assert step.status == ('relaxed', 'relaxed', 'optimal')
    assert set(step.reasons) == {'a', 'b'}
    u = step.inputs
    assert np.all(np.abs(u[:4]) <= 0.05 + 1e-9)
    assert u[0] < -0.04 and u[2] > 0.04              # a moves left, b right: apart
    np.testing.assert_allclose(u[4:], [0.3, 0.4], atol=1e-6)


def test_each_vehicles_own_controller_gives_the_bulk_step_at_every_step():
    """What a vehicle's own controller node runs (:class:`VehicleController`: its local task
    alone) equals the bulk distributed step for that vehicle, at every step of the shipped
    16-vehicle mixed swap (unicycles and single integrators, deadlock resolution turning
    nominals in the crowd), to 1e-9, for two vehicles of each model; and the run keeps every
    pair apart."""
    from coord_ros.core.distributed import listen_floor, local_task, VehicleController
    scenario = load_scenario(SCEN / 'swap_sixteen_mixed.yaml')
    task = scenario.task
    assert isinstance(make_controller(task, scenario.options), DistributedController)
    steps = int(round(9.0 / scenario.dt))
    rec = Simulator.from_scenario(scenario).run(steps)
    own = {vid: VehicleController(task, vid, scenario.options)       # two of each model
           for vid in ('u00', 's01', 'u08', 's09')}
    for vid, ctl in own.items():
        assert ctl.task.ids == task.ids and len(ctl.task.constraints) == len(task.ids) - 1
        assert np.isfinite(listen_floor(task, vid, scenario.options))
    turned = []
    each_vehicle_equals_bulk(task, scenario.options, rec, own, lambda k, t: turned.append(
        own['u00'].controller.deadlock.beta[0] > 0.01))
    assert sum(turned) > 50              # the resolution acted on u00 for a while
    n = len(task.ids)
    xy = np.stack([rec.states[:rec.steps_done, task.state_slices[v]][:, :2]
                   for v in task.ids], axis=1)
    i, j = np.triu_indices(n, 1)
    assert np.hypot(*(xy[:, i] - xy[:, j]).transpose(2, 0, 1)).min() >= 0.3 - 1e-9
    sub = local_task(task, 's01')
    assert all('s01' in c.vehicles for c in sub.constraints)
    with pytest.raises(CoordError, match="'nobody' is not in the task"):
        local_task(task, 'nobody')


def test_listening_hears_every_partner_that_can_bind_before_it_is_needed():
    """Neighbour discovery by speed bounds (:mod:`coord_ros.core.listening`) along the
    16-vehicle swap, for every vehicle with a listen radius just above its rows' reach: a
    partner within the radius is always needed (its lower distance bound is sound), a needed
    partner was already heard (subscribed ``lead`` seconds ahead, with the partner heard only
    while subscribed), and far partners are dropped."""
    from coord_ros.core.distributed import listen_floor
    from coord_ros.core.listening import listening, lower_distance
    from coord_ros.core.pruning import speed_bound
    scenario = load_scenario(SCEN / 'swap_sixteen_mixed.yaml')
    task = scenario.task
    rec = Simulator.from_scenario(scenario).run(int(round(12.0 / scenario.dt)))
    xy = np.stack([rec.states[:rec.steps_done, task.state_slices[v]][:, :2]
                   for v in task.ids], axis=1)                       # (K, N, 2)
    speed = np.array([speed_bound(v) for v in task.vehicles])
    n, dropped = len(task.ids), 0
    for i, vid in enumerate(task.ids):
        others = np.array([k for k in range(n) if k != i])
        radius = listen_floor(task, vid, scenario.options) + 0.2
        heard = np.ones(others.size, dtype=bool)
        last, when = xy[0, others].copy(), np.zeros(others.size)
        for k in range(rec.steps_done):
            t = rec.t[k]
            last[heard], when[heard] = xy[k, others[heard]], t        # heard: fresh states
            need, want = listening(xy[k, i], speed[i], last, t - when, speed[others], radius,
                                   0.5, 1.0, heard)
            true = np.hypot(*(xy[k, others] - xy[k, i]).T)
            assert np.all(lower_distance(xy[k, i], last, t - when, speed[others])
                          <= true + 1e-12)
            assert np.all(need[true <= radius]), (vid, t)
            assert np.all(heard[need]), (vid, t)          # subscribed before it was needed
            heard = want
            dropped = max(dropped, int((~heard).sum()))
    assert dropped >= 5
    need, want = listening(np.zeros(2), 1.0, np.array([[10.0, 0.0]]), np.array([0.0]),
                           np.array([np.inf]), 2.0, 0.5, 1.0, np.array([False]))
    assert need[0] and want[0]               # a partner without a speed bound: always heard


def test_each_vehicles_own_controller_with_a_car_and_a_one_input_vehicle():
    """The same equality with a car (four states) and a constant-speed unicycle (one input)
    in the crowd, so that the vehicles' states and inputs have different widths in the local
    layout's slot order and in the task's."""
    from coord_ros.core.distributed import VehicleController
    raw = yaml.safe_load((SCEN / 'swap_sixteen_mixed.yaml').read_text())
    vs = raw['vehicles']
    vs[1] = {'id': 'c01', 'model': 'car', 'wheelbase': 0.3,
             'initial': vs[1]['initial'][:2] + [3.5, 0.0],
             'limits': {'v': [-0.8, 0.8], 'steer_rate': [-2.0, 2.0]}}
    vs[4] = {'id': 'k04', 'model': 'constant_speed', 'speed': 0.5,
             'initial': vs[4]['initial'], 'limits': {'omega': [-2.0, 2.0]}}
    scenario = parse_scenario(raw, 'mixed.yaml')
    task = scenario.task
    rec = Simulator.from_scenario(scenario).run(150)
    own = {v: VehicleController(task, v, scenario.options) for v in ('c01', 'k04', 's03')}
    assert own['k04'].controller.layout.m_max == 1
    for k in range(rec.steps_done):
        for vid, ctl in own.items():
            np.testing.assert_allclose(ctl.step(rec.states[k], rec.t[k])[0],
                                       rec.inputs[k][task.input_slices[vid]], atol=1e-9,
                                       rtol=0, err_msg=f'{vid} at t = {rec.t[k]}')
