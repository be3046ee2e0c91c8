"""Deadlock of the safety filter: progress, detection from the KKT conditions, resolution
(coord_ros.core.deadlock, coord_ros.core.progress; README: Deadlocks)."""
import math

import numpy as np
import pytest
from scipy.spatial.distance import pdist
from shipped_runs import shipped_run
import yaml

from coord_ros.cli import main
from coord_ros.core.centralized import CentralizedController
from coord_ros.core.deadlock import (compile_crowd, contact_normals, DeadlockOptions,
                                     intended_velocity, intent, make_handler, slide_turns,
                                     turn_nominal,
                                     turned_velocity)
from coord_ros.core.errors import ScenarioError
from coord_ros.core.models.planar import HEADING, HOLONOMIC
from coord_ros.core.motion import MotionOptions
from coord_ros.core.progress import goal_distances, GOAL_TOLERANCE
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate, Simulator
from coord_ros.paths import shipped_scenarios
from coord_ros.swarms import antipodal_swap, late_planner, random_crowd, turn_then_drive
from helpers import each_vehicle_equals_bulk


def _min_pair_distance(task, states):
    """The smallest distance between any two vehicles at each recorded state (brute force)."""
    xy = np.stack([states[:, [task.state_slices[v.id].start, task.state_slices[v.id].start + 1]]
                   for v in task.vehicles], axis=1)                     # (K, N, 2)
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    n = d.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=(1, 2))


@pytest.mark.parametrize('n, mix, duration', [
    (8, 'single_integrator', 14.0), (8, 'unicycle', 14.0), (8, 'mixed', 14.0),
    (16, 'mixed', 14.0), (32, 'mixed', 18.0)])
def test_resolution_gets_every_vehicle_of_a_swap_home_and_keeps_every_pair_apart(n, mix,
                                                                                 duration):
    scenario = parse_scenario(antipodal_swap(n, mix, duration=duration))
    rec = simulate(scenario)
    summary = rec.summary(scenario.task.constraints, scenario)
    goals = summary['goals']
    assert goals['reached'] == goals['total'] == n, goals
    assert max(v['final_distance'] for v in goals['vehicles'].values()) <= GOAL_TOLERANCE
    assert summary['deadlocks'] == []
    assert summary['feasible_steps'] == summary['steps']
    assert _min_pair_distance(scenario.task, rec.states[:rec.steps_done]).min() >= 0.3 - 1e-6


@pytest.mark.parametrize('mix, distributed', [
    ('car_and_single_integrator', False), ('car', False), ('car_and_boat', False),
    ('car_and_boat', True)])
def test_resolution_turns_cars_and_a_users_own_model_by_what_their_inputs_do(
        mix, distributed):
    """Cars (steering rate inputs, steering within 0.6 rad) and boats written as a generic
    model (a unicycle in a current, steered by formulas of its own: no goal key) are turned
    through how their inputs carry planar motion: every one gets within the goal tolerance
    of its antipodal point, and every pair keeps its distance at every step (brute force).
    Without resolution the same swap deadlocks, and detection says which vehicles."""
    doc = antipodal_swap(8, mix, duration=12.0)
    doc['controller']['distributed'] = distributed
    goals = np.array([[-v['initial'][0], -v['initial'][1]] for v in doc['vehicles']])
    scenario = parse_scenario(doc)
    rec = simulate(scenario)
    task, states = scenario.task, rec.states[:rec.steps_done]
    xy = np.array([states[-1][task.state_slices[v.id]][:2] for v in task.vehicles])
    assert np.max(np.linalg.norm(xy - goals, axis=1)) <= GOAL_TOLERANCE
    summary = rec.summary(task.constraints, scenario)
    assert summary['deadlocks'] == [] and summary['feasible_steps'] == summary['steps']
    assert _min_pair_distance(task, states).min() >= 0.3 - 1e-6
    if distributed:
        return
    doc.update(duration=5.0)
    doc['controller']['deadlock'] = 'report'
    scenario = parse_scenario(doc)
    (held,) = simulate(scenario).summary(scenario.task.constraints, scenario)['deadlocks']
    assert held['vehicles'] == list(task.ids) and held['end'] is None and held['start'] < 3.0


