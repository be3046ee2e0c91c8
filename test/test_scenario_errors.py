"""Malformed scenarios: one clear message naming the file and the key, never a crash."""
import copy
import os
from pathlib import Path

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import yaml

from coord_ros.core.errors import ScenarioError
from coord_ros.core.scenario import load_scenario, parse_scenario

SCEN = Path(__file__).parents[1] / 'config' / 'scenarios'
BASE = yaml.safe_load((SCEN / 'three_unicycles_leader_follower.yaml').read_text())
SHIPPED = {p.stem: yaml.safe_load(p.read_text()) for p in sorted(SCEN.glob('*.yaml'))}


def mutated(fn):
    doc = copy.deepcopy(BASE)
    fn(doc)
    return doc


CASES = [
    ('dt', lambda d: d.update(dt='fast'), 'expected a number'),
    ('dt', lambda d: d.update(dt=-1), 'must be > 0'),
    ('graph', lambda d: d.update(graph='tree'), "must be 'undirected'"),
    ('durration', lambda d: d.update(durration=3), "did you mean 'duration'"),
    ('vehicles[1].initial', lambda d: d['vehicles'][1].update(initial=[0, 0]), '3 states'),
    ('vehicles[0].model', lambda d: d['vehicles'][0].update(model='unicyle'),
     "did you mean 'unicycle'"),
    ('vehicles[1].leader', lambda d: d['vehicles'][1].update(leader='follower1'),
     'cannot lead itself'),
    ('vehicles', lambda d: d['vehicles'][0].update(leader='follower1'), 'cycle'),
    ('vehicles', lambda d: d['vehicles'][1].update(leader='ghost'), "unknown leader 'ghost'"),
    ('constraints[0]', lambda d: d['constraints'][0].update(between=['leader', 'folower1']),
     "did you mean 'follower1'"),
    ('constraints[0].between', lambda d: d['constraints'][0].update(between=['leader']),
     'couples 2 vehicles'),
    ('constraints[4]', lambda d: d['constraints'].append(
        {'type': 'distance', 'name': 'd12', 'between': ['follower1', 'follower2'],
         'distance': 1.0}), 'an equality joins a follower to its leader'),
    ('constraints[2].angle', lambda d: d['constraints'][2].pop('angle'), 'missing'),
    ('constraints[0].type', lambda d: d['constraints'][0].update(type='distanceband'),
     "did you mean 'distance_band'"),
    ('vehicles', lambda d: d['constraints'][0].update(upper=1.2), 'initial state violates'),
    ('vehicles[0].reference.v', lambda d: d['vehicles'][0]['reference'].update(v='2*sinn(t)'),
     "did you mean 'sin'"),
    ('vehicles[0].reference.v',
     lambda d: d['vehicles'][0]['reference'].update(v="__import__('os').system('true')"),
     'not an allowed function'),
    ('vehicles[1].limits.v', lambda d: d['vehicles'][1]['limits'].update(v=[3, -3]),
     'above the upper'),
    ('controller.solver', lambda d: d['controller'].update(solver='gurobbi'), 'unknown solver'),
    ('vehicles[1].id', lambda d: d['vehicles'][1].update(id='leader'), 'duplicate'),
    # found by the mutation test below: a list as the type of a `between: all` line
    ('constraints[0].type', lambda d: d['constraints'][0].update(type=[], between='all'),
     'unknown constraint type'),
    ('controller.prune', lambda d: d['controller'].update(prune='yes'), 'true or false'),
    ('controller.prune_refresh', lambda d: d['controller'].update(prune_refresh=-1), '>= 0'),
]


@pytest.mark.parametrize('key, change, match', CASES, ids=[c[0] for c in CASES])
def test_malformed_scenario_is_named(tmp_path, key, change, match):
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(mutated(change)))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    assert key in msg and match in msg, msg


def test_two_parents_are_refused(tmp_path):
    path = tmp_path / 's.yaml'
    text = (SCEN / 'three_unicycles_leader_follower.yaml').read_text()
    text = text.replace('    leader: leader\n', '    leader: leader\n    leader: follower2\n', 1)
    path.write_text(text)
    with pytest.raises(ScenarioError, match="duplicate key 'leader'"):
        load_scenario(path)


