"""A pair family read as arrays gives what its members give read one by one.

Each case is parsed (the task keeps its ``between: all`` lines as
:class:`~coord_ros.core.pair_family.PairFamily`) and rebuilt from the same constraints
without them (every consumer's general path); the two must agree on everything the task and
the row layout derive from the constraints.
"""
import re

import numpy as np
import pytest

from coord_ros.core.deadlock import compile_crowd, make_handler, unturned
from coord_ros.core.errors import CoordError, ScenarioError
from coord_ros.core.layout import _grouping, RowLayout, state_layout
from coord_ros.core.pair_family import check_against
from coord_ros.core.recording import family_layout
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import Simulator
from coord_ros.core.task import Task

MODELS = ('single_integrator', 'unicycle', 'constant_speed')


def fleet(n, models=MODELS, graph='undirected'):
    """``n`` vehicles of ``models`` in turn on a line 1 m apart (a leader-follower chain in
    a tree), with constraints before, between and after two pair families."""
    vehicles = []
    for k in range(n):
        model = models[k % len(models)]
        v = {'id': f'v{k}', 'model': model}
        if model == 'single_integrator':
            v.update(initial=[float(k), 0.0], nominal={'vx': '0', 'vy': '0'})
        elif model == 'unicycle':
            v.update(initial=[float(k), 0.0, 0.0], nominal={'v': '0', 'omega': '0'})
        else:
            v.update(initial=[float(k), 0.0, 0.0], speed=0.5, nominal={'omega': '0'})
        v['nominal'] = {'goal': [float(k) + 0.5 * (-1) ** k, 0.3]}
        if graph == 'leader_follower' and k:
            v['leader'] = f'v{k - 1}'
        vehicles.append(v)
    constraints = [
        {'type': 'distance_band', 'name': 'band', 'between': ['v0', 'v1'], 'lower': 0.5,
         'upper': 2.0},
        {'type': 'separation', 'name': 'sep', 'between': 'all', 'distance': 0.3},
        {'type': 'expression', 'name': 'wall', 'vehicle': 'all', 'expr': 'y_i - 5'},
        {'type': 'separation', 'name': 'close', 'distance': 0.2,
         'between': {'all': [f'v{k}' for k in range(n - 1, 0, -2)]}},
        {'type': 'reference', 'name': 'ref', 'vehicle': 'v0',
         'inputs': {'single_integrator': {'vx': '0.1'}, 'unicycle': {'v': '0.1'},
                    'constant_speed': {'omega': '0'}}[models[0]]},
        {'type': 'distance_band', 'name': 'tail', 'between': [f'v{n - 2}', f'v{n - 1}'],
         'lower': 0.5, 'upper': 2.0},
    ]
    if graph == 'leader_follower':
        constraints = constraints[1:4]
    doc = {'name': 'families', 'graph': graph, 'dt': 0.05, 'duration': 1.0,
           'vehicles': vehicles, 'constraints': constraints}
    return parse_scenario(doc, 'families')


CASES = [('mixed', dict(n=9)), ('one model', dict(n=7, models=('unicycle',))),
         ('tree', dict(n=8, graph='leader_follower')),
         ('two models', dict(n=4, models=('single_integrator', 'unicycle')))]