@pytest.mark.parametrize('seed', [0, 1])
def test_a_dense_crowd_of_unicycles_with_random_goals_all_arrive(seed):
    """30 unicycles at one per 1.2 m^2, random headings and goals: every one arrives, and
    every pair keeps its distance at every step (brute force)."""
    scenario = parse_scenario(random_crowd(30, 'unicycle', area=1.2, seed=seed,
                                           duration=40.0))
    rec = simulate(scenario)
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['goals']['reached'] == 30, summary['goals']
    assert not [d for d in summary['deadlocks'] if d['end'] is None]
    assert summary['feasible_steps'] == summary['steps']
    assert _min_pair_distance(scenario.task, rec.states[:rec.steps_done]).min() >= 0.3 - 1e-6


def test_the_distributed_swap_of_forty_arrives_within_1_5x_the_centralized_one():
    """Half unicycles, each vehicle deciding its own motion from its own rows: its deadlock
    resolution gets all 40 home, the last no later than 1.5 times the centralized run's
    last arrival."""
    last = {}
    for distributed in (False, True):
        doc = antipodal_swap(40, 'mixed', duration=25.0, dt=0.05)
        doc['controller']['distributed'] = distributed
        scenario = parse_scenario(doc)
        rec = simulate(scenario)
        summary = rec.summary(scenario.task.constraints, scenario)
        assert summary['goals']['reached'] == 40, (distributed, summary['goals'])
        assert (_min_pair_distance(scenario.task, rec.states[:rec.steps_done]).min()
                >= 0.3 - 1e-6)
        last[distributed] = summary['goals']['last_time_reached']
    assert last[True] <= 1.5 * last[False], last


def test_a_closed_ring_of_stuck_vehicles_sends_back_a_scattered_few():
    """Forty vehicles on a ring at contact, each heading for its antipode and none able to
    move (each one's own QP forbids closing on the one ahead, so the ring can neither turn
    nor shrink): after a window stuck, some of them turn back, no two that touch, each one
    outranking every stuck partner it touches, and the choice is the same with the task's
    vehicles listed in another order (it is made from the ids alone)."""
    n = 40
    radius = 0.301 / (2 * math.sin(math.pi / n))
    chosen = []
    for order in (slice(None), slice(None, None, -1)):
        doc = antipodal_swap(n, 'mixed', radius=radius)
        doc['vehicles'] = doc['vehicles'][order]
        task = parse_scenario(doc).task
        handler = make_handler(task, DeadlockOptions(mode='resolve'))
        crowd = handler.crowd
        P = task.initial_state()
        u = np.zeros(len(task.input_names))
        xy = np.column_stack([P[crowd.ix], P[crowd.iy]])
        # the go-to-point nominal at speed 1 (the unicycles face their goals, the centre)
        way = -xy / np.linalg.norm(xy, axis=1, keepdims=True)
        for k in range(n):
            if crowd.way[k] == HOLONOMIC:
                u[crowd.iu[k]:crowd.iu[k] + 2] = way[k]
            else:
                u[crowd.iu[k]] = 1.0
        for step in range(15):                   # held where they are for 0.7 s
            handler.nominal(P, step * 0.05, u)
        back = handler.giving_way > 0.7
        assert 0 < back.sum() < n / 2, back.sum()
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        touching = (d <= 0.3 + 0.1) & ~np.eye(n, dtype=bool)
        assert not (touching & back[:, None] & back[None]).any()
        for k in np.flatnonzero(back):
            assert (crowd.rank[k] > crowd.rank[touching[k]]).all()
        chosen.append({crowd.ids[k] for k in np.flatnonzero(back)})
    assert chosen[0] == chosen[1]


def test_each_robots_own_controller_sends_back_whom_the_bulk_step_does():
    """A ring of 24 at contact with the distributed filter: each vehicle's own controller
    (its local task alone: its own pairs, not its partners' other pairs) equals the bulk
    step at every step to 1e-9 while some of the ring turn back."""
    from coord_ros.core.distributed import VehicleController
    n = 24
    doc = antipodal_swap(n, 'mixed', radius=0.301 / (2 * math.sin(math.pi / n)),
                         duration=4.0, dt=0.05)
    doc['controller']['distributed'] = True
    scenario = parse_scenario(doc)
    task = scenario.task
    rec = Simulator.from_scenario(scenario).run(int(round(4.0 / scenario.dt)))
    own = {vid: VehicleController(task, vid, scenario.options) for vid in task.ids}
    back = []                         # how many turn back at each step, by their own say

    def watch(k, t):
        back.append(sum(t < ctl.controller.deadlock.giving_way[
            ctl.controller.deadlock.crowd.ids.index(vid)] for vid, ctl in own.items()))
    each_vehicle_equals_bulk(task, scenario.options, rec, own, watch)
    assert max(back) > 0


