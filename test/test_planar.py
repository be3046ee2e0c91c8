"""How a model's inputs carry planar motion (coord_ros.core.models.planar): what the goal law,
twist commands and deadlock resolution read instead of a model's name, found for a model
written as formulas as it is stated for a built-in one."""
import math

import numpy as np
import pytest

from coord_ros.core.commands import twist_inputs
from coord_ros.core.deadlock import (compile_crowd, GAIN_LAGS, GAIN_RANGE, GainEstimate, intent,
                                     turn_nominal)
from coord_ros.core.models import Car, ConstantSpeedUnicycle, GenericModel, SingleIntegrator, \
    Unicycle
from coord_ros.core.models.planar import find_planar_motion, HEADING, HOLONOMIC, STEERED
from coord_ros.core.nominal import goal_batch, GoalGains
from coord_ros.core.scenario import parse_scenario
from coord_ros.swarms import antipodal_swap, turn_then_drive

UNICYCLE = dict(states=['x', 'y', 'theta'], inputs=['v', 'omega'],
                fields=[['cos(theta)', '0'], ['sin(theta)', '0'], ['0', '1']])
CAR = dict(states=['px', 'x', 'y', 'yaw', 'steer'], inputs=['w', 'speed'],
           fields=[['0', '0'], ['0', '2*cos(yaw)'], ['0', '2*sin(yaw)'],
                   ['0', '2*tan(steer)/0.5'], ['3', '0']])


@pytest.mark.parametrize('model', [Unicycle(), ConstantSpeedUnicycle(0.7), Car(0.4),
                                   SingleIntegrator()], ids=lambda m: m.kind)
def test_a_built_in_model_states_the_planar_motion_its_fields_have(model):
    assert model.planar_motion() == find_planar_motion(model)


@pytest.mark.parametrize('inputs, fields, drift, way, expect', [
    (['v', 'omega'], UNICYCLE['fields'], None, HEADING, {'heading': 2, 'speed': 0, 'turn': 1}),
    (['v', 'omega'], UNICYCLE['fields'], ['0.3', '-0.1', '0'], HEADING,
     {'heading': 2, 'speed': 0}),                                    # a boat in a current
    (['omega'], [['0'], ['0'], ['1']], ['2*cos(theta)', '2*sin(theta)', '0'], HEADING,
     {'speed': None, 'turn': 0, 'drift_speed': 2.0}),                # a constant speed
    (['a', 'b'], [['2', '0'], ['0', '-1'], ['0', '0']], None, HOLONOMIC,
     {'planar': ((2, 0), (0, -1))}),
])
def test_a_generic_model_gets_its_planar_motion_from_its_fields(
        inputs, fields, drift, way, expect):
    model = GenericModel(['x', 'y', 'theta'], inputs, fields, drift)
    motion = model.planar_motion()
    assert motion.way == way
    for key, value in expect.items():
        assert getattr(motion, key) == value
    # the planar speed bound that neighbour pruning uses: none in a current
    bound = model.planar_speed_bound([-1.0, -1.0], [1.0, 1.0])
    assert bound == (math.inf if drift and len(inputs) == 2 else
                     {HEADING: 2.0 if len(inputs) == 1 else 1.0,
                      HOLONOMIC: math.hypot(2.0, 1.0)}[way])


def test_a_users_car_is_steered_with_its_scales_and_wheelbase():
    motion = GenericModel(**CAR).planar_motion()
    assert (motion.way, motion.x, motion.y, motion.heading, motion.steer) == (STEERED, 1, 2, 3,
                                                                              4)
    assert (motion.speed, motion.turn) == (1, 0)
    assert motion.speed_scale == pytest.approx(2.0)
    assert motion.turn_scale == pytest.approx(3.0)
    assert motion.wheelbase == pytest.approx(0.5)


def test_a_model_of_no_known_form_has_none():
    assert GenericModel(['a', 'b'], ['u'], [['1'], ['0']]).planar_motion() is None   # no x, y
    # x and y moved by one input along a fixed direction: neither holonomic nor a heading
    assert GenericModel(['x', 'y', 'z'], ['u', 'w'],
                        [['1', '0'], ['1', '0'], ['0', '1']]).planar_motion() is None
    # a declared heading is the one looked along
    assert GenericModel(heading='theta', **UNICYCLE).planar_motion().heading == 2


