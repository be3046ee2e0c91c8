"""Motion generation: every generated motion keeps the kinematics, the equalities and the
imposed inequalities; solvers agree; no solution is reported, never hidden."""
import math

from hypothesis import assume, given, strategies as st
import numpy as np
import pytest

from coord_ros.core.centralized import CentralizedController
from coord_ros.core.constraints import Distance, DistanceBand, HeadingBand, VisibilityCone
from coord_ros.core.leader_follower import make_follower_step
from coord_ros.core.models import Car, ConstantSpeedUnicycle, Unicycle
from coord_ros.core.motion import build_motion_problem, MotionOptions, solve_motion
from coord_ros.core.qp import available, solve
from coord_ros.core.task import LEADER_FOLLOWER, Task, Vehicle
from helpers import leader_follower_pair

coord = st.floats(-3, 3)
angle = st.floats(-math.pi, math.pi)


def rates(task, c, states, velocities, t):
    ev = task.evaluate_states(c, states, t)
    r = np.asarray(ev.dt, dtype=float).copy()
    for vid, jac in zip(c.vehicles, (ev.jac_i, ev.jac_j)):
        r += np.asarray(jac) @ velocities[vid]
    return r, np.asarray(ev.value)


def assert_motion_keeps_everything(task, states, velocities, motion, options, t):
    for vid, pd in velocities.items():
        omega, tk = task.by_id[vid].model.codistribution(states[vid])
        assert np.allclose(omega @ pd, tk, atol=1e-9), 'kinematics'
    for c in task.constraints:
        if not all(v in velocities for v in c.vehicles):
            continue
        r, g = rates(task, c, states, velocities, t)
        if c.kind == 'equality':
            target = -options.drift_gain * g if c.order == 0 else 0.0
            assert np.allclose(r, target, atol=1e-9), c.name
        elif options.mode == 'barrier':
            assert np.all(r <= -options.alpha * (g + options.margin) + 1e-9), c.name
        else:
            active = g >= -options.active_tol
            assert np.all(r[active] <= 1e-9), c.name


@given(coord, coord, angle, coord, coord, angle, st.floats(-2, 2), st.floats(-2, 2),
       st.sampled_from(['barrier', 'nagumo']))
def test_follower_motion_is_admissible(xl, yl, tl, xf, yf, tf, v, w, mode):
    d = math.hypot(xl - xf, yl - yf)
    assume(0.3 < d)
    task = leader_follower_pair([xl, yl, tl], [xf, yf, tf], lower=0.2, upper=4.0, angle=1.2)
    options = MotionOptions(mode=mode, active_tol=0.05)
    step = make_follower_step(task, 'follower', options)
    states = task.split(task.initial_state())
    lv = Unicycle().velocity(states['leader'], [v, w])
    motion = step(states, lv, 0.0)
    assert np.all(np.isfinite(motion.inputs)) and motion.status in (
        'optimal', 'relaxed', 'degraded')
    assume(motion.found)
    assert_motion_keeps_everything(task, states, {'leader': lv, 'follower': motion.velocities},
                                   motion, options, 0.0)


@given(coord, coord, angle, angle, st.floats(0.5, 2.5), st.sampled_from(['barrier', 'nagumo']))
def test_centralized_motion_is_admissible(x2, y2, t1, t2, d, mode):
    """Unicycle + car with a distance equality (started on it) and a heading band."""
    r = math.hypot(x2, y2)
    assume(r > 0.3)
    p2 = [d * x2 / r, d * y2 / r, t2, 0.1]
    assume(abs(math.remainder(t1 - t2, 2 * math.pi)) < 0.6)
    um, cm = Unicycle(), Car(0.8)
    vehicles = [Vehicle('u', um, (0.0, 0.0, t1), nominal={'v': '1', 'omega': '0.5'}),
                Vehicle('c', cm, tuple(p2), nominal={'v': '1'})]
    task = Task(vehicles, [Distance('d', ('u', 'c'), (um, cm), d),
                           HeadingBand('h', ('u', 'c'), (um, cm), -0.6, 0.6)])
    options = MotionOptions(mode=mode, active_tol=0.05)
    P = task.initial_state()
    motion = CentralizedController(task, options).step(P, 0.0)
    assert np.all(np.isfinite(motion.inputs))
    assume(motion.found)
    states = task.split(P)
    vel = task.split(motion.velocities)
    assert_motion_keeps_everything(task, states, vel, motion, options, 0.0)


def solver_problem():
    task = leader_follower_pair([0.0, 0.0, 0.0], [-1.9, 0.3, -0.2])
    states = task.split(task.initial_state())
    options = MotionOptions()
    nominal = {'follower': np.array([2.0, -1.0, 3.0])}
    return build_motion_problem(task, states, 0.0, ('follower',), task.constraints, nominal,
                                options, known={'leader': np.array([1.0, 0.0, 0.5])},
                                sparse=False)


REFERENCE = solve(solver_problem().qp, 'daqp')


@pytest.mark.parametrize('name', [s for s in available() if s != 'auto'])
def test_every_solver_finds_the_same_motion(name):
    qp = solver_problem().qp
    sol = solve(qp, name)
    assert sol.found, name
    eq, ineq = qp.residuals(sol.x)
    assert eq < 1e-5 and ineq < 1e-5
    assert np.allclose(sol.x, REFERENCE.x, atol=2e-4), name


def test_infeasible_step_is_relaxed_and_reported():
    """The constant-speed follower cannot keep up: the least-violating motion, with slack."""
    task = leader_follower_pair([0.0, 0.0, 0.0], [-1.999, 0.0, 0.0],
                                follower_model=ConstantSpeedUnicycle(1.0))
    step = make_follower_step(task, 'follower', MotionOptions())
    motion = step(task.split(task.initial_state()), np.array([3.0, 0.0, 0.0]), 0.0)
    assert motion.status == 'relaxed' and not motion.found
    assert 'band.upper' in motion.slack and motion.slack['band.upper'] > 0
    assert np.all(np.isfinite(motion.inputs))
    assert 'band.upper' in motion.reason


