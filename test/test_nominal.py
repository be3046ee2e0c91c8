"""Scenario nominals: state feedback formulas, the go-to-point law, and the swap of twenty."""
import itertools
from pathlib import Path

import numpy as np
import pytest

from coord_ros.core.errors import CoordError, ScenarioError
from coord_ros.core.scenario import load_scenario, parse_scenario
from coord_ros.core.simulation import simulate
from coord_ros.orchestration.graph import check_supported

ROOT = Path(__file__).parents[1]


def one(vehicle, duration=8.0):
    return parse_scenario({'dt': 0.02, 'duration': duration, 'vehicles': [vehicle]}, 'one')


@pytest.mark.parametrize('model,initial,extra', [
    ('single_integrator', [0.0, 0.0], {}),
    ('unicycle', [0.0, 0.0, 2.5], {}),
    ('car', [0.0, 0.0, 2.5, 0.0], {'wheelbase': 0.5, 'state_limits': {'phi': [-0.7, 0.7]}}),
])
def test_goal_nominal_reaches_its_goal(model, initial, extra):
    sc = one({'id': 'a', 'model': model, 'initial': initial,
              'nominal': {'goal': [2.0, -1.0]}, **extra}, duration=15.0)
    rec = simulate(sc)
    x, y = rec.states[rec.steps_done - 1, :2]
    assert np.hypot(x - 2.0, y + 1.0) < 0.05
    assert rec.feasible_steps() == rec.steps_done


def test_state_feedback_formulas_use_the_vehicles_own_state():
    sc = one({'id': 'a', 'model': 'single_integrator', 'initial': [2.0, -1.0],
              'nominal': {'vx': '-x', 'vy': '-2*y + 0*t'}})
    rec = simulate(sc)
    # inputs held over dt = 0.02: x+ = (1 - dt) x (up to the QP regularisation, 1e-6)
    k = np.arange(rec.steps_done)
    np.testing.assert_allclose(rec.states[:rec.steps_done, 0], 2.0 * 0.98 ** k, atol=1e-5)
    np.testing.assert_allclose(rec.states[:rec.steps_done, 1], -(0.96 ** k), atol=1e-5)


@pytest.mark.parametrize('nominal,message', [
    ({'goal': [1.0]}, 'expected 2 entries'),
    ({'goal': [1, 2], 'speeed': 1}, "did you mean 'speed'"),
    ({'goal': [1, 2], 'speed': -1}, 'must be > 0'),
    ({'vx': 'x + z'}, "unknown symbol 'z'"),
])
def test_bad_nominal_is_one_clear_error(nominal, message):
    with pytest.raises(ScenarioError, match=message):
        one({'id': 'a', 'model': 'single_integrator', 'initial': [0, 0], 'nominal': nominal})


def test_goal_needs_a_known_model():
    with pytest.raises(ScenarioError, match='generic model has no goal law: its inputs carry no'):
        one({'id': 'a', 'model': 'generic', 'states': ['x', 'y'], 'inputs': ['u'],
             'fields': [['1'], ['0']], 'initial': [0, 0], 'nominal': {'goal': [1, 1]}})


def test_ros_bringup_refuses_a_state_feedback_root():
    sc = parse_scenario({'graph': 'leader_follower', 'dt': 0.01, 'duration': 1.0, 'vehicles': [
        {'id': 'a', 'model': 'unicycle', 'initial': [0, 0, 0], 'nominal': {'v': '1 - x'}},
        {'id': 'b', 'model': 'unicycle', 'initial': [-1.5, 0, 0], 'leader': 'a'}],
        'constraints': [{'type': 'distance_band', 'between': ['a', 'b'], 'lower': 1,
                         'upper': 2}]}, 'fb')
    with pytest.raises(CoordError, match='state-feedback nominal'):
        check_supported(sc)


def test_swap_twenty_keeps_every_pair_apart_and_arrives():
    sc = load_scenario(ROOT / 'config' / 'scenarios' / 'swap_twenty.yaml')
    assert len(sc.task.constraints) == 190
    rec = simulate(sc)
    k = rec.steps_done
    assert rec.feasible_steps() == k
    xy = rec.states[:k].reshape(k, 20, 3)[:, :, :2]
    gaps = [np.min(np.hypot(*(xy[:, a] - xy[:, b]).T))
            for a, b in itertools.combinations(range(20), 2)]
    assert min(gaps) >= 0.3 - 1e-3
    summary = rec.summary(sc.task.constraints, sc)
    assert summary['min_separation']['pairs'] == 190
    assert summary['min_separation']['distance'] == pytest.approx(min(gaps), abs=2e-3)
    goals = np.array([v.nominal['goal'] for v in sc.task.vehicles])
    assert np.max(np.hypot(*(xy[-1] - goals).T)) < 0.05


def test_fleet_nominal_equals_each_vehicles_nominal():
    """The centralized controller's grouped, vectorized nominal is every vehicle's own."""
    from coord_ros.core.nominal import make_fleet_nominal, make_nominal_inputs
    vehicles = [
        {'id': 's', 'model': 'single_integrator', 'initial': [0.5, 0.2],
         'nominal': {'goal': [2, 2], 'speed': 0.7}},
        {'id': 's2', 'model': 'single_integrator', 'initial': [1.5, 0.2],
         'nominal': {'goal': [2, -2], 'speed': 0.7}},
        {'id': 'u', 'model': 'unicycle', 'initial': [3, 1, 0.3],
         'nominal': {'goal': [-1, 0], 'bias': 0.4}},
        {'id': 'c', 'model': 'car', 'initial': [3, 4, 0.3, 0.1], 'nominal': {'goal': [0, 0]}},
        {'id': 'k', 'model': 'constant_speed', 'initial': [6, 1, 1.0],
         'nominal': {'goal': [0, 0]}},
        {'id': 'f', 'model': 'unicycle', 'initial': [-3, 1, 0.3],
         'nominal': {'v': '1 - 0.1*x', 'omega': 'sin(t) - theta'}},
        {'id': 'z', 'model': 'unicycle', 'initial': [-6, 1, 0.3]},
    ]
    sc = parse_scenario({'dt': 0.1, 'duration': 1.0, 'vehicles': vehicles}, 'mix')
    task = sc.task
    fleet = make_fleet_nominal(task)
    rng = np.random.default_rng(1)
    for _ in range(5):
        P = task.initial_state() + rng.normal(0, 0.5, task.n_states)
        t = float(rng.uniform(0, 5))
        expected = np.concatenate([make_nominal_inputs(v)(P[task.state_slices[v.id]], t)
                                   for v in task.vehicles])
        np.testing.assert_allclose(fleet(P, t), expected, atol=1e-12)
