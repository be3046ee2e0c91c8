"""Crowd scenarios built in code: the antipodal swap, the classic deadlock test of a safety
filter (every vehicle heads through the centre of a circle to the opposite point), and a
dense crowd with random goals.

:func:`antipodal_swap` and :func:`random_crowd` return a scenario *document* (the dict a YAML
file would hold), for :func:`~coord_ros.core.scenario.parse_scenario`, ``coord sim`` (write
it with ``yaml``) or a study that edits it; ``bench/bench_deadlock.py`` and the tests use it.
"""
import math

import numpy as np

from coord_ros.core.nominal import GoalGains

#: Models of a swap, by the name of its mix: ``car`` the kinematic car (steering within
#: +-0.6 rad), ``boat`` a ``generic`` unicycle in a current, steered by formulas (no goal
#: law: its nominal is written out, as a user's own model's would be).
MIXES = {'single_integrator': ('single_integrator',), 'unicycle': ('unicycle',),
         'mixed': ('single_integrator', 'unicycle'), 'car': ('car',),
         'car_and_single_integrator': ('single_integrator', 'car'),
         'car_and_boat': ('car', 'boat'), 'boat': ('boat',)}
#: ``id`` prefixes of the vehicles of a swap or a crowd, by model.
PREFIX = {'single_integrator': 's', 'unicycle': 'u', 'car': 'c', 'boat': 'b'}
#: The boats' current [m/s] (along +x, their drift).
CURRENT = 0.02


def swap_radius(n, spacing=0.9, smallest=3.0):
    """The circle's radius [m]: ``spacing`` [m] of arc between neighbours, at least
    ``smallest``."""
    return max(smallest, n * spacing / (2.0 * math.pi))


def antipodal_swap(n, mix='mixed', radius=None, separation=0.3, bias=0.0, duration=30.0,
                   dt=0.01, deadlock='resolve', speed=1.0, heading=4.0):
    """``n`` vehicles evenly on a circle of ``radius`` (default :func:`swap_radius`), each
    with the go-to-point nominal to its antipodal point (no ``bias`` unless given: the
    hand-tuned roundabout), ``separation`` [m] between every pair. ``mix``: a key of
    :data:`MIXES`, whose models alternate around the circle; ids by :data:`PREFIX`
    (``s<k>`` single integrators, ``u<k>`` unicycles, ``c<k>`` cars, ``b<k>`` boats; all
    but the single integrators face the centre)."""
    models = MIXES[mix]
    radius = swap_radius(n) if radius is None else float(radius)
    vehicles = []
    for k in range(n):
        angle = 2.0 * math.pi * k / n
        x, y = radius * math.cos(angle), radius * math.sin(angle)
        nominal = {'goal': [-x, -y], 'speed': speed}
        if bias:
            nominal['bias'] = bias
        model = models[k % len(models)]
        if model != 'single_integrator':
            nominal['heading'] = heading
        vehicles.append(_vehicle(f'{PREFIX[model]}{k}', model, [x, y, angle + math.pi],
                                 speed, 3.0, nominal))
    return _crowd_doc(f'swap_{n}_{mix}', f'{n} vehicles ({mix}) swap to the antipodal points '
                      f'of a circle of radius {radius:.2f} m', vehicles, separation, dt,
                      duration, deadlock)


def _vehicle(vid, model, initial, speed, turn, nominal):
    """A vehicle entry: a unicycle or a boat (``|v| <= speed``, ``|omega| <= turn``), a car
    (``|v| <= speed``, steering rate within ``turn``, steering angle within 0.6 rad) or a
    single integrator (``|vx|, |vy| <= speed``); ``initial``: ``x, y`` and a heading (unused
    by a single integrator). A boat's goal nominal is written out as formulas."""
    x, y, heading = (float(c) for c in initial)
    entry = {'id': vid, 'model': model}
    if model == 'single_integrator':
        entry.update(initial=[x, y], limits={'vx': [-speed, speed], 'vy': [-speed, speed]})
    elif model == 'car':
        entry.update(wheelbase=0.3, initial=[x, y, heading, 0.0],
                     limits={'v': [-speed, speed], 'steer_rate': [-turn, turn]},
                     state_limits={'phi': [-0.6, 0.6]})
    else:
        entry.update(initial=[x, y, heading],
                     limits={'v': [-speed, speed], 'omega': [-turn, turn]})
    if model == 'boat':
        entry.update(model='generic', states=['x', 'y', 'theta'], inputs=['v', 'omega'],
                     fields=[['cos(theta)', '0'], ['sin(theta)', '0'], ['0', '1']],
                     drift=[str(CURRENT), '0', '0'])
        nominal = boat_nominal(nominal['goal'], nominal.get('speed', 1.0),
                               nominal.get('heading', GoalGains.heading))
    entry['nominal'] = nominal
    return entry


