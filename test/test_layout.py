"""The compiled row layout against an independent dense reference built here, on every
registered constraint family and every model, centralized and leader-follower, both modes;
and the follower's float fill against the layout's bulk fill on the same cases."""
import itertools
import math

import numpy as np
import pytest

from coord_ros.core.constraints import REGISTRY as CONSTRAINTS
from coord_ros.core.errors import CoordError
from coord_ros.core.layout import RowLayout
from coord_ros.core.leader_follower import make_follower_step
from coord_ros.core.models import make_model, REGISTRY as MODELS, Unicycle
from coord_ros.core.motion import MotionOptions, MotionProgram
from coord_ros.core.qp import QP, solve
from coord_ros.core.task import LEADER_FOLLOWER, Task, UNDIRECTED, Vehicle

MODEL_PARAMS = {
    'unicycle': {}, 'constant_speed': {'speed': 0.7}, 'car': {'wheelbase': 0.6},
    'single_integrator': {},
    'generic': {'states': ['x', 'y', 'theta'], 'inputs': ['surge', 'yaw'],
                'drift': ['0.2', '0.1*sin(theta)', '0'],
                'fields': [['cos(theta)', '0'], ['sin(theta)', '0'], ['0', '1']]},
}
PARAMS = {
    'distance': {'distance': 1.3}, 'distance_band': {'lower': 0.4, 'upper': 3.0},
    'separation': {'distance': 0.3}, 'heading': {'offset': 0.2},
    'heading_band': {'lower': -0.9, 'upper': 0.8}, 'bearing': {'lower': -1.2, 'upper': 1.1},
    'visibility': {'angle': 1.0}, 'relative_position': {'offset': ['0.5*sin(t)', '-1']},
    'expression': {'expr': '(x_i - x_j)**2 + 0.3*sin(theta_i) + t - 9'},
    'state_band': {'state': 'x', 'lower': -5.0, 'upper': 5.0},
}


def assert_registries_covered():
    assert set(PARAMS) | {'reference'} == set(CONSTRAINTS), 'a family has no case here'
    assert set(MODEL_PARAMS) == set(MODELS), 'a model has no case here'


def random_state(model, rng):
    p = rng.uniform(-2, 2, model.n_states)
    if 'phi' in model.state_names:
        p[model.index('phi')] = rng.uniform(-0.5, 0.5)
    return p


def make_constraint(ctype, kind_model, lead_model, rng):
    """A constraint of ``ctype`` between ('a' leader, 'b' follower), or on 'b'."""
    cls = CONSTRAINTS[ctype]
    if ctype == 'reference':
        name = kind_model.input_names[0]
        return cls('ref', ('b',), (kind_model,), {name: '0.3 + 0.1*t'})
    params = dict(PARAMS[ctype])
    if ctype == 'expression':
        if not kind_model.has_states('theta'):
            params['expr'] = '(x_i - x_j)**2 + 0.3*y_i + t - 9'
        return cls('e', ('a', 'b'), (lead_model, kind_model), **params)
    if ctype == 'state_band':
        return cls('s', ('b',), (kind_model,), **params)
    # visibility/bearing: observer 'b' keeps target 'a' in view
    return cls('c', ('a', 'b'), (lead_model, kind_model), **params)


def reference_qp(task, decide, known_vel, states, t, options, nominal):
    """The motion QP written out densely from each constraint's scalar evaluate (the
    module docstring of coord_ros.core.motion), independent of the layout."""
    cols, off = {}, 0
    for v in decide:
        m = task.by_id[v].model.n_inputs
        cols[v] = slice(off, off + m)
        off += m
    n = off
    fields = {v: task.by_id[v].model.vector_fields(states[v]) for v in decide}
    H = np.zeros((n, n)) + options.regularization * np.eye(n)
    f = np.zeros(n)
    for v in decide:
        f0, F = fields[v]
        H[cols[v], cols[v]] += F.T @ F
        f[cols[v]] = F.T @ (f0 - nominal[v])
    eq, ineq = [], []
    for c in task.constraints:
        ev = c.evaluate(*[states[v] for v in c.vehicles], t=t) if len(c.vehicles) == 2 else \
            c.evaluate(states[c.vehicles[0]], None, t)
        for k in range(c.n_rows):
            row = np.zeros(n)
            const = ev.dt[k]
            for v, jac in zip(c.vehicles, (ev.jac_i, ev.jac_j)):
                J = np.asarray(jac[k], dtype=float)
                if v in fields:
                    f0, F = fields[v]
                    row[cols[v]] += J @ F
                    const += J @ f0
                else:
                    const += J @ known_vel[v]
            value = ev.value[k]
            if c.kind == 'equality':
                gain = options.drift_gain if c.order == 0 else 0.0
                eq.append((c.row_names[k], row, -const - gain * value))
            elif options.mode == 'barrier':
                ineq.append((c.row_names[k], row,
                             -const - options.alpha * (value + options.margin), value))
            elif value >= -options.active_tol:
                ineq.append((c.row_names[k], row, -const, value))
    lb = np.concatenate([task.by_id[v].input_lower for v in decide])
    ub = np.concatenate([task.by_id[v].input_upper for v in decide])
    A = np.array([r for _, r, _ in eq]).reshape(-1, n)
    G = np.array([r for _, r, _, _ in ineq]).reshape(-1, n)
    qp = QP(H, f, A, np.array([b for *_, b in eq]), G,
            np.array([h for _, _, h, _ in ineq]), lb, ub)
    return qp, tuple(nm for nm, *_ in eq), tuple(nm for nm, *_ in ineq)


