"""A tree keeps every pair it was given: ``between: all`` in a leader-follower graph keeps the
pairs off the tree's edges too (siblings, cousins, two subtrees), by the reciprocal split, or
whole by the side that can give way when the other (a root, a reference) cannot.

Brute force over all pairs at every step of ``coord sim``; the loader's one-line refusals;
the summary's count (on ROS: ``test_ros_tree_pairs.py``)."""
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
import yaml

from coord_ros.core.errors import CoordError
from coord_ros.core.leader_follower import check_tree
from coord_ros.core.scenario import load_scenario
from coord_ros.core.simulation import simulate

SCEN = Path(__file__).parents[1] / 'config' / 'scenarios'

#: two trees whose followers cross each other's paths (the scenario's header says how)
TWO_TREES = (SCEN / 'two_trees_crossing.yaml').read_text()


def _write(tmp_path, text, name='s.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


def _pair_distances(scenario, rec):
    task = scenario.task
    xy = np.stack([rec.states[:, task.state_slices[v]][:, :2] for v in task.ids], axis=1)
    i, j = np.triu_indices(len(task.ids), 1)
    return np.hypot(*(xy[:, i] - xy[:, j]).transpose(2, 0, 1)), i, j


def _tree_twelve_with_separation(tmp_path, distance=0.4):
    raw = yaml.safe_load((SCEN / 'tree_twelve.yaml').read_text())
    raw['constraints'].append({'type': 'separation', 'name': 'sep', 'between': 'all',
                               'distance': distance})
    return _write(tmp_path, yaml.safe_dump(raw, sort_keys=False), 'tree_twelve_sep.yaml')


def test_between_all_in_a_tree_keeps_every_pair():
    raw = yaml.safe_load((SCEN / 'tree_twelve.yaml').read_text())
    raw['constraints'].append({'type': 'separation', 'name': 'sep', 'between': 'all',
                               'distance': 0.4})
    from coord_ros.core.scenario import parse_scenario
    task = parse_scenario(raw, 'tree_twelve_sep').task
    sep = [c for c in task.constraints if c.family == 'sep']
    assert len(sep) == 66                                    # 12 vehicles: every pair
    edges = [c for c in sep if task.by_id[c.vehicles[1]].leader == c.vehicles[0]]
    assert len(edges) == 11                                  # one per follower, [leader, f]
    # every off-edge pair is kept by at least one side, its share 1/2 or (a root) 1
    kept = {}
    for vid in task.ids:
        for c, share, partner in task.off_edge(vid):
            kept.setdefault(c.name, []).append((vid, share))
    assert len(kept) == 55
    for name, sides in kept.items():
        assert sum(share for _, share in sides) == pytest.approx(1.0), (name, sides)
    # the root (a car on a reference) gives way to nobody: its partners keep its rows whole
    assert task.off_edge('car') == ()
    assert all(share == 1.0 for vid in task.ids for c, share, p in task.off_edge(vid)
               if p == 'car')


def test_two_trees_crossing_keep_every_pair_apart_at_every_step(tmp_path):
    scenario = load_scenario(_write(tmp_path, TWO_TREES))
    rec = simulate(scenario)
    d, i, j = _pair_distances(scenario, rec)
    ids = scenario.task.ids
    kept = {tuple(sorted(c.vehicles)) for c in scenario.task.constraints
            if c.type_name == 'separation'}
    assert len(kept) == 14                    # all 15 pairs but the two roots'
    cols = [k for k in range(i.size) if tuple(sorted((ids[i[k]], ids[j[k]]))) in kept]
    assert d[:, cols].min() >= 0.4 - 1e-6, d[:, cols].min()
    # the crossing is real: without the pair rows off the edges two followers collide
    closest = d[:, cols].min(axis=0)
    assert closest.min() < 0.45                           # some pair pressed to the limit
    assert np.all(rec.status == 0)                        # every step of every vehicle
    # the bands hold too
    values = rec.values[:, [k for k, n in enumerate(rec.row_names) if n.startswith('band')]]
    assert values.max() <= 1e-9


def test_without_the_split_the_same_trees_collide(tmp_path):
    """The pairs off the edges matter: the same two trees, the followers' separation only on
    their edges, bring two followers within 0.1 m."""
    text = TWO_TREES.split('  - {type: separation')[0] + (
        '  - {type: separation, name: sep, between: {all: [r1, a1, b1]}, distance: 0.4}\n')
    scenario = load_scenario(_write(tmp_path, text))
    rec = simulate(scenario)
    d, _, _ = _pair_distances(scenario, rec)
    assert d.min() < 0.1


def test_a_tree_summary_counts_every_pair_and_reports_relaxed_steps(tmp_path):
    """``tree_twelve`` with one separation line: 66 pairs in the summary; where a follower's
    half cannot hold beside its band and cone (siblings pursuing one point, the car driving
    through), the run says so and exits 1, never "feasible" with fewer pairs."""
    path = _tree_twelve_with_separation(tmp_path)
    out = tmp_path / 'run'
    proc = subprocess.run([sys.executable, '-m', 'coord_ros', 'sim', str(path), '--out',
                           str(out), '--no-progress', '--duration', '10'],
                          capture_output=True, text=True, timeout=300)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['min_separation']['pairs'] == 66, summary['min_separation']
    scenario = load_scenario(path)
    rec = simulate(scenario, duration=10.0)
    d, _, _ = _pair_distances(scenario, rec)
    relaxed = np.any(rec.status != 0, axis=1)
    if relaxed.any():
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert 'relaxed' in proc.stdout
    else:
        assert proc.returncode == 0 and d.min() >= 0.4 - 1e-6
    # until the first relaxed step every pair holds: no pair is given up without a word
    first = int(np.argmax(relaxed)) if relaxed.any() else relaxed.size - 1
    assert d[:first + 1].min() >= 0.4 - 1e-6


def test_a_pair_of_two_vehicles_that_cannot_give_way_is_refused_in_one_line(tmp_path):
    text = TWO_TREES.replace('between: {all: [a1, b1, a2, b2]}', 'between: all')
    with pytest.raises(CoordError) as err:
        load_scenario(_write(tmp_path, text))
    msg = str(err.value)
    assert '\n' not in msg and 'sep_r1_r2' in msg and 'give way' in msg
    assert 'constraints[4]' in msg


def test_an_equality_off_the_edges_is_refused(tmp_path):
    text = TWO_TREES + '  - {type: distance, name: d_ab, between: [a1, b1], distance: 1.0}\n'
    with pytest.raises(CoordError) as err:
        load_scenario(_write(tmp_path, text))
    assert 'd_ab' in str(err.value) and 'equality' in str(err.value)


def test_a_partner_that_cannot_give_way_is_decided_first(tmp_path):
    """A follower on a full reference cannot give way: its partner in the other subtree keeps
    their row whole given its motion, so it is decided after it whatever the tree order."""
    text = TWO_TREES.replace(
        "nominal: {vx: '0.9', vy: '0.1'}", "reference: {vx: '0.6', vy: '0.0'}").replace(
        '  - {type: separation, name: r2_b1, between: [r2, b1], distance: 0.4}\n', '')
    scenario = load_scenario(_write(tmp_path, text))
    task = scenario.task
    assert not task.can_yield('b1')
    assert [s for c, s, p in task.off_edge('a2') if p == 'b1'] == [1.0]
    order = task.order
    assert order.index('b1') < order.index('a2') and order.index('b1') < order.index('b2')
    rec = simulate(scenario)
    d, i, j = _pair_distances(scenario, rec)
    ids = task.ids
    k = [n for n in range(i.size) if {ids[i[n]], ids[j[n]]} == {'b1', 'b2'}][0]
    assert d[:, k].min() >= 0.4 - 1e-6


def test_check_tree_decides_with_the_pairs_off_the_edges(tmp_path):
    """Two siblings at their separation, one driven into the other by its partner's whole
    row: Theorem 3's check reads the pair rows like any other (they are in the systems)."""
    scenario = load_scenario(_write(tmp_path, TWO_TREES))
    task = scenario.task
    P = task.initial_state().copy()
    # a1 and b2 0.4 m apart, at the row's boundary
    P[task.state_slices['a1']] = [0.0, 0.2]
    P[task.state_slices['b2']] = [0.0, -0.2]
    results = check_tree(task, P)
    assert all(r.feasible for r in results.values())
    from coord_ros.core.system import follower_system
    system = follower_system(task, 'a1', P, np.array([0.5, 0.0]),
                             partner_velocities={'r2': np.array([-0.5, 0.0])})
    assert any('sep_a1_b2' in n for n in system.ineq_names), system.ineq_names


CONFLICT = """
name: conflict
graph: leader_follower
dt: 0.05
duration: 1.0
controller: {mode: barrier, alpha: 5.0, margin: 0.001}
vehicles:
  - {id: r, model: single_integrator, initial: [0, 0], reference: {vx: '1', vy: '0'}}
  - {id: a, model: single_integrator, initial: [-3, 0], leader: r,
     limits: {vx: [-2, 2], vy: [-2, 2]}}
  - {id: b, model: single_integrator, initial: [-2.5, 0], leader: r,
     limits: {vx: [-2, 2], vy: [-2, 2]}}
constraints:
  - {type: distance_band, name: band_a, between: [r, a], lower: 0.5, upper: 3}
  - {type: distance_band, name: band_b, between: [r, b], lower: 0.5, upper: 3}
  - {type: separation, name: sep, between: all, distance: 0.5}
"""


def test_coord_check_names_a_pair_off_the_edges_in_a_conflict(tmp_path):
    """a, at its band's far end behind a leader driving away, must close on it; its sibling b
    sits between them, 0.5 m from a: a's half of their row forbids closing on b."""
    path = _write(tmp_path, CONFLICT)
    proc = subprocess.run([sys.executable, '-m', 'coord_ros', 'check', str(path), '--json'],
                          capture_output=True, text=True, timeout=120)
    out = json.loads(proc.stdout)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    blocks = out['vehicles']
    assert out['feasible'] is False and 'sep_a_b' in out['conflict'], out['conflict']
    a = blocks['a']
    assert a['feasible'] is False and set(a['conflict']) == {'band_a.upper', 'sep_a_b'}, a
    assert blocks['b']['feasible'] is True and 'sep_a_b' in blocks['b']['active']


@pytest.mark.parametrize('which', ['two_trees', 'tree_twelve'])
def test_the_generated_step_equals_the_bulk_path_with_pairs_off_the_edges(tmp_path, which):
    """A follower with split and whole rows off its tree's edges takes the generated float
    step; at random states near its partners it returns the bulk path's motion."""
    from coord_ros.core.leader_follower import make_follower_step
    path = (_write(tmp_path, TWO_TREES) if which == 'two_trees'
            else _tree_twelve_with_separation(tmp_path))
    scenario = load_scenario(path)
    task = scenario.task
    rng = np.random.default_rng(3)
    compared = bound = 0
    for vid in task.ids:
        step = make_follower_step(task, vid, scenario.options, scenario.gains)
        if not step.partners:
            continue
        assert step._fast is not None
        for _ in range(25):
            P = task.initial_state().copy()
            centre = P[task.state_slices[vid]][:2]
            for v in (vid, step.leader, *step.partners):       # all within about 2 m
                sl = task.state_slices[v]
                P[sl.start:sl.start + 2] = centre + rng.uniform(-1.2, 1.2, 2)
            states = task.split(P)
            lv = rng.uniform(-0.5, 0.5, task.by_id[step.leader].model.n_states)
            pv = {p: rng.uniform(-0.5, 0.5, task.by_id[p].model.n_states) for p in step.whole}
            t = float(rng.uniform(0, 5))
            fast = step(states, lv, t, None, pv)
            bulk = step.bulk(states, lv, t, step.nominal_velocity(states, lv, t), pv)
            if fast.status == bulk.status == 'optimal':
                assert np.allclose(fast.inputs, bulk.inputs, atol=1e-6), (vid, fast, bulk)
                compared += 1
                bound += fast.solver == 'daqp'          # some row bound: the QP was solved
    assert compared >= 20 and bound >= 5, (compared, bound)