@pytest.mark.parametrize('text, duplicate, read', [
    ('a: 1\nb: {c: 2, d: 3, c: 4}\n', 'c', None),       # nested, not adjacent
    ('1: x\n1.0: y\n', '1', None),                      # two spellings of one key
    ('base: &b {p: 1, q: 2}\nm: {<<: *b, p: 3, p: 4}\n', 'p', None),   # beside a merge
    # a merge's key given anew beside it is not given twice
    ('a: 1\nb: {<<: {p: 1}, q: 2}\n', None, {'a': 1, 'b': {'p': 1, 'q': 2}}),
    ('base: &b {p: 1}\nm: {<<: *b, p: 3}\n', None, {'base': {'p': 1}, 'm': {'p': 3}}),
])
def test_a_key_given_twice_is_named_wherever_it_is(text, duplicate, read):
    from coord_ros.core.scenario import read_yaml
    if duplicate is None:
        assert read_yaml(text) == read
        return
    with pytest.raises(yaml.constructor.ConstructorError, match=f"duplicate key '?{duplicate}"):
        read_yaml(text)


def test_not_yaml(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text('vehicles: [\n  - {id: a\n')
    with pytest.raises(ScenarioError, match='not valid YAML at line'):
        load_scenario(path)


def test_shipped_scenarios_load():
    for p in SCEN.glob('*.yaml'):
        assert load_scenario(p).task.vehicles


def _paths(doc, prefix=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))


PATHS = [(name, path) for name, doc in SHIPPED.items() for path in _paths(doc)]
JUNK = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True),
                 st.text(max_size=8), st.lists(st.integers(-2, 2), max_size=4),
                 st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None,
          max_examples=int(os.environ.get('COORD_MUTATIONS', 150)))
@given(st.sampled_from(PATHS), JUNK, st.booleans())
def test_mutated_scenarios_are_accepted_or_cleanly_rejected(where, junk, delete):
    name, path = where
    doc = copy.deepcopy(SHIPPED[name])
    node = doc
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = junk
    try:
        scenario = parse_scenario(doc, 'mutant.yaml')
    except ScenarioError as exc:
        assert str(exc).startswith('mutant.yaml: ')
        assert 'Traceback' not in str(exc)
    else:
        assert scenario.task.vehicles


@pytest.mark.parametrize('seed', range(9))
def test_the_initial_check_names_the_first_violated_row_as_evaluating_every_row(seed):
    """The check looks at a pair family's rows (and an obstacle's) within reach only; what
    it reports is what evaluating every row finds first (a pair too close, a vehicle inside
    an obstacle's clearance), and nothing when no row is violated."""
    from coord_ros.core.layout import state_layout
    from coord_ros.core.scenario import INITIAL_TOL
    from coord_ros.swarms import grid
    rng = np.random.default_rng(seed)
    doc = grid(36, 'mixed', separation=0.3)
    doc['obstacles'] = [{'name': 'post', 'circle': {'center': [0.0, 0.0], 'radius': 0.15}}]
    doc['clearance'] = 0.05
    for v in rng.choice(36, size=min(seed, 7), replace=False):  # 0-7 moved towards others
        x, y = doc['vehicles'][v]['initial'][:2]
        doc['vehicles'][v]['initial'][:2] = [x + rng.choice([-1, 1]) * rng.uniform(0.5, 0.9),
                                             y + rng.choice([-1, 1]) * rng.uniform(0.0, 0.6)]
    if seed == 8:                                   # one on the post, none too close
        doc['vehicles'][21]['initial'][:2] = [0.1, 0.05]
    try:
        parse_scenario(doc, 'checked')
        reported = None
    except ScenarioError as exc:
        reported = str(exc)
    # every row evaluated at that state, through the layout of a copy spread far apart
    spread = copy.deepcopy(doc)
    for k, v in enumerate(spread['vehicles']):
        v['initial'][:2] = [100.0 * k, 1000.0]
    lay = state_layout(parse_scenario(spread, 'spread').task)
    X0 = np.concatenate([np.asarray(v['initial'], float) for v in doc['vehicles']])
    values = lay.evaluate(X0, 0.0)
    eq = lay.is_eq[lay.report]
    bad = np.flatnonzero((lay.order == 0)[lay.report]
                         & ~(np.where(eq, np.abs(values), values) <= INITIAL_TOL))
    if not bad.size:
        assert reported is None, reported
    else:
        name = lay.report_names[int(bad[0])]
        assert reported is not None and f'violates {name} ' in reported, (name, reported)
        assert f'value {float(values[bad[0]]):.6g}' in reported, reported
