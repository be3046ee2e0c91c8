"""One controller interface for trees and undirected graphs (make_controller): the same
ControlStep from both, and a user's nominal input filtered by either."""
from pathlib import Path

import numpy as np
import pytest

from coord_ros.core.controller import ControlStep, make_controller
from coord_ros.core.scenario import load_scenario

SCEN = Path(__file__).parents[1] / 'config' / 'scenarios'


@pytest.mark.parametrize('name', ['two_unicycles', 'three_unicycles_leader_follower',
                                  'unicycle_car', 'car_unicycle_narrow'])
def test_control_step_is_the_same_shape_for_both_graphs(name):
    sc = load_scenario(SCEN / f'{name}.yaml')
    task = sc.task
    ctl = make_controller(task, sc.options, sc.gains)
    P = task.initial_state()
    step = ctl.control(P, 0.0)
    assert isinstance(step, ControlStep)
    assert step.inputs.shape == (task.n_inputs,) and step.velocities.shape == (task.n_states,)
    assert step.status == ('optimal',) * len(task.ids)
    for v in task.vehicles:        # the velocities are the models' under the inputs
        u = step.inputs[task.input_slices[v.id]]
        np.testing.assert_allclose(step.velocities[task.state_slices[v.id]],
                                   v.model.velocity(P[task.state_slices[v.id]], u), atol=1e-9)
    results = ctl.check(P, 0.0)
    assert all(r.feasible for r in results.values())
    assert set(results) == ({'all vehicles'} if task.graph == 'undirected' else set(task.ids))


def test_a_users_nominal_is_filtered_in_a_tree():
    """A follower told to drive away at 3 m/s is held inside its band instead."""
    sc = load_scenario(SCEN / 'three_unicycles_leader_follower.yaml')
    task = sc.task
    ctl = make_controller(task, sc.options, sc.gains)
    P = task.initial_state()
    nominal = np.zeros(task.n_inputs)
    nominal[task.input_slices['follower1']] = [-3.0, 0.0]     # reverse, away from the leader
    free = ctl.control(P, 0.0)
    step = ctl.control(P, 0.0, nominal)
    u = step.inputs[task.input_slices['follower1']]
    assert step.status[task.ids.index('follower1')] == 'optimal'
    assert -3.0 < u[0] < 0.0                                   # it follows the wish, filtered
    assert not np.allclose(u, free.inputs[task.input_slices['follower1']])
    band = next(c for c in task.constraints if c.name == 'band_1')
    states = task.split(P)
    vel = task.split(step.velocities)
    rate = band.rate(states['leader'], vel['leader'], states['follower1'], vel['follower1'])
    g = band.compute_value(states['leader'], states['follower1'])
    assert np.all(rate <= -sc.options.alpha * (g + sc.options.margin) + 1e-9)