def test_the_goal_law_drives_a_model_by_its_form_not_its_name():
    """A unicycle and a car written as formulas get the inputs the built-in ones get, scaled
    by how their inputs move them, at random states and goals."""
    rng = np.random.default_rng(0)
    gains = GoalGains(position=1.2, heading=3.0, speed=0.8)
    goals = rng.uniform(-3, 3, (50, 2))
    X = np.column_stack([rng.uniform(-3, 3, (50, 2)), rng.uniform(-4, 4, 50)])
    mine = goal_batch(GenericModel(**UNICYCLE), goals, gains)(X, 0.0)
    assert np.allclose(mine, goal_batch(Unicycle(), goals, gains)(X, 0.0), atol=1e-12)
    steer = rng.uniform(-0.5, 0.5, 50)
    car = goal_batch(Car(0.5), goals, gains)(np.column_stack([X, steer]), 0.0)
    users = goal_batch(GenericModel(**CAR), goals, gains)(
        np.column_stack([np.zeros(50), X, steer]), 0.0)
    assert np.allclose(users[:, 1] * 2.0, car[:, 0], atol=1e-12)      # its speed scale 2
    assert np.allclose(users[:, 0] * 3.0, car[:, 1], atol=1e-12)      # its steering scale 3


def test_a_twist_maps_to_a_users_model_as_to_the_built_in_one():
    p = np.array([0.3, -0.2, 0.4])
    assert np.allclose(twist_inputs(GenericModel(**UNICYCLE), p, 0.5, 0.0, -0.3),
                       twist_inputs(Unicycle(), p, 0.5, 0.0, -0.3))
    car = twist_inputs(Car(0.5), [0, 0, 0.4, 0.1], 0.5, 0.0, -0.3)
    users = twist_inputs(GenericModel(**CAR), [0, 0, 0, 0.4, 0.1], 0.5, 0.0, -0.3)
    assert np.allclose([users[1] * 2.0, users[0] * 3.0], car)


def _unicycles(n):
    doc = antipodal_swap(n, 'unicycle')
    for v in doc['vehicles']:
        del v['nominal']
    return parse_scenario(doc).task


@pytest.mark.parametrize('gain', [1.0, 2.0, 4.0, 8.0])
def test_the_way_a_users_law_heads_for_is_read_whatever_its_gain(gain):
    """Why the resolution needs no heading gain: asked at other headings, a user's own
    turn-then-drive law tells the direction it turns to (its goal's) and the speed it would
    drive at facing it; turned by beta, it is the law at the heading turned by beta (what it
    asks when its goal lies beta further right). Given only its numbers, the gain is read
    from how the turn rate answers the heading within a second of turning."""
    task = _unicycles(4)
    crowd = compile_crowd(task)
    rng = np.random.default_rng(1)
    goals = {v.id: tuple(rng.uniform(-3, 3, 2)) for v in task.vehicles}
    user = turn_then_drive(task, goals, heading_gain=gain, speed=0.7)
    P = task.initial_state()
    bearing = np.array([math.atan2(goals[v.id][1] - P[3 * k + 1], goals[v.id][0] - P[3 * k])
                        for k, v in enumerate(task.vehicles)])
    error = rng.uniform(-2.0, 2.0, 4)             # its heading this far right of its goal
    P[2::3] = bearing - error
    law = lambda P, t: user(P)                                        # noqa: E731
    u = user(P)
    heading = intent(crowd, P, u, 0.0, law)
    assert heading.probed.all()
    assert np.allclose(heading.alpha, error, atol=1e-9)
    assert np.allclose(heading.speed, 0.7)
    beta = np.array([0.3, 0.0, -0.2, 0.5])
    turned = P.copy()
    turned[2::3] += beta
    assert np.allclose(turn_nominal(crowd, P, u, beta, heading, 0.0, law), user(turned))
    # numbers only: the turn rate's answer to the heading gives the gain
    estimate = GainEstimate(np.full(4, 2.0))
    for k in range(100):
        Q = P.copy()
        Q[2::3] += 0.3 * math.sin(0.1 * k)
        found = estimate.update(crowd, Q, user(Q), 0.01)
    assert np.allclose(found, gain, rtol=1e-6)
    # a planner's numbers from the state two steps old: the same gain, not one near 0
    for late in (1, 2, GAIN_LAGS):
        estimate, seen = GainEstimate(np.full(4, 2.0)), []
        for k in range(200):
            Q = P.copy()
            Q[2::3] += 0.3 * np.sign(math.sin(0.7 * k)) * min(k, 3) / 3    # a swinging heading
            seen.append(Q)
            found = estimate.update(crowd, Q, user(seen[max(0, k - late)]), 0.05)
        assert np.allclose(found, np.clip(gain, *GAIN_RANGE), rtol=1e-6), (late, found)
    # the planner and the filter each read the heading with an error of its own (a planner
    # on its own timer, a state predicted over a late message): the gain still, where the
    # least-squares slope read about half of it
    noise, estimate = np.random.default_rng(3), GainEstimate(np.full(4, 2.0))
    for k in range(200):
        swing = 0.3 * np.sin(0.35 * k + np.arange(4))
        Q, seen = P.copy(), P.copy()
        Q[2::3] += swing + noise.normal(0.0, 0.05, 4)
        seen[2::3] += swing + noise.normal(0.0, 0.05, 4)
        found = estimate.update(crowd, Q, user(seen), 0.05)
    assert np.allclose(found, gain, rtol=0.12), found


