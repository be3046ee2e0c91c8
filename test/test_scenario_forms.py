"""Scenario forms a newcomer writes: one line for a whole fleet (``vehicle: all``), goals no
motion can reach, initial states a rounding off their equalities, and what the commands say
about each (one line, exit 2 for what cannot run)."""
import json
import math

import numpy as np
import pytest
import yaml

from coord_ros.cli import main
from coord_ros.core.errors import ScenarioError
from coord_ros.core.placement import PLACE_TOL, residuals
from coord_ros.core.progress import goal_line
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate

PILLAR = '0.25 - (x_i - 1.5)**2 - (y_i - 1.0)**2'


def coord(capsys, *args):
    """``coord ARGS`` in this process (the same main as the command): ``(code, out, err)``."""
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def pillar_fleet(**constraint):
    """Three single integrators driving past a round pillar (radius 0.5 m at (1.5, 1)), each
    of their straight paths through it."""
    return {'name': 'pillar', 'dt': 0.05, 'duration': 8.0,
            'vehicles': [{'id': vid, 'model': 'single_integrator', 'initial': [0.0, y],
                          'nominal': {'goal': [3.0, y]}}
                         for vid, y in (('a', 0.7), ('b', 1.15), ('c', 1.3))],
            'constraints': [{'type': 'expression', 'name': 'pillar', 'expr': PILLAR,
                             **constraint}]}


def test_vehicle_all_gives_every_vehicle_its_row_and_every_one_keeps_it():
    scenario = parse_scenario(pillar_fleet(vehicle='all'))
    rows = {c.name: c.vehicles for c in scenario.task.constraints}
    assert rows == {'pillar_a': ('a',), 'pillar_b': ('b',), 'pillar_c': ('c',)}
    assert {c.family for c in scenario.task.constraints} == {'pillar'}
    rec = simulate(scenario)
    X = rec.states[:rec.steps_done + 1]
    for vid in 'abc':
        sl = scenario.task.state_slices[vid]
        gap = np.hypot(X[:, sl.start] - 1.5, X[:, sl.start + 1] - 1.0)
        # every vehicle came to the pillar (the row bound it) and none entered it
        assert gap.min() >= 0.5 - 1e-6, (vid, gap.min())
        assert gap.min() <= 0.52, (vid, gap.min())
    assert rec.summary(scenario.task.constraints, scenario)['max_violation'] <= 1e-9


def test_vehicle_all_of_listed_vehicles_and_its_mistakes():
    scenario = parse_scenario(pillar_fleet(vehicle={'all': ['a', 'c']}))
    assert [c.name for c in scenario.task.constraints] == ['pillar_a', 'pillar_c']
    with pytest.raises(ScenarioError, match=r"vehicle\.all: unknown vehicle 'd'"):
        parse_scenario(pillar_fleet(vehicle={'all': ['a', 'd']}))
    sep = pillar_fleet(vehicle='all')
    sep['constraints'] = [{'type': 'separation', 'vehicle': 'all', 'distance': 0.3}]
    with pytest.raises(ScenarioError, match='couples two vehicles: use between: all'):
        parse_scenario(sep)


BAND = {'type': 'state_band', 'between': 'all', 'state': 'y', 'lower': -1, 'upper': 3}


@pytest.mark.parametrize('constraint, says', [
    ({'type': 'expression', 'between': 'all', 'expr': PILLAR},
     "reads only the first vehicle's states (_i): write vehicle: all"),
    (BAND, 'a state_band constraint is on one vehicle: write vehicle: all')])
def test_between_all_on_a_one_vehicle_family_is_refused_in_one_line(constraint, says):
    doc = pillar_fleet(vehicle='all')
    doc['constraints'] = [constraint]
    with pytest.raises(ScenarioError, match='constraints\\[0\\].between') as err:
        parse_scenario(doc)
    assert says in str(err.value) and '\n' not in str(err.value)


def test_a_pair_formula_still_takes_between_all():
    doc = pillar_fleet(between='all', expr='0.01 - (x_i - x_j)**2 - (y_i - y_j)**2')
    assert len(parse_scenario(doc).task.constraints) == 3