def boat_nominal(goal, speed=1.0, heading=2.0):
    """Turn, then drive, to ``goal`` as formulas of a boat's own state (what a user writes
    for a model of their own): ``v = min(|e|, speed) max(cos err, 0)``, ``omega = heading
    err``, ``err`` the wrapped angle from its heading to the goal."""
    gx, gy = (float(c) for c in goal)
    ex, ey = f'({gx!r} - x)', f'({gy!r} - y)'
    err = f'atan2(sin(atan2({ey}, {ex}) - theta), cos(atan2({ey}, {ex}) - theta))'
    return {'v': f'min(sqrt({ex}*{ex} + {ey}*{ey}), {speed!r})*max(cos({err}), 0)',
            'omega': f'{heading!r}*{err}'}


def _crowd_doc(name, description, vehicles, separation, dt, duration, deadlock):
    """The scenario document of a crowd: barrier mode, ``separation`` between all pairs."""
    return {'name': name, 'graph': 'undirected', 'dt': dt, 'duration': duration,
            'description': f'{description}, {separation} m between all pairs',
            'controller': {'mode': 'barrier', 'alpha': 5.0, 'margin': 0.001,
                           'deadlock': deadlock},
            'vehicles': vehicles,
            'constraints': [{'type': 'separation', 'name': 'sep', 'between': 'all',
                             'distance': separation}]}


def random_crowd(n, mix='unicycle', area=1.2, separation=0.3, spacing=0.6, seed=0,
                 speed=0.5, duration=60.0, dt=0.05, deadlock='resolve'):
    """``n`` vehicles at one per ``area`` m^2 in a square, each driving to a random goal in
    the same square, ``separation`` [m] between every pair. Starts, and goals, are drawn
    uniformly at least ``spacing`` apart (so every goal can be reached with the pair rows
    kept); headings are random. ``mix`` as in :func:`antipodal_swap`; ``seed`` makes it
    reproducible. Ids ``s<k>`` and ``u<k>``."""
    models = MIXES[mix]
    rng = np.random.default_rng(seed)
    side = math.sqrt(n * area)

    def spread():
        points = []
        while len(points) < n:
            c = rng.uniform(0.0, side, 2)
            if all(math.hypot(*(c - q)) >= spacing for q in points):
                points.append(c)
        return points
    starts, goals, headings = spread(), spread(), rng.uniform(-math.pi, math.pi, n)
    vehicles = []
    for k in range(n):
        (x, y), goal = (float(c) for c in starts[k]), [float(c) for c in goals[k]]
        nominal = {'goal': goal, 'speed': speed}
        model = models[k % len(models)]
        vehicles.append(_vehicle(f'{PREFIX[model]}{k}', model, [x, y, headings[k]], speed, 2.0,
                                 nominal))
    return _crowd_doc(f'crowd_{n}_{mix}', f'{n} vehicles ({mix}) at one per {area} m^2 drive '
                      'to random goals', vehicles, separation, dt, duration, deadlock)


