"""Obstacles in the world: their rows' Jacobians, the bulk kernels against the scalar rows,
pruning that changes no motion, the loader's refusals, and runs in which every vehicle keeps
its clearance from every obstacle at every step (checked by brute force on the geometry)."""
import dataclasses
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from shipped_runs import SCENARIO_DIR, shipped_run

from coord_ros.core.constraints.obstacle import ObstacleClearance
from coord_ros.core.errors import ScenarioError
from coord_ros.core.models import SingleIntegrator, Unicycle
from coord_ros.core.motion import MotionOptions
from coord_ros.core.obstacles import CIRCLE, Obstacle, POLYGON
from coord_ros.core.scenario import load_scenario, parse_scenario
from coord_ros.core.simulation import simulate
from helpers import each_vehicle_equals_bulk, finite_difference

U = Unicycle()
MOVING = Obstacle('m', CIRCLE, center=('1 + 0.5*sin(t)', '-0.3*t'), radius=0.4)
ROUND = Obstacle('r', CIRCLE, center=(0.5, -1.0), radius=0.6)
#: an L (concave): its notch is the classic place where a distance to the whole set kinks
ELL = Obstacle('l', POLYGON, vertices=((0, 0), (2, 0), (2, 0.5), (0.5, 0.5), (0.5, 2),
                                       (0, 2)))
SHAPES = (MOVING, ROUND, ELL)


def rows(ob, clearance=0.2, model=U):
    return ObstacleClearance(f'obstacle:{ob.name}:a', ('a',), (model,), ob, clearance)


@settings(max_examples=60, deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4), st.floats(-3, 3), st.floats(0, 5))
def test_jacobians_and_time_derivatives_match_finite_differences(x, y, theta, t):
    p = np.array([x, y, theta])
    for ob in SHAPES:
        c = rows(ob)
        J, _ = c.compute_jacobian(p, None, t)
        fd = finite_difference(lambda q: c.compute_value(q, None, t), p)
        assert np.allclose(J, fd, atol=1e-5), (ob.name, J, fd)
        dt = finite_difference(lambda s: c.compute_value(p, None, s[0]), [t])[:, 0]
        assert np.allclose(c.compute_time_derivative(p, None, t), dt, atol=1e-5), ob.name


def test_rows_measure_the_clearance_left():
    c = rows(ROUND, 0.2)
    # 1 m from the centre: 0.4 m from the surface, 0.2 m beyond the clearance
    assert c.compute_value([1.5, -1.0, 0.0])[0] == pytest.approx(0.5 * (0.8 ** 2 - 1.0))
    ell = rows(ELL, 0.2)
    g = ell.compute_value([1.0, 0.7, 0.0])           # 0.2 m above the L's inner top edge
    assert g.max() == pytest.approx(0.0, abs=1e-12) and len(g) == 6
    assert ell.row_names[2] == 'obstacle:l:a.e2'


def test_bulk_kernel_equals_the_scalar_rows():
    rng = np.random.default_rng(4)
    X = rng.uniform(-3, 3, size=(9, 3))
    for ob in SHAPES:
        members = [ObstacleClearance(f'o{k}', (f'v{k}',), (U,), ob, 0.1 + 0.05 * k)
                   for k in range(9)]
        kernel = ObstacleClearance.compile_batch(members)
        for sel in (None, np.array([1, 4, 8])):
            chosen = range(9) if sel is None else sel
            b = kernel(X if sel is None else X[sel], None, 0.7, sel)
            for e, k in enumerate(chosen):
                ev = members[k].evaluate(X[k], None, 0.7)
                np.testing.assert_allclose(b.value[e], ev.value, atol=1e-12)
                np.testing.assert_allclose(b.jac_i[e], ev.jac_i, atol=1e-12)
                np.testing.assert_allclose(b.dt[e], ev.dt, atol=1e-12)