@pytest.mark.parametrize('name,kwargs', CASES, ids=[c[0] for c in CASES])
def test_the_arrays_describe_the_members_and_every_consumer_reads_the_same(name, kwargs):
    task = fleet(**kwargs).task
    assert [f.name for f in task.families] == ['sep', 'close']
    for family in task.families:
        check_against(family, task.constraints)           # every member, as described
        members = task.constraints[family.start:family.stop]
        assert {c.family for c in members} == {family.name}
    general = Task(task.vehicles, task.constraints, task.graph)
    assert general.families == ()
    assert general.row_names() == task.row_names()
    assert task.constraint_names() == [c.name for c in task.constraints]
    for test in (lambda c: c.kind == 'inequality', lambda c: len(c.vehicles) == 1,
                 lambda c: c.type_name == 'separation' and c.distance < 0.25):
        assert task.select(test) == [c for c in task.constraints if test(c)]

    # the layout's grouping: the same batch keys, representatives, slots and row names
    for slots in (task.ids, tuple(reversed(task.ids)), task.ids[1:]):
        fast = _grouping(task, task.constraints, slots)
        slow = _grouping(general, general.constraints, slots)
        assert np.array_equal(fast[0], slow[0])
        assert [id(c) for c in fast[1]] == [id(c) for c in slow[1]]
        assert np.array_equal(fast[2], slow[2])
        assert fast[3](task.constraints) == slow[3](general.constraints)

    # the state layout and a motion layout: the same rows, in the same order, same values
    P = task.initial_state() + 0.01 * np.arange(task.n_states)
    for make in (state_layout, lambda t: RowLayout(t, inputs=True)):
        a, b = make(task), make(general)
        assert a.names == b.names and a.report_names == b.report_names
        assert np.array_equal(a.report, b.report)
        assert np.array_equal(a.row_owner, b.row_owner)
        fa, fb = a.fill(P, 0.3, jac=False, inputs=False), b.fill(P, 0.3, jac=False,
                                                                 inputs=False)
        assert np.array_equal(fa.values, fb.values)
        assert np.array_equal(fa.const, fb.const)

    # what the simulator and its recording read: the crowd's pairs, the families' rows, the
    # reference columns, the summary (every entry, the closest pair of each family)
    crowd, slow_crowd = compile_crowd(task), compile_crowd(general)
    for name in ('pair_i', 'pair_j', 'pair_r'):
        assert np.array_equal(getattr(crowd, name), getattr(slow_crowd, name)), name
    assert crowd.pair_i.size == sum(c.type_name == 'separation' for c in task.constraints)
    # the deadlock handler's row -> vehicles table, and who resolution cannot turn
    assert make_handler(task).row_vehicles() == make_handler(general).row_vehicles()
    assert unturned(task) == unturned(general)
    prunable = np.ones(len(state_layout(task).families), dtype=bool)
    fa, fb = family_layout(task, prunable), family_layout(general, prunable)
    assert fa.names == fb.names and np.array_equal(fa.of_row, fb.of_row)
    assert [id(c) for c in fa.constraint] == [id(c) for c in fb.constraint]
    assert np.array_equal(fa.size, fb.size)
    scenario = fleet(**kwargs)
    for rows in ('all', 'families'):
        runs = []
        for t in (task, general):
            sim = Simulator(t, scenario.options, scenario.dt, rows=rows)
            refs = [(c.name, k) for c, k in zip(*sim._reference_columns())]
            assert refs == ([] if t.graph == 'leader_follower' else
                            [('ref', len(t.row_names()) - 3)])
            rec = sim.run(8)
            runs.append((rec, rec.summary(t.constraints, scenario, task=t)))
        (ra, sa), (rb, sb) = runs
        assert list(ra.row_constraints) == list(rb.row_constraints)
        assert sa == {**sb, 'wall_time_s': sa['wall_time_s']}, rows
        assert all(e['closest'] in task.constraint_names() for e in sa['families'])
        if name == 'mixed':         # its vehicles' speeds are bounded: both families found
            assert [e['name'] for e in sa['families']] == ['sep', 'close']


def test_a_family_that_does_not_describe_the_constraints_is_dropped():
    task = fleet(9).task
    shuffled = task.constraints[:1] + task.constraints[2:] + task.constraints[1:2]
    assert Task(task.vehicles, shuffled, task.graph, task.families).families == ()
    # kept where it still describes them: fewer vehicles are refused by the family's ids
    assert len(Task(task.vehicles, task.constraints, task.graph, task.families).families) == 2
    for families in (task.families, ()):     # the same first member named, both ways
        with pytest.raises(CoordError, match="sep_v0_v8 names unknown vehicle 'v8'"):
            Task(task.vehicles[:-1], task.constraints, task.graph, families)


def test_a_member_that_differs_from_the_description_is_named():
    task = fleet(5).task
    family = task.families[0]
    changed = list(task.constraints)
    k = family.start + 2
    changed[k] = changed[k].renamed('sep_other', changed[k].vehicles)
    with pytest.raises(AssertionError, match='member 2 of sep'):
        check_against(family, changed)