def test_the_distributed_swap_of_a_hundred_and_fifty_gets_through_the_centre():
    """150 vehicles, half unicycles, each deciding its own motion from its own rows, meet in
    a closed ring round the centre that their own QPs cannot turn (without the ring rule all
    150 stayed held there for good): the ring breaks up and every one arrives, every pair
    at least 0.3 m apart at every step."""
    doc = antipodal_swap(150, 'mixed', duration=75.0, dt=0.05)
    doc['controller']['distributed'] = True
    scenario = parse_scenario(doc)
    rec = simulate(scenario)
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['goals']['reached'] == 150, summary['goals']
    assert not [d for d in summary['deadlocks'] if d['end'] is None]
    assert summary['feasible_steps'] == summary['steps']
    task = scenario.task
    xy = [[task.state_slices[v.id].start + c for c in (0, 1)] for v in task.vehicles]
    closest = min(pdist(state[xy]).min() for state in rec.states[:rec.steps_done])
    assert closest >= 0.3 - 1e-6, closest


def test_a_unicycle_pointed_at_its_partner_is_steered_along_the_tangent():
    """Two unicycles touching head-on: turned right by beta, each still points into the
    other, which the filter cancels and the heading law does not see. The slide turn points
    each along the tangent (at right angles to its partner), on the side it leans to."""
    doc = antipodal_swap(2, 'unicycle', radius=0.1505)
    task = parse_scenario(doc).task
    crowd = compile_crowd(task)
    P = task.initial_state()
    P[2] += 0.5                                     # u0 faces 0.5 rad left of u1
    u = np.array([1.0, 0.0, 1.0, 0.0])              # each drives straight on
    beta = np.array([0.3, 0.3])
    w = intended_velocity(crowd, P, u)
    psi = contact_normals(crowd, P, turned_velocity(w, beta))
    assert np.allclose(psi[:, 0], [math.pi, 0.0], atol=1e-9)     # towards each other
    heading = intent(crowd, P, u)
    extra = slide_turns(crowd, P, heading, beta, psi)
    heading = P[[2, 5]] - beta - extra              # where the turned nominals now head
    free = np.full_like(psi, np.nan)
    assert np.allclose(np.cos(heading - psi[:, 0]), 0.0, atol=1e-9)
    # u0, 0.2 rad left of its partner after the turn, goes left; u1 (0.3 rad right) right
    assert math.isclose(math.sin(heading[0] - psi[0, 0]), 1.0)
    assert math.isclose(math.sin(heading[1] - psi[1, 0]), -1.0)
    # a vehicle whose turned direction already runs free is not turned further
    assert np.array_equal(slide_turns(crowd, P, intent(crowd, P, u), beta, free), np.zeros(2))