def grid(n, mix='unicycle', spacing=1.0, turn=15.0, separation=0.3, speed=0.5,
         duration=20.0, dt=0.05, deadlock='resolve'):
    """``n`` vehicles on a square grid ``spacing`` [m] apart, each driving to its start
    turned by ``turn`` degrees about the grid's centre (a slow swirl: every vehicle moves,
    its neighbours beside it), ``separation`` [m] between every pair: the fleet a user
    with a thousand robots tries first. ``mix`` as in :func:`antipodal_swap`; headings
    face along the swirl."""
    models = MIXES[mix]
    side = int(math.ceil(math.sqrt(n)))
    centre = 0.5 * (side - 1) * spacing
    c, s = math.cos(math.radians(turn)), math.sin(math.radians(turn))
    vehicles = []
    for k in range(n):
        x, y = (k % side) * spacing - centre, (k // side) * spacing - centre
        gx, gy = c * x - s * y, s * x + c * y
        model = models[k % len(models)]
        nominal = {'goal': [round(gx, 9), round(gy, 9)], 'speed': speed}
        heading = math.atan2(gy - y, gx - x) if (gx, gy) != (x, y) else 0.0
        vehicles.append(_vehicle(f'{PREFIX[model]}{k}', model, [x, y, heading], speed, 2.0,
                                 nominal))
    return _crowd_doc(f'grid_{n}_{mix}', f'{n} vehicles ({mix}) on a {side} x {side} grid '
                      f'{spacing} m apart turn by {turn} degrees about its centre', vehicles,
                      separation, dt, duration, deadlock)


def turn_then_drive(task, goals, heading_gain=4.0, speed=1.0):
    """A stand-in for a user's own controller, written apart from coord_ros's goal law (plain
    Python, one vehicle at a time): ``u_nom(P) -> inputs`` in ``task.input_names`` order. A
    single integrator drives straight at its goal, a unicycle turns towards it at
    ``heading_gain`` and drives at ``speed cos(error)`` (0 facing away). ``goals``:
    ``{id: (x, y)}``."""
    plan = []
    for v in task.vehicles:
        s, c = task.state_slices[v.id].start, task.input_slices[v.id].start
        plan.append((v.model.kind, s, c, goals[v.id]))

    def u_nom(P):
        u = np.zeros(task.n_inputs)
        for kind, s, c, (gx, gy) in plan:
            ex, ey = gx - P[s], gy - P[s + 1]
            dist = math.hypot(ex, ey)
            if dist < 1e-9:
                continue
            go = min(dist, speed)
            if kind == 'single_integrator':
                u[c], u[c + 1] = go * ex / dist, go * ey / dist
            else:
                error = math.atan2(ey, ex) - P[s + 2]
                error = math.atan2(math.sin(error), math.cos(error))
                u[c], u[c + 1] = go * max(math.cos(error), 0.0), heading_gain * error
        return u
    return u_nom


def late_planner(scenario, goals, late, speed=0.4, heading_gain=2.0):
    """A :class:`~coord_ros.core.simulation.Simulator` of ``scenario`` whose unicycles take
    the commands (``nominal: topic``) of a turn-then-drive planner straight at ``goals``
    (``{id: (x, y)}``; speed ``min(speed, d) max(cos err, 0)``, turn ``heading_gain err``,
    none within 0.01 m) computed from the state ``late`` steps before, as a planner on another
    computer sends them (the test stand-ins' planner)."""
    from collections import deque
    from coord_ros.core.commands import overlay
    from coord_ros.core.simulation import Simulator

    class LatePlanner(Simulator):
        def __init__(self):
            super().__init__(scenario.task, scenario.options, scenario.dt)
            self.seen = deque(maxlen=late + 1)      # the states of the last late + 1 steps

        def _commanded(self, P, t):
            self.seen.append(np.array(P, dtype=float))
            Q = self.seen[0]
            commands = {}
            for v in self.task.vehicles:
                x, y, th = Q[self.task.state_slices[v.id]]
                gx, gy = goals[v.id]
                d = math.hypot(gx - x, gy - y)
                err = math.remainder(math.atan2(gy - y, gx - x) - th, 2 * math.pi)
                twist = (min(speed, d) * max(math.cos(err), 0.0), 0.0, heading_gain * err) \
                    if d > 0.01 else (0.0, 0.0, 0.0)
                commands[v.id] = (twist, t)
            return overlay(self.controller.nominal_inputs(P, t), self.task, P, commands, t,
                           0.5)[0]
    return LatePlanner()