def test_the_speed_kept_for_a_planner_facing_away_survives_a_misread_gain():
    """A planner's numbers carry no speed while its unicycle faces away (turn-then-drive:
    ``v = s max(cos error, 0)``), so the speed it drove at when it last faced its way is kept.
    Read through a gain estimated half again too high, a unicycle turning away from its way
    kept an eighth of its speed (last seen 'facing' 1.5 rad off); kept only while it faces
    closely, the speed is within 15 % of the planner's 0.4 m/s."""
    task = _unicycles(4)
    crowd = compile_crowd(task)
    P = task.initial_state()
    goals = {v.id: (P[3 * k] + 5.0, P[3 * k + 1]) for k, v in enumerate(task.vehicles)}
    user = turn_then_drive(task, goals, heading_gain=2.0, speed=0.4)
    estimate = GainEstimate(np.full(4, 2.0))
    misread = np.full(4, 3.0)
    for error in [*np.linspace(1.5, 0.0, 16), *np.linspace(0.0, 2.0, 21)]:
        Q = P.copy()
        Q[2::3] = -error                          # its goal lies straight along +x
        heading = intent(crowd, Q, user(Q), gain=misread, drive=estimate.drive)
        estimate.facing(heading)
    away = intent(crowd, Q, user(Q), gain=misread, drive=estimate.drive)
    assert np.all(user(Q)[0::2] == 0.0)           # facing 2 rad off: no speed in its numbers
    assert np.allclose(away.speed, 0.4, rtol=0.15), away.speed


def test_coord_sim_names_a_vehicle_resolution_cannot_turn(tmp_path, capsys):
    """A model of no known form among separation rows is held and detected like any other,
    but nothing can turn it: the run says so in one line. A boat that names its heading in
    the scenario is turned, and not named."""
    from coord_ros.cli import main
    import yaml
    doc = {'name': 'odd', 'graph': 'undirected', 'dt': 0.05, 'duration': 0.5, 'vehicles': [
        {'id': 'a', 'model': 'single_integrator', 'initial': [0, 0], 'nominal': {'goal': [1, 0]}},
        {'id': 'w', 'model': 'generic', 'states': ['x', 'y', 'z'], 'inputs': ['u', 'k'],
         'fields': [['1', '0'], ['1', '0'], ['0', '1']], 'initial': [2, 0, 0]},
        {'id': 'b', 'model': 'generic', 'heading': 'theta', 'initial': [0, 2, 0],
         **{k: UNICYCLE[k] for k in ('states', 'inputs', 'fields')}}],
        'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.3}]}
    path = tmp_path / 'odd.yaml'
    path.write_text(yaml.safe_dump(doc))
    main(['sim', str(path), '--out', str(tmp_path / 'run'), '--no-progress'])
    lines = [line for line in capsys.readouterr().out.splitlines() if 'cannot turn' in line]
    assert lines == ['  deadlock resolution cannot turn w: its inputs carry no planar motion in a '
                     'known way (two inputs moving x, y; a speed along a heading and a turn '
                     "rate; or a car's speed and steering rate); they are detected only"]


def test_cmd_vel_and_odometry_follow_the_form_not_the_name():
    """A user's unicycle takes ``cmd_vel`` and is read from Odometry as the built-in one is,
    its states in its own order; a car, whose state is more than a pose, is refused."""
    from coord_ros.core.errors import CoordError
    from coord_ros.nodes import conversions as cv
    mine = GenericModel(['theta', 'x', 'y'], ['omega', 'v'],
                        [['1', '0'], ['0', 'cos(theta)'], ['0', 'sin(theta)']])
    for model, u in ((Unicycle(), [0.4, -0.2]), (mine, [-0.2, 0.4]),
                     (ConstantSpeedUnicycle(0.7), [-0.2])):
        assert cv.has_twist_command(model)
        msg = cv.twist_message(model, u, 5, 'base_link')
        assert [msg.twist.linear.x, msg.twist.angular.z] == pytest.approx(
            [0.7 if len(u) == 1 else 0.4, -0.2], abs=1e-12)
        back, stamp = cv.read_twist(msg, model)
        assert np.allclose(back, u) and stamp == 5
    p = np.array([0.3, 1.0, -2.0])                   # theta, x, y
    odom = cv.odometry_message(mine, p, np.array([0.1, 0.4 * math.cos(0.3),
                                                  0.4 * math.sin(0.3)]), 7, 'map', 'base')
    q, qdot, _ = cv.read_odometry(odom, mine)
    assert np.allclose(q, p) and np.allclose(qdot, [0.1, 0.4 * math.cos(0.3),
                                                    0.4 * math.sin(0.3)])
    cv.check_odometry_model(mine, 'mine')
    with pytest.raises(CoordError, match='car model with state'):
        cv.check_odometry_model(Car(), 'c')