def test_a_familys_members_are_made_only_when_asked_for(tmp_path):
    """Reading a fleet (the grid of 100 with separation between all pairs), compiling its
    layouts, simulating and writing the run (recorded by family, as a fleet's is) make
    none of its 4,950 members but the two its checks look at; asked for, a member is the
    same object every time, and the constraints index, slice and iterate as the tuple of
    every member would."""
    from coord_ros.swarms import grid
    from coord_ros.timeseries import write_run
    scenario = parse_scenario(grid(100, duration=0.2), 'grid')
    task = scenario.task
    (sep,) = task.families
    rec = Simulator(task, scenario.options, scenario.dt).run(4)
    assert rec.rows == 'families'
    write_run(tmp_path / 'run', rec, scenario)
    assert sep.size == 4950 and int(sep._cache()[1].sum()) <= len(sep.reps) + 1
    c = task.constraints
    k = sep.start + 17
    assert c[k] is c[k] and c[-1] is c[len(c) - 1] and c[k].name == sep.names[17]
    assert c[k - 3:k + 400] == tuple(c[q] for q in range(k - 3, k + 400))
    every = list(c)
    assert len(every) == len(c) and all(a is b for a, b in zip(every, c))
    check_against(sep, c)                        # name, vehicles, batch key, family
    for q in (0, 5, sep.size - 1):
        member, rep = c[sep.start + q], sep.reps[sep.shape[q]]
        assert {**member.describe(), 'name': rep.name, 'vehicles': list(rep.vehicles)} \
            == rep.describe()
    with pytest.raises(IndexError):
        c[len(c)]


@pytest.mark.parametrize('seed', range(80))
def test_a_name_given_twice_is_found_as_by_hashing_every_name(seed):
    """Pair families named by their pattern (checked without hashing each member) and
    plain constraints, over ids with and without ``'_'`` and names built to collide: the
    parse fails on the first name given twice, in file order, exactly when one is."""
    rng = np.random.default_rng(seed)
    pool = ['a', 'b', 'c', 'd', 'e'] if seed % 2 else ['a', 'b', 'c', 'a_b', 'b_c', 'd']
    ids = list(rng.permutation(pool)[:rng.integers(3, 7)])
    bases = ['sep', 'sep_a', 'sep_b', 'sp']
    lines, made = [], []
    for k in range(rng.integers(1, 5)):
        if rng.random() < 0.5:
            some = list(rng.permutation(ids)[:rng.integers(2, len(ids) + 1)])
            base = str(rng.choice(bases))
            lines.append({'type': 'separation', 'name': base, 'distance': 0.1,
                          'between': {'all': some}})
            made.append([f'{base}_{some[x]}_{some[y]}'
                         for x, y in zip(*np.triu_indices(len(some), 1))])
        else:
            x, y = rng.permutation(ids)[:2]
            name = f'{rng.choice(bases)}_{x}_{y}' if rng.random() < 0.7 else f'p{k}'
            lines.append({'type': 'distance_band', 'name': name, 'between': [str(x), str(y)],
                          'lower': 0.0, 'upper': 50.0})
            made.append([name])
    vehicles = [{'id': str(v), 'model': 'single_integrator', 'initial': [3.0 * k, 0.0],
                 'nominal': {'vx': '0', 'vy': '0'}} for k, v in enumerate(ids)]
    doc = {'name': 'names', 'dt': 0.05, 'duration': 1.0, 'vehicles': vehicles,
           'constraints': lines}
    seen, twice, line = set(), None, None
    for k, names in enumerate(made):           # the first name given before, in file order
        for name in names:
            if name in seen:
                twice, line = name, k
                break
            seen.add(name)
        if twice is not None:
            break
    if twice is None:
        task = parse_scenario(doc, 'names').task
        assert len(task.constraints) == sum(map(len, made))
        for f in task.families:            # the pattern it claims holds
            assert f.patterned and list(f.names) == [
                f'{f.name}_{f.ids[x]}_{f.ids[y]}' for x, y in zip(f.i, f.j)]
        return
    where = re.escape(f"constraints[{line}].name: duplicate constraint name '{twice}'")
    with pytest.raises(ScenarioError, match=where):
        parse_scenario(doc, 'names')


def test_a_task_refuses_a_row_name_given_twice_across_families():
    """The task's own check (a task built in code, not read from a file): a plain
    constraint named as a member of a patterned family is refused, named."""
    task = fleet(5).task
    fam = task.families[0]
    with pytest.raises(CoordError, match=rf"unique \('{fam.names[0]}' twice\)"):
        Task(task.vehicles, list(task.constraints) + [task.constraints[fam.start]],
             task.graph, task.families)