def test_an_unreachable_goal_is_named_by_coord_check(tmp_path, capsys):
    doc = pillar_fleet(vehicle='all')
    doc['vehicles'][1]['nominal'] = {'goal': [1.6, 1.1]}              # inside the pillar
    path = tmp_path / 'inside.yaml'
    path.write_text(yaml.safe_dump(doc))
    code, out, err = coord(capsys, 'check', path)
    assert code == 2 and err.count('\n') == 1, err
    assert 'vehicles[1].nominal.goal: b cannot reach its goal [1.6, 1.1]: pillar_b' in err, err
    band = pillar_fleet(vehicle='all')
    band['vehicles'][0]['nominal'] = {'goal': [3.0, 2.5]}
    band['constraints'].append({'type': 'state_band', 'name': 'lane', 'vehicle': 'a',
                                'state': 'y', 'lower': 0.0, 'upper': 2.0})
    path.write_text(yaml.safe_dump(band))
    code, out, err = coord(capsys, 'check', path)
    assert code == 2 and 'a cannot reach its goal [3, 2.5]: lane.upper' in err, err
    assert 'about 0.5 m past its boundary' in err, err
    # a goal on the boundary, within the goal tolerance, is reachable: not refused
    band['vehicles'][0]['nominal'] = {'goal': [3.0, 2.02]}
    assert parse_scenario(band).task is not None


def triangle(y_top=0.866, **top):
    return {'name': 'triangle', 'dt': 0.05, 'duration': 1.0, **top,
            'vehicles': [{'id': vid, 'model': 'single_integrator', 'initial': p,
                          'nominal': {'vx': '0.2', 'vy': '0'}}
                         for vid, p in (('a', [0, 0]), ('b', [1, 0]), ('c', [0.5, y_top]))],
            'constraints': [{'type': 'distance', 'name': n, 'between': list(pair),
                             'distance': 1.0}
                            for n, pair in (('ab', 'ab'), ('bc', 'bc'), ('ca', 'ca'))]}


def test_an_initial_state_a_rounding_off_is_placed_and_the_move_reported(tmp_path, capsys):
    scenario = parse_scenario(triangle())
    placed = scenario.placement
    assert placed is not None and 1e-5 < placed.before <= PLACE_TOL
    assert placed.after <= 1e-6
    P = scenario.task.initial_state()
    assert max(abs(v) for _, v in residuals(scenario.task, P)) <= 1e-6
    # the least move: about the 1.0e-4 m the 0.866 rounding misses sqrt(3)/2 by, shared
    assert sum(placed.moved.values()) < 2e-4 and set(placed.moved) <= {'a', 'b', 'c'}
    assert math.isclose(P[5], math.sqrt(3) / 2, abs_tol=2e-4)
    path = tmp_path / 'triangle.yaml'
    path.write_text(yaml.safe_dump(triangle()))
    code, out, err = coord(capsys, 'check', path)
    assert code == 0 and err.startswith('coord: note: placed the initial state on its '
                                        'equality rows'), err
    assert all(f'{vid} ' in err for vid in placed.moved), err
    code, out, err = coord(capsys, 'sim', path, '--out', tmp_path / 'run', '--no-progress')
    assert code == 0, err
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['placement']['moved'] == pytest.approx(placed.moved)


@pytest.mark.parametrize('y_top, top, says', [
    (0.8, {}, 'violates bc (equality): value -0.055, needs = 0 (tolerance 1e-06; beyond 0.01'),
    (0.866, {'place_initial': False}, 'place_initial is false')])
def test_an_initial_state_far_off_or_not_to_be_placed_is_refused(y_top, top, says):
    with pytest.raises(ScenarioError, match='vehicles: the initial state') as err:
        parse_scenario(triangle(y_top, **top))
    assert says in str(err.value), err.value


def test_the_goal_line_says_how_close_the_rest_came():
    goals = {'total': 3, 'reached': 1, 'last_time_reached': 2.0,
             'vehicles': {'a': {'reached': True, 'final_distance': 0.01},
                          'b': {'reached': False, 'final_distance': 0.32},
                          'c': {'reached': False, 'final_distance': 0.2}}}
    assert goal_line(goals, []) == 'goals: 1 of 3 reached (the rest within 0.32 m of their goals)'
    goals['vehicles']['c'] = {'reached': True, 'final_distance': 0.0}
    goals['reached'] = 2
    assert goal_line(goals, []) == 'goals: 2 of 3 reached (the other within 0.32 m of its goal)'
    goals['vehicles'] = {'b': {'reached': False, 'final_distance': 0.5}}
    goals.update(total=1, reached=0)
    deadlock = {'end': None, 'vehicles': ['b'], 'rows': ['sep_a_b'], 'start': 2.0}
    assert goal_line(goals, [deadlock]) == ('goals: 0 of 1 reached (0.50 m from its goal); '
                                            'deadlock from t = 2.0 s: b (sep_a_b)')