def cases():
    for ctype, mkind, graph, mode in itertools.product(
            sorted(CONSTRAINTS), sorted(MODELS), (UNDIRECTED, LEADER_FOLLOWER),
            ('barrier', 'nagumo')):
        yield pytest.param(ctype, mkind, graph, mode, id=f'{ctype}-{mkind}-{graph}-{mode}')


def build_case(ctype, mkind, graph, seed):
    rng = np.random.default_rng(seed)
    model = make_model(mkind, **MODEL_PARAMS[mkind])
    lead = Unicycle()
    try:
        c = make_constraint(ctype, model, lead, rng)
    except CoordError:
        pytest.skip(f'{ctype} needs states a {mkind} does not have')
    leader = 'a' if graph == LEADER_FOLLOWER else None
    vehicles = [Vehicle('a', lead, tuple(random_state(lead, rng)), (-2, -3), (2, 3)),
                Vehicle('b', model, tuple(random_state(model, rng)),
                        tuple([-4.0] * model.n_inputs), tuple([4.0] * model.n_inputs),
                        leader=leader)]
    task = Task(vehicles, [c], graph)
    states = task.split(task.initial_state())
    return task, states, rng


@pytest.mark.parametrize('ctype,mkind,graph,mode', list(cases()))
def test_layout_motion_matches_dense_reference(ctype, mkind, graph, mode):
    assert_registries_covered()
    for seed in range(4):
        task, states, rng = build_case(ctype, mkind, graph, seed)
        options = MotionOptions(mode=mode, active_tol=0.5, margin=0.01, prune=False)
        decide = ('a', 'b') if graph == UNDIRECTED else ('b',)
        known = () if graph == UNDIRECTED else ('a',)
        known_vel = {'a': Unicycle().velocity(states['a'], rng.uniform(-1, 1, 2))}
        nominal = {v: rng.uniform(-1, 1, task.by_id[v].model.n_states) for v in decide}
        t = float(rng.uniform(0, 3))
        ref, eq_names, ineq_names = reference_qp(task, decide, known_vel, states, t, options,
                                                 nominal)
        for sparse in (False, True):
            program = MotionProgram(task, decide, task.constraints, options, known,
                                    sparse=sparse)
            lay = program.layout
            X = lay.stack(states)
            nom = np.concatenate([nominal[v] for v in decide])
            kv = known_vel['a'] if known else None
            problem = program.build(X, t, nom, kv)
            qp = problem.qp
            dense = (lambda M: M.toarray() if hasattr(M, 'toarray') else np.asarray(M))
            assert problem.eq_names == eq_names and problem.ineq_names == ineq_names
            for name in ('H', 'A', 'G'):
                np.testing.assert_allclose(dense(getattr(qp, name)), getattr(ref, name),
                                           atol=1e-10, err_msg=name)
            for name in ('f', 'b', 'h', 'lb', 'ub'):
                np.testing.assert_allclose(getattr(qp, name), getattr(ref, name),
                                           atol=1e-10, err_msg=name)
            motion = program.step(X, t, nom, kv)
            assert motion.imposed == ineq_names
            sol = solve(ref, 'daqp')
            if sol.found:
                assert motion.status == 'optimal'
                np.testing.assert_allclose(motion.inputs, sol.x, atol=1e-6)
                vel = np.concatenate([task.by_id[v].model.velocity(
                    states[v], motion.input_of(v)) for v in decide])
                np.testing.assert_allclose(motion.velocities, vel, atol=1e-9)
                res = float(np.max(np.abs(ref.A @ motion.inputs - ref.b))) if ref.b.size \
                    else 0.0
                assert motion.equality_residual == pytest.approx(res, abs=1e-9)
            else:
                assert motion.status in ('relaxed', 'degraded', 'failed')
                assert np.all(np.isfinite(motion.inputs))