@pytest.mark.parametrize('late', [0, 1, 2, 4])
@pytest.mark.parametrize('side', [-0.5, -0.8, -1.1])
def test_a_unicycle_behind_a_partner_parked_at_its_goal_slides_round_it(side, late):
    """A unicycle whose way runs through a partner parked at its goal, touching it on its
    right, its planner's commands ``late`` steps (of 50 ms) late: it slides round the partner
    and gets home, both keeping their distance. With the planner's heading gain read at no
    lag (0.25-0.6 for 2) it swung between turning into its partner and sliding, and stood
    there for good once its commands came a step late."""
    goal = (-0.707, 0.707)
    x, y = 0.303 * math.cos(side), 1.0 + 0.303 * math.sin(side)
    doc = {'name': 'parked', 'graph': 'undirected', 'dt': 0.05, 'duration': 20.0,
           'controller': {'distributed': True, 'deadlock': 'resolve'},
           'vehicles': [{'id': 'r1', 'model': 'unicycle', 'nominal': 'topic',
                         'initial': [x, y, math.atan2(goal[1] - y, goal[0] - x)],
                         'limits': {'v': [-0.5, 0.5], 'omega': [-2.0, 2.0]}},
                        {'id': 'r2', 'model': 'unicycle', 'nominal': 'topic',
                         'initial': [0.0, 1.0, 0.0],
                         'limits': {'v': [-0.5, 0.5], 'omega': [-2.0, 2.0]}}],
           'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}
    scenario = parse_scenario(doc)
    sim = late_planner(scenario, {'r1': goal, 'r2': (0.0, 1.0)}, late)
    rec = sim.run(int(round(20.0 / scenario.dt)))
    S = np.asarray(rec.states)
    home = np.hypot(S[:, 0] - goal[0], S[:, 1] - goal[1]) <= 0.1
    assert home.any(), S[-1]
    assert np.asarray(rec.t)[np.argmax(home)] <= 18.0
    assert _min_pair_distance(scenario.task, S).min() >= 0.3 - 1e-3


def test_without_resolution_the_eight_swap_deadlocks_and_is_reported_within_a_second():
    scenario = parse_scenario(antipodal_swap(8, 'single_integrator', duration=8.0,
                                             deadlock='report'))
    sim = Simulator.from_scenario(scenario)
    first_seen = None
    P = scenario.task.initial_state()
    for k in range(801):            # step by step, as an API user would watch it
        t = k * scenario.dt
        step = sim.controller.control(P, t)
        if step.deadlocks and first_seen is None:
            first_seen = (t, step.deadlocks[0])
        P = sim.advance(P, step.inputs)
    assert first_seen is not None
    t_seen, deadlock = first_seen
    assert t_seen - deadlock.start <= 1.0
    assert set(deadlock.vehicles) == {f's{k}' for k in range(8)}
    assert all(r.startswith('sep_') for r in deadlock.rows) and deadlock.rows
    assert deadlock.kkt_residual <= 0.2
    # it lasts: the crowd is still held at the end, short of every goal
    dist = goal_distances(scenario.task, P[None, :])[0]
    assert np.all(dist > 2.0)
    assert sim.controller.deadlocks and sim.controller.deadlocks[0].end is None


def test_coord_sim_says_the_goals_were_not_reached_and_exits_1(tmp_path, capsys):
    doc = antipodal_swap(8, 'single_integrator', duration=6.0, deadlock='report')
    path = tmp_path / 'swap8.yaml'
    path.write_text(yaml.safe_dump(doc))
    code = main(['sim', str(path), '--out', str(tmp_path / 'run'), '--no-progress'])
    out = capsys.readouterr().out
    assert code == 1
    assert 'goals: 0 of 8 reached (all within ' in out and 's0, s1' in out
    assert ' m of their goals); deadlock from t = ' in out, out
    import json
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    (d,) = summary['deadlocks']
    assert d['end'] is None and len(d['vehicles']) == 8 and d['start'] < 4.0
    assert not any(v['reached'] for v in summary['goals']['vehicles'].values())
    # resolved, the same swap arrives: exit 0 and the line says by when
    doc['controller']['deadlock'] = 'resolve'
    doc['duration'] = 12.0
    path.write_text(yaml.safe_dump(doc))
    code = main(['sim', str(path), '--out', str(tmp_path / 'run2'), '--no-progress'])
    out = capsys.readouterr().out
    assert code == 0 and 'goals: 8 of 8 reached by t = ' in out


@pytest.mark.parametrize('n, mix, gain, given', [
    (8, 'unicycle', 4.0, 'law'), (8, 'mixed', 4.0, 'numbers'), (16, 'unicycle', 8.0, 'law'),
    (16, 'unicycle', 8.0, 'numbers')])
def test_resolution_works_on_the_users_own_nominal_through_the_api(n, mix, gain, given):
    """A user's own turn-then-drive controller with a heading gain the resolution is not
    told (its setting stays the default 2): given as a law ``nominal(P, t)``, the way it
    heads for is read from it; given as numbers each step, its gain is read from how its
    turn rate answers the heading. Either way every vehicle arrives."""
    doc = antipodal_swap(n, mix)
    for v in doc['vehicles']:          # no scenario nominal: the user's controller drives
        del v['nominal']
    task = parse_scenario(doc).task
    goals = {v.id: (-v.initial[0], -v.initial[1]) for v in task.vehicles}
    user = turn_then_drive(task, goals, heading_gain=gain)
    options = MotionOptions()
    assert options.deadlock.heading_gain == 2.0
    safety = CentralizedController(task, options)
    sim = Simulator(task, options, 0.01)
    P = task.initial_state()
    closest = np.inf
    for k in range(1400):
        nominal = (lambda P, t: user(P)) if given == 'law' else user(P)
        motion = safety.step(P, 0.01 * k, nominal=nominal)
        P = sim.advance(P, motion.inputs)
        closest = min(closest, _min_pair_distance(task, P[None, :])[0])
    goals = np.array([(-v.initial[0], -v.initial[1]) for v in task.vehicles])
    xy = np.array([P[task.state_slices[v.id]][:2] for v in task.vehicles])
    assert np.max(np.linalg.norm(xy - goals, axis=1)) <= GOAL_TOLERANCE
    assert closest >= 0.3 - 1e-6
    assert safety.deadlock.log() == []


#: Shipped scenarios whose vehicles hold each other for a while (and are turned free).
MEET_HEAD_ON = {'doorway_six'}


def test_no_shipped_scenario_reports_a_deadlock():
    """The paper's cases (trees and undirected tasks) and the shipped swarms: no deadlock;
    the shipped goals are all reached. In a door that admits one vehicle at a time, holds
    are detected and every one of them ends."""
    for name in shipped_scenarios():
        scenario, rec = shipped_run(name)
        summary = rec.summary(scenario.task.constraints, scenario)
        if name in MEET_HEAD_ON:
            assert summary['deadlocks'], name
            assert all(d['end'] is not None for d in summary['deadlocks']), name
        else:
            assert summary['deadlocks'] == [], name
        goals = summary['goals']
        assert goals['reached'] == goals['total'], (name, goals)


def test_a_run_is_deterministic():
    scenario = parse_scenario(antipodal_swap(8, 'mixed', duration=4.0))
    a, b = simulate(scenario), simulate(scenario)
    assert np.array_equal(a.states, b.states)


def test_turning_a_nominal_right():
    task = parse_scenario(antipodal_swap(2, 'mixed')).task
    crowd = compile_crowd(task, DeadlockOptions(heading_gain=4.0))
    assert crowd.way == (HOLONOMIC, HEADING)
    P = task.initial_state()
    u = np.array([-1.0, 0.0, 1.0, 0.0])          # s0 at (3, 0) heading left; u1 drives
    assert np.array_equal(turn_nominal(crowd, P, u, np.zeros(2)), u)   # beta 0: unchanged
    out = turn_nominal(crowd, P, u, np.array([0.5, 0.5]))
    # the single integrator's velocity keeps its length and turns clockwise (to the right)
    assert math.hypot(*out[:2]) == pytest.approx(1.0)
    assert math.atan2(out[1], out[0]) == pytest.approx(math.pi - 0.5)   # west, turned north
    # the unicycle turns right at k_h beta, its speed kept for the turned direction
    assert out[3] == pytest.approx(-4.0 * 0.5)
    assert out[2] == pytest.approx(1.0 * math.cos(0.5))


def test_no_deadlock_for_arrived_vehicles_or_a_zero_nominal():
    # two single integrators pressed together by nothing: zero nominal, at the separation
    doc = {'graph': 'undirected', 'dt': 0.01, 'duration': 2.0,
           'controller': {'deadlock': 'report'},
           'vehicles': [{'id': 'a', 'model': 'single_integrator', 'initial': [0, 0]},
                        {'id': 'b', 'model': 'single_integrator', 'initial': [0.31, 0]}],
           'constraints': [{'type': 'separation', 'between': ['a', 'b'], 'distance': 0.3}]}
    rec = simulate(parse_scenario(doc))
    assert rec.deadlocks == []
    # a resolved swap runs on after every vehicle arrived: no deadlock at the goals
    scenario = parse_scenario(antipodal_swap(8, 'single_integrator', duration=14.0))
    rec = simulate(scenario)
    assert rec.deadlocks == []
    assert np.all(goal_distances(scenario.task, rec.states[rec.steps_done - 1:rec.steps_done])
                  <= GOAL_TOLERANCE)


def test_scenario_deadlock_settings_are_read_and_checked():
    doc = antipodal_swap(2, 'single_integrator')
    for value, mode in (('report', 'report'), ('off', 'off'), (False, 'off'),
                        ({'mode': 'resolve', 'turn_max': 1.0}, 'resolve')):
        doc['controller']['deadlock'] = value
        options = parse_scenario(doc).options.deadlock
        assert options.mode == mode
    assert options.turn_max == 1.0
    doc['controller']['deadlock'] = 'sometimes'
    with pytest.raises(ScenarioError, match=r'controller.deadlock.mode: must be one of '
                                            r'resolve, report, off'):
        parse_scenario(doc)
    doc['controller']['deadlock'] = {'turn_max': 2.0}
    with pytest.raises(ScenarioError, match='turn_max must be at most pi/2'):
        parse_scenario(doc)
    doc['controller']['deadlock'] = {'trun_max': 1.0}
    with pytest.raises(ScenarioError, match="did you mean 'turn_max'"):
        parse_scenario(doc)
    doc['controller']['deadlock'] = 'off'
    doc['goal_tolerance'] = 0.2
    assert parse_scenario(doc).goal_tolerance == 0.2


def test_coord_plot_draws_goals_and_the_distance_to_goal(tmp_path, capsys):
    doc = antipodal_swap(8, 'mixed', duration=3.0, deadlock='report')
    path = tmp_path / 'swap.yaml'
    path.write_text(yaml.safe_dump(doc))
    main(['sim', str(path), '--out', str(tmp_path / 'run'), '--no-progress'])
    assert main(['plot', str(tmp_path / 'run'), '--out', str(tmp_path / 'figs')]) == 0
    written = capsys.readouterr().out.split()
    assert str(tmp_path / 'figs' / 'goals.png') in written
    assert (tmp_path / 'figs' / 'goals.png').stat().st_size > 10_000
    # a run without goals draws no goals figure
    main(['sim', 'two_unicycles', '--out', str(tmp_path / 'run2'), '--no-progress',
          '--duration', '0.5'])
    main(['plot', str(tmp_path / 'run2'), '--out', str(tmp_path / 'figs2')])
    assert not (tmp_path / 'figs2' / 'goals.png').exists()


def test_a_follower_held_against_its_still_leader_is_a_deadlock_in_a_tree():
    """Trees are checked too: a follower whose own nominal drives it into its leader, which
    stands still, is held at the band's lower bound and reported with that row."""
    doc = {'graph': 'leader_follower', 'dt': 0.01, 'duration': 3.0,
           'vehicles': [
               {'id': 'lead', 'model': 'single_integrator', 'initial': [1.0, 0.0]},
               {'id': 'fol', 'model': 'single_integrator', 'initial': [0.0, 0.0],
                'leader': 'lead', 'nominal': {'vx': '1.0', 'vy': '0'}}],
           'constraints': [{'type': 'distance_band', 'name': 'band', 'between': ['lead', 'fol'],
                            'lower': 0.5, 'upper': 2.0}]}
    rec = simulate(parse_scenario(doc))
    (deadlock,) = rec.deadlocks
    assert deadlock.vehicles == ('fol',) and deadlock.rows == ('band.lower',)
    assert deadlock.end is None and deadlock.kkt_residual <= 0.2
    assert 0.25 < deadlock.start < 2.0
    # the same follower given a way out (its nominal also slides sideways) is not held
    doc['vehicles'][1]['nominal'] = {'vx': '1.0', 'vy': '0.5'}
    assert simulate(parse_scenario(doc)).deadlocks == []


def test_the_held_test_on_floats_equals_the_bulk_one():
    from coord_ros.core.deadlock import held_vehicles
    rng = np.random.default_rng(3)
    doc = antipodal_swap(12, 'mixed')
    doc['constraints'][0]['between'] = {'all': [v['id'] for v in doc['vehicles']]}
    doc['vehicles'].append({'id': 'boat', 'model': 'generic', 'states': ['a'], 'inputs': ['w'],
                            'fields': [['1']], 'initial': [0.0]})
    task = parse_scenario(doc).task
    crowd = compile_crowd(task)
    options = DeadlockOptions()
    seen = set()
    for _ in range(300):
        p_nom = rng.normal(size=task.n_states) * rng.choice([0.01, 1.0])
        p = p_nom * rng.choice([0.0, 0.05, 0.5], size=task.n_states)
        small = held_vehicles(crowd, p_nom, p, options, bulk=False)
        assert np.array_equal(small, held_vehicles(crowd, p_nom, p, options, bulk=True))
        assert not small[-1]                      # no planar states: never held
        seen.update(small.tolist())
    assert seen == {True, False}


def test_held_groups_are_the_connected_components_of_their_rows():
    """The groups the balance test weighs (3,000 random cases): they partition the held
    vehicles, ascending and in order of their first vehicle; no row joins two groups; and
    each group is connected through the rows joining two of its vehicles."""
    from coord_ros.core.deadlock import _groups
    rng = np.random.default_rng(4)
    for _ in range(3000):
        n = int(rng.integers(1, 40))
        members = np.sort(rng.choice(n, size=int(rng.integers(0, n + 1)), replace=False))
        R = int(rng.integers(0, 60))
        ri, rj = rng.integers(-1, n, R), rng.integers(-1, n, R)
        groups = _groups(members, ri, rj)
        assert np.array_equal(np.sort(np.concatenate(groups or [np.zeros(0, int)])), members)
        assert all(np.all(np.diff(g) > 0) for g in groups)
        assert [g[0] for g in groups] == sorted(g[0] for g in groups)
        label = {int(k): q for q, g in enumerate(groups) for k in g}
        for a, b in zip(ri.tolist(), rj.tolist()):
            if a in label and b in label:
                assert label[a] == label[b]
        for g in groups:                       # connected: a search from its first vehicle
            seen, todo = {int(g[0])}, [int(g[0])]
            while todo:
                k = todo.pop()
                for a, b in zip(ri.tolist(), rj.tolist()):
                    for x, y in ((a, b), (b, a)):
                        if x == k and y in label and y not in seen:
                            seen.add(y)
                            todo.append(y)
            assert seen == set(g.tolist())


def test_this_steps_groups_join_the_open_episodes_they_share_a_vehicle_with():
    """The episodes a step's balanced groups continue, on random disjoint groups and open
    episodes: each joined cluster is exactly a connected component of the groups and
    episodes by shared vehicles (found here pairwise until nothing changes), with the union
    of their vehicles and rows, the earliest start, the largest residual, the last time held,
    and the episode it continues only where it continues exactly one."""
    from coord_ros.core.deadlock import Deadlock
    task = parse_scenario(antipodal_swap(40, 'single_integrator'), 's').task
    handler = make_handler(task)
    n, t = len(task.ids), 7.0
    rng = np.random.default_rng(4)
    joins = 0
    for trial in range(300):
        def disjoint(count, of):
            out, cut = [], rng.permutation(of)
            for part in np.array_split(cut, count):
                if part.size:
                    out.append(np.sort(part[:rng.integers(1, part.size + 1)]))
            return out
        vehicles = rng.permutation(n)[:rng.integers(0, n)]
        groups = [(m, rng.integers(0, 500, rng.integers(0, 6)), float(rng.random()))
                  for m in disjoint(int(rng.integers(1, 8)), vehicles)] if vehicles.size else []
        handler.held_since = np.where(rng.random(n) < 0.9, rng.uniform(0, t, n), np.nan)
        for m, _, _ in groups:
            handler.held_since[m[0]] = rng.uniform(0, t)       # held: not all nan
        handler._open = [(Deadlock(tuple(task.ids[k] for k in m), (), float(rng.uniform(0, t)),
                                   None, float(rng.random())), float(rng.uniform(0, t)),
                          set(m.tolist()), set(rng.integers(0, 500, 3).tolist()))
                         for m in disjoint(int(rng.integers(1, 5)), rng.permutation(n)[:20])]
        got = handler._join(t, groups, lambda rows: list(np.asarray(rows).tolist()))
        # the reference: every cluster, merged pairwise while two share a vehicle
        ref = [(set(m.tolist()), set(r.tolist()), float(np.nanmin(handler.held_since[m])), k,
                t, [None], 1) for m, r, k in groups]
        ref += [(v, r, e.start, e.kkt_residual, last, [e], 1)
                for e, last, v, r in handler._open]
        merged = True
        while merged:
            merged = False
            for a in range(len(ref)):
                b = next((b for b in range(a + 1, len(ref)) if ref[a][0] & ref[b][0]), None)
                if b is not None:
                    va, ra, sa, ka, la, ea, na = ref[a]
                    vb, rb, sb, kb, lb, eb, nb = ref.pop(b)
                    ref[a] = (va | vb, ra | rb, min(sa, sb), max(ka, kb), max(la, lb),
                              [e for e in ea + eb if e is not None] or [None], na + nb)
                    merged = True
                    break
        assert len(got) == len(ref)
        for (v, r, s, k, last, e), (rv, rr, rs, rk, rl, re, count) in zip(got, ref):
            assert (v, r, s, k, last) == (rv, rr, rs, rk, rl)
            assert e is (re[0] if len(re) == 1 else None)
            joins += count > 1
    assert joins > 50
