"""Every shipped scenario, simulated for its full duration, stays feasible at every step.

Tolerances (also in the README): inequalities are never violated (max g <= INEQ_TOL, i.e. 0 up
to round-off); state equalities, imposed on the end of each held step, stay within 1e-6 in
their own units; reference rows are tracked to round-off.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from shipped_runs import shipped_run

from coord_ros.core.scenario import load_scenario
from coord_ros.core.simulation import simulate

SCENARIOS = sorted((Path(__file__).parents[1] / 'config' / 'scenarios').glob('*.yaml'))
INEQ_TOL = 1e-9
EQ_TOL = {'two_unicycles': 1e-6, 'unicycle_car': 1e-6, 'unicycle_constant_speed': 1e-6}
REF_TOL = 1e-9
PAPER = {'two_unicycles', 'unicycle_constant_speed', 'unicycle_car',
         'three_unicycles_leader_follower', 'car_unicycle_narrow'}


def test_the_papers_five_case_studies_are_shipped():
    assert PAPER <= {p.stem for p in SCENARIOS}


@pytest.mark.parametrize('path', SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_scenario_stays_feasible_for_its_whole_duration(path):
    scenario, rec = shipped_run(path.stem)
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['steps'] == scenario.n_steps + 1
    assert summary['feasible_steps'] == summary['steps'], summary['reasons']
    worst = {entry['name']: entry['max_violation'] for entry in summary['constraints']}
    for c in scenario.task.constraints:
        v = worst[c.name]
        tol = (INEQ_TOL if c.kind == 'inequality' else
               REF_TOL if c.order == 1 else EQ_TOL[scenario.name])
        assert v <= tol, (c.name, v)
    assert np.all(np.isfinite(rec.states))


@pytest.mark.parametrize('name', sorted(EQ_TOL))
def test_sampled_equalities_hold_to_1e6_away_from_singularities(name):
    """The zero-order-hold correction: |Phi| <= 1e-6 m^2 at every step, far below the
    continuous-time condition's residual (dt Phi'' / (2 k)) on the same run."""
    scenario, sampled = shipped_run(name)
    rows = [k for k, kind in enumerate(sampled.row_kinds) if kind == 'equality']
    continuous = dataclasses.replace(
        scenario, options=dataclasses.replace(scenario.options, sample_time=0.0))
    plain = simulate(continuous)
    err = np.abs(sampled.values[:, rows])
    ref = np.abs(plain.values[:, rows])
    assert err.max() <= 1e-6, err.max()
    assert err.max() <= 1e-2 * ref.max()


def test_three_unicycle_leader_tracks_its_reference():
    path = next(p for p in SCENARIOS if p.stem == 'three_unicycles_leader_follower')
    scenario = load_scenario(path)
    rec = simulate(scenario, duration=3.0)
    v = rec.inputs[:, rec.input_names.index('leader.v')]
    w = rec.inputs[:, rec.input_names.index('leader.omega')]
    assert np.allclose(v, 2 * np.sin(rec.t), atol=1e-9)
    assert np.allclose(w, 2 * np.cos(2 * rec.t), atol=1e-9)