def test_inconsistent_equalities_degrade_to_least_squares():
    m1, m2 = ConstantSpeedUnicycle(1.0), Unicycle()
    vehicles = [Vehicle('v1', m1, (1.5, 0.0, 0.0)), Vehicle('v2', m2, (0.0, 0.0, math.pi / 2))]
    task = Task(vehicles, [Distance('d', ('v1', 'v2'), (m1, m2), 1.5)])
    motion = CentralizedController(task).step(task.initial_state(), 0.0)
    assert motion.status == 'degraded' and motion.equality_residual > 0.1
    assert np.all(np.isfinite(motion.inputs))


def test_input_bounds_are_kept():
    task = leader_follower_pair([0.0, 0.0, 0.0], [-1.5, 0.0, 0.0])
    follower = task.by_id['follower']
    bounded = Vehicle('follower', follower.model, follower.initial, (-0.5, -0.2), (0.5, 0.2),
                      leader='leader')
    task = Task([task.by_id['leader'], bounded], task.constraints, task.graph)
    step = make_follower_step(task, 'follower', MotionOptions())
    motion = step(task.split(task.initial_state()), np.array([5.0, 0.0, 0.0]), 0.0)
    assert np.all(motion.inputs <= [0.5 + 1e-9, 0.2 + 1e-9])
    assert np.all(motion.inputs >= [-0.5 - 1e-9, -0.2 - 1e-9])


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match='mode'):
        MotionOptions(mode='magic')
    with pytest.raises(ValueError, match='alpha'):
        MotionOptions(alpha=float('nan'))


def test_visibility_follower_in_sparse_mode_matches_dense():
    task = leader_follower_pair([0.0, 0.0, 0.0], [-1.9, 0.3, -0.2])
    states = task.split(task.initial_state())
    options = MotionOptions(solver='clarabel')
    args = (task, states, 0.0, ('follower',), task.constraints,
            {'follower': np.array([2.0, -1.0, 3.0])}, options)
    sparse = solve_motion(build_motion_problem(*args, known={'leader': np.ones(3)},
                                               sparse=True), options)
    dense = solve_motion(build_motion_problem(*args, known={'leader': np.ones(3)},
                                              sparse=False), MotionOptions(solver='daqp'))
    assert np.allclose(sparse.inputs, dense.inputs, atol=1e-5)


@given(coord, coord, angle, coord, coord, angle, st.floats(-2, 2), st.floats(-2, 2),
       st.sampled_from(['barrier', 'nagumo']), st.booleans())
def test_fast_follower_path_equals_the_generic_qp(xl, yl, tl, xf, yf, tf, v, w, mode, car):
    """The preallocated DAQP path and the named generic QP give the same motion, for a
    unicycle or a car follower with a distance equality, a band and a cone."""
    d = math.hypot(xl - xf, yl - yf)
    assume(0.3 < d < 3.5)
    lm = Unicycle()
    fm = Car(0.6) if car else Unicycle()
    pf = [xf, yf, tf] + ([0.2] if car else [])
    vehicles = [Vehicle('leader', lm, (xl, yl, tl)),
                Vehicle('follower', fm, tuple(pf), (-3.0, -3.0), (3.0, 3.0), leader='leader')]
    constraints = [Distance('d', ('follower', 'leader'), (fm, lm), d),
                   DistanceBand('band', ('leader', 'follower'), (lm, fm), 0.2, 4.0),
                   VisibilityCone('view', ('leader', 'follower'), (lm, fm), 1.3)]
    task = Task(vehicles, constraints, LEADER_FOLLOWER)
    options = MotionOptions(mode=mode, active_tol=0.05)
    program = make_follower_step(task, 'follower', options)
    states = task.split(task.initial_state())
    lv = lm.velocity(states['leader'], [v, w])
    fast = program(states, lv, 0.0)
    nom = program.nominal(states['follower'], states['leader'], lv, 0.0)
    slow = program.bulk(states, lv, 0.0, nom)
    assert fast.status == slow.status
    if fast.found:
        assert np.allclose(fast.inputs, slow.inputs, atol=1e-6)


def test_sampled_equality_correction_is_the_same_dense_and_sparse():
    """The end-of-step equality rows (predictor, step-map sensitivity, trust region) give the
    same motion whether the layout's matrices are dense or sparse."""
    um, cm = Unicycle(), Car(0.8)
    vehicles = [Vehicle('u', um, (0.0, 0.0, 0.3), (-3, -3), (3, 3)),
                Vehicle('c', cm, (1.2, 0.9, 0.1, 0.05), (-3, -3), (3, 3))]
    task = Task(vehicles, [Distance('d', ('u', 'c'), (um, cm), 1.5),
                           HeadingBand('h', ('u', 'c'), (um, cm), -0.6, 0.6)])
    options = MotionOptions(sample_time=0.01)
    P = task.initial_state()
    nominal = np.array([1.0, 0.2, 0.1, 1.0, 0.0, 0.0, 0.0])
    held = np.array([0.9, 0.1, 1.1, 0.05])
    out = []
    for sparse in (False, True):
        from coord_ros.core.motion import MotionProgram
        program = MotionProgram(task, task.ids, task.constraints, options, sparse=sparse)
        assert program.discrete
        out.append(program.step(P, 0.0, nominal, held=held))
    assert out[0].status == out[1].status == 'optimal'
    np.testing.assert_allclose(out[0].inputs, out[1].inputs, atol=1e-7)