@pytest.mark.parametrize('ctype,mkind,mode', [
    (c, m, mode) for c, m, g, mode in itertools.product(
        sorted(CONSTRAINTS), sorted(MODELS), (LEADER_FOLLOWER,), ('barrier', 'nagumo'))])
def test_follower_float_fill_equals_bulk_fill(ctype, mkind, mode):
    """The follower's hot path (floats, DAQP direct) and the layout's bulk path give the same
    whole Motion (status, inputs, velocities, imposed rows, residual units)."""
    for seed in range(6):
        task, states, rng = build_case(ctype, mkind, LEADER_FOLLOWER, seed)
        options = MotionOptions(mode=mode, active_tol=0.5, margin=0.01, prune=False)
        step = make_follower_step(task, 'b', options)
        lv = Unicycle().velocity(states['a'], rng.uniform(-1, 1, 2))
        t = float(rng.uniform(0, 3))
        fast = step(states, lv, t)
        nom = step.nominal(states['b'], states['a'], lv, t)
        slow = step.bulk(states, lv, t, nom)
        assert fast.status == slow.status
        assert fast.imposed == slow.imposed
        assert fast.vehicles == slow.vehicles and fast.columns == slow.columns
        np.testing.assert_allclose(fast.inputs, slow.inputs, atol=1e-6)
        np.testing.assert_allclose(fast.velocities, slow.velocities, atol=1e-6)
        assert fast.equality_residual == pytest.approx(slow.equality_residual, abs=1e-7)
        assert set(fast.slack) == set(slow.slack)


@pytest.mark.parametrize('ctype', sorted(CONSTRAINTS))
def test_batch_kernels_equal_scalar_evaluate(ctype):
    """Each family's bulk kernel gives its scalar ``evaluate``'s rows on many edges at once,
    and its values alone (``kernel.values``, where it has them) the same values."""
    rng = np.random.default_rng(3)
    for mkind in sorted(MODELS):
        model = make_model(mkind, **MODEL_PARAMS[mkind])
        try:
            members = [make_constraint(ctype, model, Unicycle(), rng) for _ in range(5)]
        except CoordError:
            continue
        kernel = type(members[0]).compile_batch(members)
        Xi = np.array([random_state(members[0].models[0], rng) for _ in members])
        unary = len(members[0].vehicles) == 1
        Xj = None if unary else np.array([random_state(model, rng) for _ in members])
        for t in (0.0, 1.7):
            b = kernel(Xi, Xj, t)
            if hasattr(kernel, 'values'):       # the values alone, from a stacked state
                X = np.concatenate([Xj.reshape(-1), Xi.reshape(-1)])
                start_j = Xj.shape[1] * np.arange(len(Xj))
                start_i = Xj.size + Xi.shape[1] * np.arange(len(Xi))
                assert np.array_equal(kernel.values(X, start_i, start_j, t), b.value)
            for e, c in enumerate(members):
                ev = c.evaluate(Xi[e], None if unary else Xj[e], t)
                np.testing.assert_allclose(b.value[e], ev.value, atol=1e-12)
                np.testing.assert_allclose(b.jac_i[e], ev.jac_i, atol=1e-12)
                np.testing.assert_allclose(b.dt[e], ev.dt, atol=1e-12)
                if not unary:
                    np.testing.assert_allclose(b.jac_j[e], ev.jac_j, atol=1e-12)


@pytest.mark.parametrize('mkind', sorted(MODELS))
def test_batch_vector_fields_equal_scalar(mkind):
    rng = np.random.default_rng(5)
    model = make_model(mkind, **MODEL_PARAMS[mkind])
    X = np.array([random_state(model, rng) for _ in range(7)])
    f0, F = model.vector_fields_batch(X)
    for k, p in enumerate(X):
        a, B = model.vector_fields(p)
        np.testing.assert_allclose(f0[k], a, atol=1e-14)
        np.testing.assert_allclose(F[k], B, atol=1e-14)


