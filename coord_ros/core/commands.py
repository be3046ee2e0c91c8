"""Nominals from outside: a planner's or a teleop's velocity command, which the safety
filter stays closest to instead of a scenario formula (``nominal: topic``), and goals set
while a run goes on (:func:`with_goal`).

A command is a twist: a forward speed ``linear_x``, a sideways one ``linear_y`` and a turn rate
``angular_z`` (``geometry_msgs/Twist`` on ROS, what Nav2's controller and teleops publish).
:func:`twist_inputs` maps it to a model's inputs by how they carry planar motion
(:meth:`~coord_ros.core.models.planar.PlanarMotion.inputs_for`), not by the model's name:

* along a heading (``unicycle``, a generic model of that form): speed ``linear_x`` and turn
  rate ``angular_z``; a constant-speed one (``constant_speed``) keeps its speed and turns;
* holonomic (``single_integrator``): ``linear_x, linear_y`` in the world frame (it has no
  heading, so no body frame);
* steered (``car``): speed ``linear_x``, and the steering rate that turns the wheels towards
  the angle giving the turn rate asked for, ``phi* = atan(l angular_z / v)`` (0 at ``v = 0``):
  ``steer_rate = STEER_GAIN (phi* - phi)``.

A model of none of these forms has no agreed twist and is refused when the scenario is read.
:func:`overlay` puts each commanded vehicle's latest command into the stacked
nominal inputs of a step, and a command older than its timeout counts as a zero twist: a
vehicle whose planner stops, or is late, stops (as safely as the filter allows).
"""
from dataclasses import replace
import math

import numpy as np

from coord_ros.core.errors import CoordError
from coord_ros.core.models.planar import UNKNOWN

#: The scenario's word for a nominal that comes from outside.
TOPIC = 'topic'


def commanded(vehicle):
    """Whether ``vehicle``'s nominal comes from outside (``nominal: topic``)."""
    return dict(vehicle.nominal).get('source') == TOPIC


def takes_twist(model):
    """Whether a twist command maps to ``model``'s inputs (module docstring)."""
    return model.planar_motion() is not None


def twist_inputs(model, p, linear_x, linear_y, angular_z):
    """The inputs of ``model`` at state ``p`` that a twist command asks for (module
    docstring); ``ValueError`` for a model without one or a non-finite value."""
    values = (float(linear_x), float(linear_y), float(angular_z))
    if not all(math.isfinite(v) for v in values):
        raise ValueError('the command has a non-finite value')
    motion = model.planar_motion()
    if motion is None:
        raise ValueError(f'a {model.kind} model takes no twist command: {UNKNOWN}')
    return motion.inputs_for(model.n_inputs, p, *values)


def stale(got, now, timeout):
    """Whether a command ``got`` (``(twist, received)`` or None) is none or older than
    ``timeout`` [s] at ``now``: a zero twist then."""
    return got is None or now - got[1] > timeout


def command_inputs(vehicle, p, got, now, timeout):
    """``(inputs, stale)`` of a commanded ``vehicle`` at its state ``p``: what its latest
    twist ``got`` (``((linear_x, linear_y, angular_z), received)`` or None) asks for, or, with
    none or one older than ``timeout`` [s] at ``now``, a zero twist (zero inputs; a car steers
    its wheels straight), ``stale`` True."""
    old = stale(got, now, timeout)
    return twist_inputs(vehicle.model, p, *((0.0, 0.0, 0.0) if old else got[0])), old


def overlay(u, task, P, commands, now, timeout):
    """``u`` (stacked nominal inputs in ``task.input_names`` order, at the stacked state ``P``)
    with every commanded vehicle's inputs replaced by what its latest twist asks for
    (:func:`command_inputs`): ``commands`` maps a vehicle id to ``((linear_x, linear_y,
    angular_z), received)`` (``received`` on the clock of ``now`` [s]). Returns ``(u,
    stale)``, ``stale`` the commanded vehicles with no command within ``timeout``."""
    out = np.array(u, dtype=float, copy=True)
    stale = []
    for v in task.vehicles:
        if not commanded(v):
            continue
        inputs, old = command_inputs(v, P[task.state_slices[v.id]], commands.get(v.id), now,
                                     timeout)
        out[task.input_slices[v.id]] = inputs
        if old:
            stale.append(v.id)
    return out, stale


class SettableNominals:
    """What the centralized and the distributed controller share for goals set during a run:
    :meth:`set_nominals` takes another task's nominals (:func:`with_goal`)."""

    def set_nominals(self, task):
        """Take the nominals of ``task``: this controller's task with other nominals; rows,
        vehicles and the deadlock handling's state stay."""
        from coord_ros.core.deadlock import compile_crowd
        from coord_ros.core.nominal import make_fleet_nominal
        self.task = task
        self._nominal = make_fleet_nominal(task)
        self.deadlock.crowd = compile_crowd(task, self.options.deadlock)


def with_commands(task, vid):
    """``task`` with vehicle ``vid``'s nominal from outside (``nominal: topic``), whatever
    the scenario gave it; :class:`CoordError` (one line) for a model without a twist."""
    v = task.by_id[vid]
    if not takes_twist(v.model):
        raise CoordError(f'{vid}: nominal_source topic takes a twist command, and the '
                         f'{v.model.kind} model has none: {UNKNOWN}')
    return _with_nominal(task, vid, {'source': TOPIC})