def crowd_doc(n=12, seed=2):
    """``n`` single integrators crossing a field of pillars and a wall to random goals."""
    rng = np.random.default_rng(seed)
    obstacles = [{'name': f'p{k}', 'circle': {'center': [float(x), float(y)], 'radius': 0.3}}
                 for k, (x, y) in enumerate(rng.uniform(-2.5, 2.5, size=(6, 2)))]
    obstacles.append({'name': 'wall', 'polygon': [[-1, 3.5], [1, 3.5], [1, 3.6], [-1, 3.6]]})
    vehicles, k = [], 0
    while len(vehicles) < n:
        start, goal = rng.uniform(-4, 4, size=2), rng.uniform(-4, 4, size=2)
        k += 1
        if any(min(np.hypot(*(np.array(o['circle']['center']) - p)) for o in obstacles[:-1])
               < 0.7 for p in (start, goal)) or any(
                np.hypot(*(start - np.array(v['initial']))) < 0.5 for v in vehicles):
            continue
        vehicles.append({'id': f'v{len(vehicles)}', 'model': 'single_integrator',
                         'initial': start.tolist(), 'nominal': {'goal': goal.tolist()},
                         'limits': {'vx': [-0.6, 0.6], 'vy': [-0.6, 0.6]}})
    return {'name': 'field', 'dt': 0.05, 'duration': 3.0, 'obstacles': obstacles,
            'clearance': 0.1, 'vehicles': vehicles,
            'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}


def test_pruning_changes_no_motion_with_obstacles():
    from coord_ros.core.controller import make_controller
    scenario = parse_scenario(crowd_doc())
    task = scenario.task
    assert sum(isinstance(c, ObstacleClearance) for c in task.constraints) == 12 * 7
    full = make_controller(task, MotionOptions(prune=False, decompose=False))
    pruned = make_controller(task, MotionOptions())
    assert pruned.program.layout.pruner is not None
    P = task.initial_state()
    kept = []
    for k in range(40):
        a, b = full.step(P, 0.05 * k), pruned.step(P, 0.05 * k)
        np.testing.assert_allclose(b.inputs, a.inputs, atol=1e-7)
        kept.append(sum(name.startswith('obstacle:') for name in b.imposed))
        P = P + 0.05 * a.velocities
    # far obstacles are left out: at most half of all 120 rows (the wall has 4 a vehicle)
    assert 0 < max(kept) <= 60, kept


def brute_force_clearance(scenario, rec):
    """The smallest distance from any vehicle to any obstacle's surface over the run, less
    that vehicle's clearance, from the geometry (not from the rows)."""
    task, X = scenario.task, rec.states[:rec.steps_done + 1]
    t = rec.t[:rec.steps_done + 1]
    worst = math.inf
    clearance = {c.vehicles[0]: c.clearance for c in task.constraints
                 if isinstance(c, ObstacleClearance)}
    for v in task.vehicles:
        sl = task.state_slices[v.id]
        ix, iy = v.model.index('x'), v.model.index('y')
        xy = X[:, [sl.start + ix, sl.start + iy]]
        for ob in scenario.obstacles:
            d = np.array([ob.distance(xy[k], t[k])[0] for k in range(len(t))])
            if ob.shape == POLYGON:
                assert not np.any(ob.inside(xy)), (v.id, ob.name)
            worst = min(worst, float(np.min(d)) - clearance[v.id])
    return worst


def test_a_crowd_keeps_its_clearance_from_every_obstacle_at_every_step():
    scenario = parse_scenario(crowd_doc())
    rec = simulate(scenario)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    summary = rec.summary(scenario.task.constraints, scenario)
    near = [e for e in summary['constraints'] if e['type'] == 'obstacle']
    assert len(near) == 12 * 7 and all('closest_approach' in e for e in near)
    assert min(e['closest_approach'] for e in near) >= 0.1 - 1e-6


def pillar_doc(goal_y=0.05, **extra):
    return {'name': 'pillar', 'dt': 0.05, 'duration': 12.0,
            'obstacles': [{'name': 'pillar', 'circle': {'center': [1.5, 0.0], 'radius': 0.4}}],
            'vehicles': [{'id': 'a', 'model': 'unicycle', 'initial': [0.0, 0.0, 0.0],
                          'nominal': {'goal': [3.0, goal_y]},
                          'limits': {'v': [-0.5, 0.5], 'omega': [-2, 2]}}], **extra}


@pytest.mark.parametrize('mode', ['report', 'resolve'])
def test_a_moving_obstacle_crossing_the_path_is_avoided(mode):
    """Reported only, the filter alone lets the cart pass (its row binds); resolved, the
    vehicle also turns away early. Both keep the clearance and arrive."""
    doc = pillar_doc(goal_y=0.0, controller={'deadlock': mode})
    # on a collision course: the vehicle (0.6 m/s along y = 0) and the cart (0.4 m/s down
    # x = 1.5) reach (1.5, 0) together at t = 2.5 s
    doc['obstacles'] = [{'name': 'cart', 'circle': {'center': ['1.5', '1 - 0.4*t'],
                                                    'radius': 0.3}}]
    doc['vehicles'][0]['model'] = 'single_integrator'
    doc['vehicles'][0]['initial'] = [0.0, 0.0]
    doc['vehicles'][0]['limits'] = {'vx': [-0.6, 0.6], 'vy': [-0.6, 0.6]}
    scenario = parse_scenario(doc)
    rec = simulate(scenario)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    X = rec.states[:rec.steps_done + 1]
    # the cart came to the vehicle: the row bound (closest surface distance near 0.15)
    cart = scenario.obstacles[0]
    d = [cart.distance(X[k, :2], rec.t[k])[0] for k in range(len(X))]
    assert min(d) < (0.25 if mode == 'report' else 1.0)
    goals = rec.summary(scenario.task.constraints, scenario)['goals']
    assert goals['reached'] == 1, goals


@pytest.mark.parametrize('change, where, says', [
    (lambda d: d['vehicles'][0].update(initial=[1.5, 0.5, 0.0]), 'vehicles',
     'violates obstacle:pillar:a'),
    (lambda d: d['vehicles'][0]['nominal'].update(goal=[1.6, 0.1]),
     'vehicles[0].nominal.goal', 'obstacle:pillar:a, a row a keeps, is violated there'),
    (lambda d: d['obstacles'].append(
        {'name': 'pillar', 'circle': {'center': [0, 3], 'radius': 1}}),
     'obstacles[1].name', 'duplicate obstacle name'),
    (lambda d: d['obstacles'].append({'name': 'x', 'polygon': [[0, 3], [1, 3]]}),
     'obstacles[1].polygon', 'needs three or more vertices'),
    (lambda d: d['obstacles'].append({'name': 'x'}), 'obstacles[1]', 'give one shape'),
    (lambda d: d['obstacles'].append({'name': 'x', 'circle': {'center': [0, 3]}}),
     'obstacles[1].circle.radius', 'missing'),
    (lambda d: d['obstacles'].append(
        {'name': 'x', 'circle': {'center': ['sinn(t)', 3], 'radius': 1}}),
     'obstacles[1].circle.center[0]', "did you mean 'sin'"),
    (lambda d: d.update(clearance=-1), 'clearance', '>= 0'),
])
def test_bad_obstacles_are_refused_in_one_line(change, where, says):
    doc = pillar_doc()
    change(doc)
    with pytest.raises(ScenarioError) as err:
        parse_scenario(doc)
    text = str(err.value)
    assert f': {where}: ' in text and says in text and '\n' not in text, text


def test_a_vehicle_clearance_overrides_the_default_and_models_without_a_plane_get_none():
    doc = pillar_doc(clearance=0.3)
    doc['vehicles'].append({'id': 'b', 'model': 'single_integrator', 'initial': [0, -2],
                            'clearance': 0.05})
    task = parse_scenario(doc).task
    got = {c.vehicles[0]: c.clearance for c in task.constraints
           if isinstance(c, ObstacleClearance)}
    assert got == {'a': 0.3, 'b': 0.05}
    si = SingleIntegrator()
    assert rows(ROUND, 0.1, si).n == 2


def test_the_distributed_filter_keeps_obstacle_rows_whole():
    doc = crowd_doc()
    doc['controller'] = {'distributed': True}
    scenario = parse_scenario(doc)
    assert scenario.options.distributed
    rec = simulate(scenario)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['min_separation']['distance'] >= 0.3 - 1e-6


def test_the_trajectory_figure_draws_every_obstacle_and_its_clearance():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from coord_ros.plotting import _obstacles
    doc = pillar_doc(clearance=0.2)
    doc['obstacles'] += [{'name': 'cart', 'circle': {'center': ['t', '2'], 'radius': 0.2}},
                         {'name': 'ell', 'polygon': [[x + 3, y + 3] for x, y in ELL.vertices]}]
    scenario = parse_scenario(doc)
    fig, ax = plt.subplots()
    _obstacles(ax, {'t': np.linspace(0.0, 2.0, 5)}, scenario.task, scenario.obstacles)
    circles = [p for p in ax.patches if type(p).__name__ == 'Circle']
    # the pillar and its clearance ring; the cart at its start and end, each with a ring
    assert len(circles) == 2 + 4
    assert sorted(round(p.radius, 6) for p in circles if not p.fill) == [0.4, 0.4, 0.6]
    assert any(type(p).__name__ == 'Polygon' for p in ax.patches)
    assert len(ax.lines) >= 2               # the cart's path and the L's clearance outline
    plt.close(fig)


def test_the_grown_outline_is_the_clearance_boundary():
    """What plots and markers draw: points at exactly the clearance from the obstacle, on the
    edges' moved lines and the convex corners' arcs, and the concave corner where the moved
    edges meet (also at the clearance from the nearest edge)."""
    for ob, c in ((ROUND, 0.2), (ELL, 0.2), (ELL, 0.05)):
        ring = np.array(ob.grown_outline(c))
        d = ob.distance(ring) if ob.shape == POLYGON else ob.distance(ring, 0.0)
        np.testing.assert_allclose(d, c, atol=1e-9)
        assert not np.any(ob.inside(ring))
    assert ELL.grown_outline(0.0) == []


@pytest.mark.parametrize('model, initial, limits', [
    ('single_integrator', [0.0, 0.0], {'vx': [-0.5, 0.5], 'vy': [-0.5, 0.5]}),
    ('unicycle', [0.0, 0.0, 0.0], {'v': [-0.5, 0.5], 'omega': [-2, 2]})])
def test_a_goal_straight_behind_a_pillar_is_reached(model, initial, limits):
    """The classic undesired equilibrium of a CBF filter: the goal exactly behind a round
    obstacle. Resolved, the vehicle turns round it and arrives; reported only, it is held
    for good and the run says so."""
    for mode, arrives in (('resolve', True), ('report', False)):
        doc = pillar_doc(goal_y=0.0, controller={'deadlock': mode})
        doc['duration'] = 20.0
        doc['vehicles'][0].update(model=model, initial=initial, limits=limits)
        scenario = parse_scenario(doc)
        rec = simulate(scenario)
        assert brute_force_clearance(scenario, rec) >= -1e-6
        summary = rec.summary(scenario.task.constraints, scenario)
        assert (summary['goals']['reached'] == 1) is arrives, (mode, summary['goals'])
        if not arrives:
            (held,) = summary['deadlocks']
            assert held['end'] is None and held['rows'] == ['obstacle:pillar:a']


WALLS = [{'name': 'west', 'polygon': [[-3, -0.1], [-0.25, -0.1], [-0.25, 0.1], [-3, 0.1]]},
         {'name': 'east', 'polygon': [[0.25, -0.1], [3, -0.1], [3, 0.1], [0.25, 0.1]]}]


def test_the_router_heads_for_the_door_and_then_the_goal():
    from coord_ros.core.routing import Router
    walls = parse_scenario({'name': 'w', 'dt': 0.1, 'duration': 1, 'obstacles': WALLS,
                            'vehicles': [{'id': 'a', 'model': 'single_integrator',
                                          'initial': [0, -2]}]}).obstacles
    router = Router(walls, 0.1)
    # the convex corners, moved out by the clearance and the margin (0.15 m)
    assert len(router.nodes) == 8
    assert any(np.allclose(n, [-0.1, -0.25]) for n in router.nodes)
    assert not router.clear([[-1.0, -1.0]], [[-1.0, 1.0]])[0]        # through the wall
    assert router.clear([[0.0, -1.0]], [[0.0, 1.0]])[0]              # through the door
    target = router.targets(np.array([[-0.8, -1.0], [0.0, -1.0], [-2.0, -1.0]]),
                            np.array([[-0.8, 1.0], [0.0, 1.0], [-2.0, 1.0]]))
    # behind the wall near the door: the door's near corner; in line with the door: the
    # goal itself; far along the wall: round its end, the shorter way
    assert np.allclose(target[0], [-0.1, -0.25]), target[0]
    assert np.allclose(target[1], [0.0, 1.0])
    assert np.allclose(target[2], [-3.15, -0.25]), target[2]
    # every node it heads for keeps the clearance from every wall
    for ob in walls:
        assert np.all(ob.distance(router.nodes) >= 0.1)


def test_goals_behind_a_wall_are_reached_through_its_door():
    doc = {'name': 'door', 'dt': 0.05, 'duration': 30.0, 'clearance': 0.1, 'obstacles': WALLS,
           'vehicles': [
               {'id': 'a', 'model': 'single_integrator', 'initial': [-1, -1.5],
                'nominal': {'goal': [0.5, 1.5]}, 'limits': {'vx': [-0.5, 0.5],
                                                            'vy': [-0.5, 0.5]}},
               {'id': 'b', 'model': 'unicycle', 'initial': [0.6, -1.5, 1.2],
                'nominal': {'goal': [-0.5, 1.5]}, 'limits': {'v': [0, 0.5],
                                                             'omega': [-2, 2]}}],
           'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}
    scenario = parse_scenario(doc)
    rec = simulate(scenario)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['goals']['reached'] == 2, summary['goals']
    assert summary['min_separation']['distance'] >= 0.3 - 1e-6
    assert summary['max_violation'] <= 1e-9


@pytest.mark.parametrize('distributed', [False, True])
def test_six_vehicles_cross_a_half_metre_door_from_both_sides(distributed):
    """The shipped doorway: three single integrators and unicycles from each side of a wall
    of two polygons with a 0.5 m door between them, through which one vehicle fits at a
    time. All six arrive, with the centralized filter and with each vehicle's own QP
    (distributed); every pair keeps 0.3 m and every vehicle 0.1 m from both polygons at
    every step (brute force on the geometry)."""
    if distributed:
        scenario = load_scenario(SCENARIO_DIR / 'doorway_six.yaml')
        scenario = dataclasses.replace(scenario, options=dataclasses.replace(
            scenario.options, distributed=True))
        rec = simulate(scenario)
    else:
        scenario, rec = shipped_run('doorway_six')
    doors = [ob for ob in scenario.obstacles if ob.shape == POLYGON]
    assert len(doors) == 2 and {v.model.kind for v in scenario.task.vehicles} == {
        'single_integrator', 'unicycle'}
    west, east = (np.asarray(ob.vertices) for ob in doors)
    assert math.isclose(east[:, 0].min() - west[:, 0].max(), 0.5)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['goals']['reached'] == 6, summary['goals']
    X = rec.states[:rec.steps_done + 1]
    xy = np.stack([X[:, [scenario.task.state_slices[v].start,
                         scenario.task.state_slices[v].start + 1]]
                   for v in scenario.task.ids], axis=1)
    d = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)
    d[:, np.arange(6), np.arange(6)] = np.inf
    assert d.min() >= 0.3 - 1e-6
    # they did cross: every vehicle ends on the other side of the wall from its start
    assert np.all(np.sign(xy[0, :, 1]) == -np.sign(xy[-1, :, 1]))


def corridor_doc(give_way):
    limits = {'vx': [-0.5, 0.5], 'vy': [-0.5, 0.5]}
    return {'name': 'corridor', 'dt': 0.05, 'duration': 40.0, 'clearance': 0.1,
            'controller': {'deadlock': {'mode': 'resolve', 'give_way': give_way}},
            'obstacles': [
                {'name': 'north', 'polygon': [[-1, 0.25], [1, 0.25], [1, 0.45], [-1, 0.45]]},
                {'name': 'south', 'polygon': [[-1, -0.45], [1, -0.45], [1, -0.25],
                                              [-1, -0.25]]}],
            'vehicles': [
                {'id': 'a', 'model': 'single_integrator', 'initial': [-2.0, 0.0],
                 'limits': limits, 'nominal': {'goal': [2.0, 0.0], 'speed': 0.5}},
                {'id': 'b', 'model': 'single_integrator', 'initial': [2.0, 0.02],
                 'limits': limits, 'nominal': {'goal': [-2.0, 0.0], 'speed': 0.5}}],
            'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}


@pytest.mark.parametrize('give_way, distributed', [(0.0, False), (2.0, False), (2.0, True)])
def test_head_on_in_a_corridor_one_vehicle_gives_way(give_way, distributed):
    """Two vehicles meet head-on in a corridor 2 m long that fits one (0.5 m between the
    walls, 0.1 m clearance, 0.3 m apart). Without giving way they hold each other for good,
    reported; with it one turns back out of the corridor, the other goes through, and both
    arrive, with the centralized filter and with each vehicle's own QP (where the one that
    waits cannot follow the one giving way closely, and must not give way in turn). Every
    step keeps the pair and the walls (brute force)."""
    doc = corridor_doc(give_way)
    doc['controller']['distributed'] = distributed
    scenario = parse_scenario(doc)
    rec = simulate(scenario)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    summary = rec.summary(scenario.task.constraints, scenario)
    assert summary['min_separation']['distance'] >= 0.3 - 1e-6
    open_ = [d for d in summary['deadlocks'] if d['end'] is None]
    if give_way:
        assert summary['goals']['reached'] == 2 and not open_, summary['goals']
    else:
        assert summary['goals']['reached'] == 0
        assert [d['vehicles'] for d in open_] == [['a', 'b']]


def queue_at_a_wall(models):
    """Two vehicles against a wall (its clearance 0.1 m), ``r`` behind ``f``, both with goals
    far ahead along it (``models``: theirs, task order r, f) and held still by the test."""
    limits = {'single_integrator': {'vx': [-0.5, 0.5], 'vy': [-0.5, 0.5]},
              'unicycle': {'v': [-0.5, 0.5], 'omega': [-2, 2]}}
    vehicles = []
    for vid, x, model in (('r', -0.3, models[0]), ('f', 0.0, models[1])):
        initial = [x, 0.2] + ([0.0] if model == 'unicycle' else [])
        vehicles.append({'id': vid, 'model': model, 'initial': initial,
                         'limits': limits[model], 'nominal': {'goal': [5.0, 0.25]}})
    doc = {'name': 'queue', 'dt': 0.05, 'duration': 5.0, 'clearance': 0.1,
           'controller': {'deadlock': 'resolve'},
           'obstacles': [{'name': 'wall', 'polygon': [[-3, -0.1], [3, -0.1], [3, 0.1],
                                                      [-3, 0.1]]}],
           'vehicles': vehicles,
           'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}
    return parse_scenario(doc)


def test_of_two_stuck_in_a_queue_at_a_wall_the_one_behind_gives_way():
    """Two vehicles stuck one behind the other against a wall, both heading the same way:
    the one behind, which heads into the other, gives way (turns back), not the later in
    task order, which would back into it."""
    from coord_ros.core.deadlock import make_handler
    scenario = queue_at_a_wall(('single_integrator', 'single_integrator'))
    task = scenario.task
    handler = make_handler(task, scenario.options.deadlock)
    P = task.initial_state()
    u = np.array([0.5, 0.0, 0.5, 0.0])
    for k in range(40):                       # held where they are for 2 s
        handler.nominal(P, k * 0.05, u)
    assert handler.giving_way[0] > 2.0 - 0.05 and handler.giving_way[1] == -np.inf


def test_a_unicycle_turning_on_the_spot_towards_its_way_has_not_stalled():
    """A unicycle facing away from where it intends to go turns on the spot: its position
    does not change, but it is on its way and is not counted stuck (nor made to give way);
    once it faces its way, standing still is a stall."""
    from coord_ros.core.deadlock import make_handler
    scenario = queue_at_a_wall(('single_integrator', 'unicycle'))
    task = scenario.task
    handler = make_handler(task, scenario.options.deadlock)
    P = task.initial_state()
    gain = handler.crowd.heading_gain[1]      # the goal law: omega = k_h (heading error)
    for k in range(40):                       # f faces back, towards r, turning 0.05 rad a
        P[4] = math.pi - 0.05 * k             # step, still facing away after 2 s
        omega = gain * math.remainder(math.atan2(0.05, 5.0) - P[4], 2 * math.pi)
        handler.nominal(P, k * 0.05, np.array([0.5, 0.0, 0.0, omega]))
    assert handler._stalled_since[1] == np.inf and handler.giving_way[1] == -np.inf
    P[4] = 0.0                                # faces its way, and does not move
    for k in range(40, 60):
        handler.nominal(P, k * 0.05, np.array([0.5, 0.0, 0.5, 0.0]))
    assert handler._stalled_since[1] < 3.0


def test_each_vehicles_own_controller_gives_way_as_the_bulk_step_does():
    """Who gives way is decided from states and nominals that a robot's own controller hears
    of its partners: in the corridor with the distributed filter, each vehicle's own
    controller (its local task alone) equals the bulk step at every step, to 1e-9, while
    one of them gives way for a while."""
    from coord_ros.core.distributed import VehicleController
    from coord_ros.core.simulation import Simulator
    doc = corridor_doc(2.0)
    doc['controller']['distributed'] = True
    doc['duration'] = 12.0
    scenario = parse_scenario(doc)
    task = scenario.task
    rec = Simulator.from_scenario(scenario).run(int(round(12.0 / scenario.dt)))
    own = {vid: VehicleController(task, vid, scenario.options) for vid in task.ids}
    giving = []
    each_vehicle_equals_bulk(task, scenario.options, rec, own, lambda k, t: giving.append(
        np.any(own['b'].controller.deadlock.giving_way > t)))
    assert sum(giving) > 20              # b turned back for over a second


def test_the_obstacle_rules_of_a_crowd_look_only_at_the_vehicles_near_each(monkeypatch):
    """Among many obstacles a large crowd's turn levels, contacts and walled vehicles are
    computed only for the rows whose vehicle is near its obstacle (one k-d tree query): the
    same numbers as over every row, and every row within reach is among them."""
    from coord_ros.core import deadlock, obstacle_table
    from coord_ros.swarms import random_crowd
    doc = random_crowd(120, 'mixed', area=1.5, seed=3)
    rng = np.random.default_rng(5)
    obstacles = [{'name': f'c{k}', 'circle': {'center': [float(c) for c in rng.uniform(1, 12, 2)],
                                              'radius': 0.2}} for k in range(20)]
    obstacles += [{'name': 'cart', 'circle': {'center': ['6 + 0.5*t', '6'], 'radius': 0.3}},
                  {'name': 'wall', 'polygon': [[3, 3], [7, 3.2], [7, 3.4], [3, 3.2]]}]
    doc['obstacles'], doc['clearance'] = obstacles, 0.05
    keep = []
    for v in doc['vehicles']:                    # drop the few that start or end too close
        xy, goal = np.array(v['initial'][:2]), np.array(v['nominal']['goal'])
        ok = True
        for ob in obstacles:
            if 'circle' in ob:
                c = np.array([6.0, 6.0]) if ob['name'] == 'cart' else np.array(
                    ob['circle']['center'])
                ok &= min(np.hypot(*(xy - c)), np.hypot(*(goal - c))) > 0.8
            else:
                ok &= not (2.5 < xy[0] < 7.5 and 2.5 < xy[1] < 3.9)
                ok &= not (2.5 < goal[0] < 7.5 and 2.5 < goal[1] < 3.9)
        if ok:
            keep.append(v)
    doc['vehicles'] = keep
    task = parse_scenario(doc).task
    crowd = deadlock.compile_crowd(task)
    table = crowd.obstacles
    assert len(crowd.ids) >= obstacle_table.NEAR_OBSTACLES
    assert len(table.circles) + len(table.polygons) == 22 and table.moving.size == 1
    handler = deadlock.DeadlockHandler(crowd, deadlock.DeadlockOptions())
    walls = 0
    for trial in range(5):
        P = task.initial_state() + rng.normal(0.0, 0.3, task.initial_state().shape)
        w = rng.uniform(-0.5, 0.5, (len(crowd.ids), 2))
        t = float(trial)
        which = rng.uniform(size=len(crowd.ids)) < 0.5
        # and one of them 0.05 m outside its clearance from a pillar
        P[crowd.ix[trial]], P[crowd.iy[trial]] = table.circles[trial].center_at(t)[0]
        P[crowd.ix[trial]] += table.circles[trial].radius + 0.05 + 0.05
        which[trial] = True
        levels = deadlock.obstacle_levels(crowd, P, w, 2.0, t)
        psi = deadlock.contact_normals(crowd, P, w, t)
        near = deadlock.near_obstacles(crowd, P, t, deadlock.TOUCH + 1e-9)
        walled = handler._by_obstacle(P, t, which, near)
        with monkeypatch.context() as m:
            m.setattr(obstacle_table, 'NEAR_OBSTACLES', 10 ** 9)
            np.testing.assert_array_equal(levels, deadlock.obstacle_levels(crowd, P, w, 2.0, t))
            np.testing.assert_array_equal(psi, deadlock.contact_normals(crowd, P, w, t))
            every = deadlock.near_obstacles(crowd, P, t, 0.0)
            np.testing.assert_array_equal(walled, handler._by_obstacle(P, t, which, every))
        assert levels.any()                      # some vehicle is turned by some obstacle
        walls += int(walled.sum())
        # brute force: every row's gap; those within 0.1 m of their clearance are found
        pos = np.column_stack([P[crowd.ix], P[crowd.iy]])
        gap = {(table.circles[o].name, k): float(table.circles[o].distance(pos[k], t)[0]) - c
               for o, k, c in zip(table.o, table.k, table.clearance)}
        for ob, ks, cs in table.polygons:
            gap.update({(ob.name, k): float(ob.distance(pos[k], t)[0]) - c
                        for k, c in zip(ks, cs)})
        close = {key for key, d in gap.items() if d <= deadlock.TOUCH}
        found = {(table.circles[o].name, k) for o, k in zip(near.o, near.k)}
        found |= {(ob.name, k) for ob, ks, _ in near.polygons for k in ks}
        assert close and close <= found
        assert every.size == len(gap) and near.size < 0.5 * len(gap)
    assert walls > 0
