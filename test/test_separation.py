"""The separation constraint, ``between: all`` pairs and the single-integrator model."""
import itertools
import re

import numpy as np
import pytest

from coord_ros.core.errors import ScenarioError
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate


def ring(n, model='single_integrator', graph='undirected', between='all', radius=1.5):
    """``n`` vehicles on a circle driving through its centre to the antipodal point."""
    vehicles = []
    for k in range(n):
        a = 2 * np.pi * k / n
        x, y = radius * np.cos(a), radius * np.sin(a)
        v = {'id': f'r{k}', 'model': model}
        if model == 'single_integrator':
            v.update(initial=[float(x), float(y)],
                     nominal={'vx': float(-np.cos(a)), 'vy': float(-np.sin(a))})
        else:
            v.update(initial=[float(x), float(y), float(a + np.pi)], nominal={'v': '1'})
        if graph == 'leader_follower' and k:
            v['leader'] = 'r0'
        vehicles.append(v)
    doc = {'graph': graph, 'dt': 0.02, 'duration': 3.0, 'vehicles': vehicles,
           'constraints': [{'type': 'separation', 'name': 'sep', 'between': between,
                            'distance': 0.4}]}
    return parse_scenario(doc, 'ring')


def test_between_all_makes_every_pair():
    sc = ring(6)
    names = [c.name for c in sc.task.constraints]
    assert len(names) == 15
    assert names[0] == 'sep_r0_r1' and names[-1] == 'sep_r4_r5'
    assert {tuple(c.vehicles) for c in sc.task.constraints} == set(
        itertools.combinations([f'r{k}' for k in range(6)], 2))


def test_between_a_listed_subset():
    sc = ring(5, between={'all': ['r1', 'r3', 'r4']})
    pairs = [c.vehicles for c in sc.task.constraints]
    assert pairs == [('r1', 'r3'), ('r1', 'r4'), ('r3', 'r4')]


def test_in_a_tree_every_pair_is_kept_edges_as_leader_follower():
    sc = ring(4, model='unicycle', graph='leader_follower')
    pairs = [c.vehicles for c in sc.task.constraints]
    assert pairs == [('r0', 'r1'), ('r0', 'r2'), ('r0', 'r3'), ('r1', 'r2'), ('r1', 'r3'),
                     ('r2', 'r3')]
    # the siblings split their rows; the root's are on its edges
    assert [(c.name, s, p) for c, s, p in sc.task.off_edge('r1')] == [
        ('sep_r1_r2', 0.5, 'r2'), ('sep_r1_r3', 0.5, 'r3')]


@pytest.mark.parametrize('between,message', [
    ('everyone', "expected a list [a, b], 'all'"),
    ({'all': ['r0', 'rx']}, "unknown vehicle 'rx'"),
    ({'all': ['r0', 'r0']}, 'lists a vehicle twice'),
    ({'every': ['r0']}, 'unknown key'),
    ({'all': ['r0']}, 'no pair of vehicles'),
])
def test_bad_between_is_one_clear_error(between, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        ring(3, between=between)


@pytest.mark.parametrize('model', ['single_integrator', 'unicycle'])
def test_crossing_fleet_keeps_every_pair_apart(model):
    """Everyone aims through the centre: without the filter they would all meet there."""
    sc = ring(6, model=model)
    rec = simulate(sc)
    pos = rec.states[:rec.steps_done]
    n = len(sc.task.ids)
    stride = sc.task.vehicles[0].model.n_states
    xy = np.stack([pos[:, k * stride:k * stride + 2] for k in range(n)], axis=1)
    gaps = [np.min(np.hypot(*(xy[:, a] - xy[:, b]).T))
            for a, b in itertools.combinations(range(n), 2)]
    assert min(gaps) >= 0.4 - 1e-3                 # the margin absorbs the sampling error
    assert np.all(rec.values[:rec.steps_done] <= 1e-9)
    summary = rec.summary(sc.task.constraints, sc)
    assert summary['feasible_steps'] == rec.steps_done