def _with_nominal(task, vid, nominal):
    """``task`` with vehicle ``vid``'s nominal ``nominal`` (the rest as it is)."""
    from coord_ros.core.task import Task
    return Task([replace(w, nominal=nominal) if w.id == vid else w for w in task.vehicles],
                task.constraints, task.graph, task.families)


#: The keys of a goal nominal that a new goal keeps: its gains and its route round walls.
KEPT = ('position', 'heading', 'speed', 'bias', 'route')


def with_goal(task, vid, goal, tolerance):
    """``task`` with vehicle ``vid``'s nominal the go-to-point law to ``goal`` ``(x, y)``
    (keeping the gains and route of a goal it had), whatever its nominal was. Raises
    :class:`CoordError` (one line) for a model without a goal law, a non-finite goal, or one
    no motion can reach: where a row the vehicle keeps alone is violated (inside an
    obstacle's clearance, outside a state band; :func:`~coord_ros.core.progress.
    unreachable_goals`, ``tolerance`` [m])."""
    from coord_ros.core.nominal import has_goal_law, NO_GOAL_LAW
    from coord_ros.core.progress import unreachable_goals
    from coord_ros.core.task import Task, UNDIRECTED
    v = task.by_id[vid]
    if not has_goal_law(v.model):
        raise CoordError(f'{vid}: the {v.model.kind} model has no go-to-point law: '
                         f'{NO_GOAL_LAW}')
    goal = [float(g) for g in goal]
    if len(goal) != 2 or not all(math.isfinite(g) for g in goal):
        raise CoordError(f'{vid}: the goal must be two finite numbers, got {goal}')
    spec = {k: x for k, x in dict(v.nominal).items() if k in KEPT}
    spec['goal'] = goal
    out = _with_nominal(task, vid, spec)
    alone = Task([out.by_id[vid]],                      # its own rows, nothing of its leader
                 [c for c in task.constraints if c.vehicles == (vid,)], UNDIRECTED)
    for _, row, value, gap in unreachable_goals(alone, tolerance):
        far = '' if gap == math.inf else f', about {gap:.2g} m past its boundary'
        raise CoordError(f'{vid} cannot reach the goal [{goal[0]:g}, {goal[1]:g}]: {row}, a '
                         f'row {vid} keeps, is violated there (value {value:.3g} > 0{far})')
    return out


#: The columns of a command log (``coord sim --commands``): one command a row.
LOG_COLUMNS = ('t', 'vehicle', 'linear_x', 'linear_y', 'angular_z')


class CommandLog:
    """Recorded commands (a planner's output) per vehicle, in time order: replayed through
    the filter, at each step every commanded vehicle takes its latest command at or before
    that time (:meth:`latest`), as its controller on ROS takes the latest one heard."""

    def __init__(self, rows):
        """``rows``: ``(t, vehicle, linear_x, linear_y, angular_z)`` in any order."""
        by = {}
        for t, vid, lx, ly, az in rows:
            by.setdefault(vid, []).append((float(t), float(lx), float(ly), float(az)))
        self._times, self._twists = {}, {}
        for vid, entries in by.items():
            entries.sort(key=lambda e: e[0])
            self._times[vid] = np.array([e[0] for e in entries])
            self._twists[vid] = [e[1:] for e in entries]

    def latest(self, t):
        """``{vehicle: (twist, its time)}`` of the latest command of each at or before
        ``t``, the form :func:`overlay` takes."""
        out = {}
        for vid, times in self._times.items():
            k = int(np.searchsorted(times, t + 1e-12, side='right')) - 1
            if k >= 0:
                out[vid] = (self._twists[vid][k], float(times[k]))
        return out


def read_command_log(path, task):
    """A :class:`CommandLog` from a CSV file with the header :data:`LOG_COLUMNS` (time [s]
    from the run's start, vehicle id, the twist); :class:`CoordError` (one line, with the
    row) for a malformed row, a vehicle not in ``task`` or one whose nominal is not
    ``topic``."""
    import csv
    rows = []
    try:
        with open(path, newline='') as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next(reader, [])]
            if tuple(header) != LOG_COLUMNS:
                raise CoordError(f'{path}: the first row must be the header '
                                 f'{",".join(LOG_COLUMNS)}, got {",".join(header) or "nothing"}')
            for n, row in enumerate(reader, start=2):
                if not row or not ''.join(row).strip():
                    continue
                if len(row) != len(LOG_COLUMNS):
                    raise CoordError(f'{path}:{n}: expected {len(LOG_COLUMNS)} values, got '
                                     f'{len(row)}')
                vid = row[1].strip()
                if vid not in task.by_id:
                    raise CoordError(f'{path}:{n}: unknown vehicle {vid!r} (vehicles: '
                                     f'{", ".join(task.ids)})')
                if not commanded(task.by_id[vid]):
                    raise CoordError(f'{path}:{n}: {vid} does not take commands (its '
                                     'scenario nominal is not topic)')
                try:
                    numbers = [float(row[k]) for k in (0, 2, 3, 4)]
                except ValueError:
                    raise CoordError(f'{path}:{n}: not a number in {",".join(row)}') from None
                if not all(math.isfinite(x) for x in numbers):
                    raise CoordError(f'{path}:{n}: a non-finite value in {",".join(row)}')
                rows.append((numbers[0], vid, *numbers[1:]))
    except OSError as exc:
        raise CoordError(f'{path}: cannot read it ({exc.strerror})') from None
    return CommandLog(rows)