def test_layout_values_and_rates_in_task_order():
    """``record`` returns values in ``task.row_names()`` order and velocity-level rows as the
    tracking residual of the given velocity."""
    rng = np.random.default_rng(0)
    um = Unicycle()
    vehicles = [Vehicle(f'v{k}', um, tuple(random_state(um, rng))) for k in range(4)]
    from coord_ros.core.constraints import DistanceBand, Heading, InputReference
    cons = [DistanceBand('b01', ('v0', 'v1'), (um, um), 0.1, 9.0),
            Heading('h12', ('v1', 'v2'), (um, um), 0.1),
            InputReference('r3', ('v3',), (um,), {'v': '1 + t'}),
            DistanceBand('b23', ('v2', 'v3'), (um, um), 0.1, 9.0)]
    task = Task(vehicles, cons)
    lay = RowLayout(task, inputs=False)
    P = task.initial_state()
    V = np.concatenate([um.velocity(P[3 * k:3 * k + 3], [0.5 + k, 0.2]) for k in range(4)])
    out = lay.record(P, V, 0.5)
    assert lay.report_names == task.row_names()
    states = task.split(P)
    expected = []
    for c in cons:
        if c.order == 0:
            expected.extend(task.evaluate_states(c, states, 0.5).value)
        else:
            expected.extend(c.rate(states['v3'], V[9:12], t=0.5))
    np.testing.assert_allclose(out, expected, atol=1e-12)
    assert out[3] == pytest.approx((0.5 + 3) - 1.5)      # v3 drives at 3.5 against 1 + t
    assert math.isfinite(out[3])


@pytest.mark.parametrize('ctype,mkind', list(itertools.product(sorted(CONSTRAINTS),
                                                               sorted(MODELS))))
def test_record_float_loop_equals_bulk(ctype, mkind):
    """The simulator's and monitor's record: the float loop and the numpy kernels agree."""
    for seed in range(3):
        task, states, rng = build_case(ctype, mkind, UNDIRECTED, seed)
        lay = RowLayout(task, inputs=False)
        X = lay.stack(states)
        V = rng.uniform(-1, 1, X.size)
        for vel in (V, None):
            fast, bulk = lay.record(X, vel, 0.7, bulk=False), lay.record(X, vel, 0.7, bulk=True)
            np.testing.assert_allclose(fast, bulk, atol=1e-12)
            assert np.array_equal(np.isnan(fast), np.isnan(bulk))


@pytest.mark.parametrize('mkind', ['unicycle', 'car', 'single_integrator', 'generic'])
@pytest.mark.parametrize('bound', [10.0, 0.1])
def test_follower_unique_motion_equals_bulk(mkind, bound):
    """A root whose references fix every input (the paper's leader): the float path solves
    the square system; with a bound that forbids it, both paths relax the same way."""
    model = make_model(mkind, **MODEL_PARAMS[mkind])
    rng = np.random.default_rng(7)
    refs = {name: f'{0.3 + 0.1 * k} + 0.2*sin(t)' for k, name in enumerate(model.input_names)}
    ref = CONSTRAINTS['reference']('ref', ('b',), (model,), refs)
    m = model.n_inputs
    task = Task([Vehicle('b', model, tuple(random_state(model, rng)), (-bound,) * m,
                         (bound,) * m)], [ref], LEADER_FOLLOWER)
    step = make_follower_step(task, 'b', MotionOptions())
    states = task.split(task.initial_state())
    fast = step(states, None, 0.4)
    slow = step.bulk(states, None, 0.4, step.nominal(states['b'], None, None, 0.4))
    assert fast.status == slow.status
    np.testing.assert_allclose(fast.inputs, slow.inputs, atol=1e-6)
    if bound > 1:
        assert fast.solver == 'unique' and fast.status == 'optimal'
        np.testing.assert_allclose(fast.inputs, [0.3 + 0.1 * k + 0.2 * np.sin(0.4)
                                                 for k in range(m)], atol=1e-9)
    else:
        assert fast.status == 'degraded'


@pytest.mark.parametrize('mkind', sorted(MODELS))
def test_batch_velocity_equals_scalar(mkind):
    rng = np.random.default_rng(9)
    model = make_model(mkind, **MODEL_PARAMS[mkind])
    X = np.array([random_state(model, rng) for _ in range(6)])
    U = rng.uniform(-1, 1, (6, model.n_inputs))
    V = model.velocity_batch(X, U)
    for k in range(6):
        np.testing.assert_allclose(V[k], model.velocity(X[k], U[k]), atol=1e-14)