@pytest.mark.parametrize('lead', ['none', 'band', 'reference'])
def test_adjacent_families_of_one_kernel_are_recorded_each_as_by_their_members(lead):
    """Two pair families of equal distance side by side are one layout family (one kernel);
    the recording still tells them apart, as it does reading every member's own family
    (the task without its family arrays): the same families, labels and sizes, whether the
    layout keeps the given order (nothing, or an inequality, before them) or moves an
    equality first."""
    n = 7
    vehicles = [{'id': f'v{k}', 'model': 'single_integrator', 'initial': [float(k), 0.0],
                 'nominal': {'goal': [float(k), 1.0]}} for k in range(n)]
    odd, even = [f'v{k}' for k in range(1, n, 2)], [f'v{k}' for k in range(0, n, 2)]
    constraints = {
        'none': [],
        'band': [{'type': 'distance_band', 'name': 'band', 'between': ['v0', 'v1'],
                  'lower': 0.5, 'upper': 2.0}],
        'reference': [{'type': 'reference', 'name': 'ref', 'vehicle': 'v0',
                       'inputs': {'vx': '0.1'}}]}[lead]
    constraints = constraints + [
        {'type': 'separation', 'name': 'odd', 'between': {'all': odd}, 'distance': 0.3},
        {'type': 'separation', 'name': 'even', 'between': {'all': even}, 'distance': 0.3}]
    task = parse_scenario({'name': 'adjacent', 'graph': 'undirected', 'dt': 0.05,
                           'duration': 1.0, 'vehicles': vehicles,
                           'constraints': constraints}, 'adjacent').task
    assert [f.name for f in task.families] == ['odd', 'even']
    layout = state_layout(task)
    sep = [q for q, f in enumerate(layout.families) if f.constraints[0].type_name ==
           'separation']
    assert len(sep) == 1 and len(layout.families[sep[0]].constraints) == 3 + 6
    general = Task(task.vehicles, task.constraints, task.graph)
    prunable = np.array([f.constraints[0].type_name == 'separation'
                         for f in layout.families])
    fa, fb = family_layout(task, prunable), family_layout(general, prunable)
    assert fa.names == fb.names == ('odd', 'even')
    assert np.array_equal(fa.of_row, fb.of_row) and np.array_equal(fa.size, [3, 6])
    assert [id(c) for c in fa.constraint] == [id(c) for c in fb.constraint]


@pytest.mark.parametrize('ids', ['plain', 'underscored'])
def test_a_member_is_found_by_its_name_as_by_looking_through_the_names(ids):
    """``PairFamily.index_of`` reads a member's place from its name where the family's ids
    hold no '_' (and looks through the names where they do): the same place for every
    member, -1 for a name that is none of them, and the summary names the closest pair's
    vehicles from it."""
    n = 8
    name = (lambda k: f'v{k}') if ids == 'plain' else (lambda k: f'v_{k}')
    vehicles = [{'id': name(k), 'model': 'single_integrator', 'initial': [float(k), 0.0],
                 'nominal': {'goal': [float(k), 1.0]}} for k in range(n)]
    scenario = parse_scenario({
        'name': 'named', 'graph': 'undirected', 'dt': 0.05, 'duration': 1.0,
        'vehicles': vehicles,
        'constraints': [{'type': 'separation', 'name': 'sep', 'between': 'all',
                         'distance': 0.3}]}, 'named')
    family, = scenario.task.families
    assert [family.index_of(m) for m in family.names] == list(range(len(family.names)))
    for other in ('sep_v0_v99', 'sep_v1_v0', 'sep_v_1_v_0', 'sep_', 'band_v0_v1', 'sep_v0',
                  f'sep_{name(0)}_{name(1)}_x'):
        assert other in family.names or family.index_of(other) == -1, other
    rec = Simulator(scenario.task, scenario.options, scenario.dt).run(4)
    entry, = rec.summary(scenario.task.constraints, scenario)['families']
    k = family.names.index(entry['closest'])
    assert entry['vehicles'] == [family.ids[family.i[k]], family.ids[family.j[k]]]