def test_a_misspelt_goal_is_offered_and_the_summary_says_wall_time(tmp_path, capsys):
    doc = pillar_fleet(vehicle='all')
    doc['vehicles'][0]['nominal'] = {'gaol': [3, 0.7]}
    path = tmp_path / 'gaol.yaml'
    path.write_text(yaml.safe_dump(doc))
    code, out, err = coord(capsys, 'check', path)
    assert code == 2 and ('or goal: [x, y] with position, heading, speed, bias); did you '
                          "mean 'goal'?") in err, err
    path.write_text(yaml.safe_dump(triangle()))
    code, out, err = coord(capsys, 'sim', path, '--out', tmp_path / 'r', '--no-progress')
    assert 'triangle: 21 steps (1 s simulated) in ' in out and ' s wall time, ' in out, out


def test_help_texts_are_whole_sentences_in_plain_words():
    import subprocess
    import sys
    from coord_ros.helptext import plain, summary
    assert plain('see :class:`~coord_ros.core.task.Task` and ``dt``, :mod:`coord_ros.bag`') \
        == 'see Task and dt, coord_ros.bag'
    assert summary('``a``: one\nsentence.\n\nmore') == 'a: one sentence.'
    proc = subprocess.run([sys.executable, '-m', 'coord_ros.nodes.manager', '--help'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = ' '.join(proc.stdout.split())
    assert ("bringup_manager: what coord bringup does besides starting the robots' processes, "
            'for the launch file') in text and '``' not in text, text
    assert text.split(' positional arguments:')[0].endswith('.'), text


def test_a_constraint_takes_its_models_from_the_vehicles():
    from coord_ros.core.constraints import Separation, StateBand
    from coord_ros.core.models import SingleIntegrator
    from coord_ros.core.task import Task, Vehicle
    m = SingleIntegrator()
    a, b = Vehicle('a', m, (0.0, 0.0)), Vehicle('b', m, (1.0, 0.0))
    sep = Separation.of(a, b, distance=0.5)
    band = StateBand.of(a, state='y', lower=-1.0, upper=1.0)
    task = Task([a, b], [sep, band])
    assert (sep.name, sep.vehicles, sep.models) == ('separation_a_b', ('a', 'b'), (m, m))
    assert band.name == 'state_band_a'
    # the same rows as the constraint written out
    written = Separation('s', ('a', 'b'), (m, m), distance=0.5)
    ev, ew = sep.evaluate([0.0, 0.0], [0.3, 0.1]), written.evaluate([0.0, 0.0], [0.3, 0.1])
    assert ev.value == ew.value and ev.jac_i == ew.jac_i
    assert task.by_id['a'].model is m


def test_a_pair_family_of_two_models_equals_one_constraint_per_pair():
    """``between: all`` over single integrators and unicycles reads the line once per pair
    of models and renames it for the other pairs: every pair's constraint has its own name
    and vehicles and evaluates exactly as a constraint built for that pair alone."""
    import numpy as np
    from coord_ros.core.constraints import Separation
    from coord_ros.core.scenario import parse_scenario
    from coord_ros.swarms import grid
    scenario = parse_scenario(grid(9, 'mixed'), 'grid')
    task = scenario.task
    pairs = [c for c in task.constraints if c.family == 'sep']
    assert len(pairs) == 36 and len({c.name for c in pairs}) == 36
    states = task.split(task.initial_state())
    for c in pairs:
        a, b = c.vehicles
        assert c.name == f'sep_{a}_{b}'
        alone = Separation(c.name, (a, b), (task.by_id[a].model, task.by_id[b].model), 0.3)
        assert c.batch_key() == alone.batch_key()
        got, want = (x.evaluate(states[a], states[b]) for x in (c, alone))
        np.testing.assert_array_equal(got.value, want.value)
        np.testing.assert_array_equal(got.jac_i, want.jac_i)
        np.testing.assert_array_equal(got.jac_j, want.jac_j)
