"""Scenario files: a task, its initial state, the controller settings, in YAML.

The format is documented in ``docs/scenarios.md``. Every problem in a file is reported as one
:class:`~coord_ros.core.errors.ScenarioError` naming the file, the key (a path such as
``vehicles[1].initial``) and what is wrong.
"""
import contextlib
import dataclasses
from dataclasses import dataclass, field
import difflib
import gc
import math
from pathlib import Path
import re

import numpy as np
import yaml

from coord_ros.core.constraints import EQUALITY, REGISTRY as CONSTRAINTS
from coord_ros.core.constraints.obstacle import ObstacleClearance
from coord_ros.core.constraints.reference import InputReference
from coord_ros.core.constraints.state_bounds import StateBand
from coord_ros.core.deadlock import DeadlockOptions, MODES as DEADLOCK_MODES
from coord_ros.core.errors import CoordError, ExpressionError, ScenarioError
from coord_ros.core.expressions import parse
from coord_ros.core.layout import state_layout
from coord_ros.core.models import make_model, REGISTRY as MODELS
from coord_ros.core.motion import MotionOptions
from coord_ros.core.nominal import PursuitGains
from coord_ros.core.obstacles import CIRCLE, CLEARANCE, Obstacle, POLYGON
from coord_ros.core.pair_family import Constraints, NameBook, PairFamily
from coord_ros.core.placement import place, PLACE_TOL, residuals
from coord_ros.core.progress import GOAL_TOLERANCE, unreachable_goals
from coord_ros.core.routing import Router
from coord_ros.core.task import LEADER_FOLLOWER, Task, UNDIRECTED, Vehicle

TOP_KEYS = ('name', 'description', 'graph', 'dt', 'duration', 'substeps', 'goal_tolerance',
            'place_initial', 'controller', 'vehicles', 'obstacles', 'clearance', 'constraints')
#: A vehicle's own keys; each model's declared parameters come on top (``MODEL_KEYS``).
BASE_VEHICLE_KEYS = ('id', 'model', 'initial', 'leader', 'limits', 'state_limits', 'reference',
                     'nominal', 'clearance')
MODEL_KEYS = tuple(dict.fromkeys(p.name for cls in MODELS.values() for p in cls.params))
VEHICLE_KEYS = BASE_VEHICLE_KEYS + MODEL_KEYS
CONTROLLER_KEYS = ('mode', 'alpha', 'margin', 'active_tol', 'drift_gain', 'slack_weight',
                   'sampled_equalities',
                   'regularization', 'solver', 'solver_settings', 'pursuit', 'deadlock',
                   'prune', 'prune_refresh', 'decompose', 'distributed')
#: ``controller.deadlock`` as a mapping: ``mode`` and the settings of DeadlockOptions
DEADLOCK_KEYS = tuple(f.name for f in dataclasses.fields(DeadlockOptions))
PURSUIT_KEYS = ('position', 'heading')
CONSTRAINT_COMMON = ('type', 'name', 'between', 'vehicle')
#: Tolerance of the initial-state check [row units].
INITIAL_TOL = 1e-6


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario.

    Attributes:
        name, description: from the file (``name`` defaults to the file's stem).
        source: the file it came from.
        task: the :class:`~coord_ros.core.task.Task` (vehicles with initial states, constraints).
        options: :class:`~coord_ros.core.motion.MotionOptions` of the controller.
        gains: pursuit gains of followers without nominal inputs.
        dt: control period [s]; duration: run length [s]; substeps: RK4 steps per period.
        raw: the parsed YAML document.
        goal_tolerance: distance to its goal [m] within which a vehicle has arrived.
        placement: how the initial state was placed on its equality rows (a
            :class:`~coord_ros.core.placement.Placement`), or None when it was on them.
        obstacles: the world's :class:`~coord_ros.core.obstacles.Obstacle` s.
        read: ``(text, document)``: the file's text and the document read from it (None
            when not from a file).
    """

    name: str
    description: str
    source: str
    task: Task
    options: MotionOptions
    gains: PursuitGains
    dt: float
    duration: float
    substeps: int = 1
    raw: dict = field(default_factory=dict)
    goal_tolerance: float = GOAL_TOLERANCE
    placement: object = None
    obstacles: tuple = ()
    read: tuple = field(default=None, repr=False, compare=False)

    @property
    def n_steps(self):
        return int(round(self.duration / self.dt))

    def document(self):
        """The scenario as YAML text (what a run directory or a bag keeps beside its data):
        the file's own text, comments and layout kept, while ``raw`` is still the document
        read from it; else ``raw`` written out (a copy with other values, or a document that
        came from no file)."""
        if self.read is not None and self.raw is self.read[1]:
            return self.read[0]
        return yaml.dump(self.raw, Dumper=_DUMPER, sort_keys=False)


class _Reader:
    def __init__(self, source):
        self.source = source

    def fail(self, key, message):
        raise ScenarioError(self.source, key, message)

    def mapping(self, value, key, allowed):
        if not isinstance(value, dict):
            self.fail(key, f'expected a mapping, got {_kind(value)}')
        for k in value:
            if not isinstance(k, str):
                self.fail(key, f'keys must be strings, got {k!r}')
            if k not in allowed:
                hint = difflib.get_close_matches(k, allowed, n=1)
                extra = f"; did you mean '{hint[0]}'?" if hint else ''
                self.fail(_join(key, k), f'unknown key (allowed: {", ".join(allowed)}){extra}')
        return value

    def number(self, value, key, positive=False, nonneg=False, integer=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f'expected a number, got {_kind(value)}')
        if not math.isfinite(value):
            self.fail(key, f'expected a finite number, got {value}')
        if integer and int(value) != value:
            self.fail(key, f'expected a whole number, got {value}')
        if positive and value <= 0:
            self.fail(key, f'must be > 0, got {value}')
        if nonneg and value < 0:
            self.fail(key, f'must be >= 0, got {value}')
        return int(value) if integer else float(value)

    def string(self, value, key):
        if not isinstance(value, str) or not value.strip():
            self.fail(key, f'expected a non-empty string, got {_kind(value)}')
        return value

    def sequence(self, value, key, length=None):
        if not isinstance(value, (list, tuple)):
            self.fail(key, f'expected a list, got {_kind(value)}')
        if length is not None and len(value) != length:
            self.fail(key, f'expected {length} entries, got {len(value)}')
        return list(value)

    def formula(self, value, key):
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            self.fail(key, f'expected a formula (string) or a number, got {_kind(value)}')
        return value


def _kind(value):
    if value is None:
        return 'nothing'
    return {dict: 'a mapping', list: 'a list', str: f'the string {value!r}',
            bool: f'{value}'}.get(type(value), f'{type(value).__name__} {value!r}')


def _name(value):
    """A name as a message quotes it: ``'bicycle'`` (other values as :func:`_kind` says)."""
    return repr(value) if isinstance(value, str) else _kind(value)


def _join(key, sub):
    return f'{key}.{sub}' if key else str(sub)


#: the tag of a merge key (``<<: *anchor``), which takes another mapping's keys
_MERGE = 'tag:yaml.org,2002:merge'


class _UniqueKeyLoader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
    """A safe YAML loader that refuses a key given twice in one mapping (PyYAML would keep
    the last one silently, e.g. two ``leader`` keys: two parents)."""

    def construct_mapping(self, node, deep=False):
        merges = any(k.tag == _MERGE for k, _ in node.value)
        if not merges:
            # a mapping with fewer keys than its node's pairs has a key given twice: each key
            # is constructed once (a fleet's file: 0.03-0.04 s of its 0.2 s less)
            mapping = super().construct_mapping(node, deep=deep)
            if len(mapping) == len(node.value):
                return mapping
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == _MERGE:      # ``<<: *anchor``: its keys may be given anew
                continue
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r}', key_node.start_mark)
            try:
                seen.add(key)
            except TypeError:
                pass
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 (PyYAML) reads `1e4`, `1e-6` and `1E4` as strings: a float needs a dot and a signed
# exponent there. Scenario files take every form people write (YAML 1.2's float syntax).
_UniqueKeyLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list('-+0123456789.'))


#: libyaml's dumper where PyYAML has it (the same text, a fleet's scenario ten times faster)
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def read_yaml(text):
    """A scenario document from YAML text: a safe loader that refuses duplicate keys and
    reads numbers in exponent form (``1e4``, ``1e-6``) as numbers."""
    return yaml.load(text, Loader=_UniqueKeyLoader)


def load_scenario(path):
    """Read and validate a scenario file; raises :class:`ScenarioError` on any problem."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(path, '', 'is a directory, not a scenario file')
    if not path.is_file():
        raise ScenarioError(path, '', 'no such file')
    try:
        text = path.read_text()
        data = read_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise ScenarioError(path, '', f'not valid YAML{where}: '
                            f'{getattr(exc, "problem", None) or exc}') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(path, '', f'cannot be read: {exc}') from None
    return dataclasses.replace(parse_scenario(data, path), read=(text, data))


def parse_scenario(data, source='<scenario>'):
    """Validate a parsed YAML document into a :class:`Scenario` (the garbage collector
    paused while it builds a fleet's objects, :func:`_no_collection`)."""
    with _no_collection():
        return _parse_scenario(data, source)


def _parse_scenario(data, source):
    r = _Reader(str(source))
    r.mapping(data, '', TOP_KEYS)
    for required in ('vehicles', 'dt', 'duration'):
        if required not in data:
            r.fail(required, 'missing (required)')
    graph = data.get('graph', UNDIRECTED)
    if graph not in (UNDIRECTED, LEADER_FOLLOWER):
        r.fail('graph', f"must be '{UNDIRECTED}' or '{LEADER_FOLLOWER}', got {_kind(graph)}")
    dt = r.number(data['dt'], 'dt', positive=True)
    duration = r.number(data['duration'], 'duration', nonneg=True)
    if duration / dt > 10_000_000:
        r.fail('duration', f'{duration / dt:.0f} steps of dt = {dt} is too many')
    substeps = r.number(data.get('substeps', 1), 'substeps', positive=True, integer=True)
    goal_tolerance = r.number(data.get('goal_tolerance', GOAL_TOLERANCE), 'goal_tolerance',
                              positive=True)
    options, gains = _controller(r, data.get('controller', {}) or {}, dt)
    vehicles_raw = r.sequence(data['vehicles'], 'vehicles')
    if not vehicles_raw:
        r.fail('vehicles', 'needs at least one vehicle')
    vehicles, extra, seen = [], [], set()
    for k, raw in enumerate(vehicles_raw):
        if isinstance(raw, dict) and isinstance(raw.get('id'), str) and raw['id'] in seen:
            r.fail(f'vehicles[{k}].id', f'duplicate vehicle id {raw["id"]!r}')
        vehicle, constraints = _vehicle(r, raw, f'vehicles[{k}]', graph)
        vehicles.append(vehicle)
        seen.add(vehicle.id)
        extra.extend(constraints)
    models = {v.id: v.model for v in vehicles}
    obstacles = _obstacles(r, data)
    constraints = list(extra) + _clearances(r, data, vehicles_raw, vehicles, obstacles)
    names = NameBook()
    names.add(c.name for c in constraints)   # distinct: named after their vehicle, obstacle
    count = len(constraints)
    keys = []                      # (where in the file, the constraint names it made)
    families = []                  # the between: all lines, as arrays
    leader_of = {v.id: v.leader for v in vehicles}
    for k, raw in enumerate(r.sequence(data.get('constraints', []) or [], 'constraints')):
        key = f'constraints[{k}]'
        pairs = _all_pairs(r, raw, key, models, leader_of, graph)
        each = _all_vehicles(r, raw, key, models) if pairs is None else None
        base = raw.get('name') or raw.get('type') if isinstance(raw, dict) else None
        if pairs is not None:
            family = _pair_family(r, raw, key, models, pairs, base, count)
            _check_couples(r, family.reps, key)
            families.append(family)
            made = [family]                     # standing for its members
            new = family.names
        elif each is not None:
            made = [_constraint(r, {**raw, 'vehicle': vid, 'name': f'{base}_{vid}'}, key,
                                models) for vid in each]
        else:
            made = [_constraint(r, raw, key, models)]
        if each is not None:
            for c in made:
                c.family = str(base)
        if pairs is None:
            new = [c.name for c in made]
        twice = names.add_family(family) if pairs is not None else names.add(new)
        if twice is not None:
            r.fail(f'{key}.name', f'duplicate constraint name {twice!r}')
        keys.append((key, new))
        constraints.extend(made)
        count += len(new)
    if graph == LEADER_FOLLOWER:
        _check_leaders(r, vehicles)
    try:
        task = Task(vehicles, Constraints(constraints), graph, families)
    except CoordError as exc:
        # a constraint the tree cannot keep is reported where it was written
        where = next((key for key, new in keys for c in new
                      if f'constraint {c} ' in str(exc)), 'vehicles')
        r.fail(where, str(exc))
    place_initial = data.get('place_initial', True)
    if not isinstance(place_initial, bool):
        r.fail('place_initial', f'expected true or false, got {_kind(place_initial)}')
    task, placement = _check_initial(r, task, place_initial)
    for vid, row, value, gap in unreachable_goals(task, goal_tolerance):
        k = task.ids.index(vid)
        goal = ', '.join(f'{g:g}' for g in task.by_id[vid].nominal['goal'])
        far = '' if gap == math.inf else f', about {gap:.2g} m past its boundary'
        r.fail(f'vehicles[{k}].nominal.goal', f'{vid} cannot reach its goal [{goal}]: '
               f'{row}, a row {vid} keeps, is violated there (value {value:.3g} > 0{far})')
    if options.distributed:
        from coord_ros.core.distributed import check_distributable
        try:
            check_distributable(task)
        except CoordError as exc:
            r.fail('controller.distributed', str(exc))
    name = data.get('name', Path(str(source)).stem)
    return Scenario(name=str(name), description=str(data.get('description', '')),
                    source=str(source), task=task, options=options, gains=gains, dt=dt,
                    duration=duration, substeps=substeps, raw=data,
                    goal_tolerance=goal_tolerance, placement=placement,
                    obstacles=tuple(obstacles))


def _obstacles(r, data):
    """The top-level ``obstacles:`` list: :class:`~coord_ros.core.obstacles.Obstacle` s."""
    out, names = [], set()
    for k, raw in enumerate(r.sequence(data.get('obstacles', []) or [], 'obstacles')):
        key = f'obstacles[{k}]'
        r.mapping(raw, key, ('name', CIRCLE, POLYGON))
        if 'name' not in raw:
            r.fail(_join(key, 'name'), 'missing (every obstacle is named)')
        name = r.string(raw['name'], _join(key, 'name'))
        if not re.fullmatch(r'[A-Za-z][A-Za-z0-9_]*', name):
            r.fail(_join(key, 'name'), f'{name!r} must start with a letter and hold only '
                   'letters, digits and _')
        if name in names:
            r.fail(_join(key, 'name'), f'duplicate obstacle name {name!r}')
        names.add(name)
        shapes = [s for s in (CIRCLE, POLYGON) if s in raw]
        if len(shapes) != 1:
            r.fail(key, f'give one shape: {CIRCLE}: {{center: [x, y], radius: r}} or '
                   f'{POLYGON}: [[x, y], ...]')
        try:
            if shapes[0] == CIRCLE:
                circle = r.mapping(raw[CIRCLE], _join(key, CIRCLE), ('center', 'radius'))
                for part in ('center', 'radius'):
                    if part not in circle:
                        r.fail(f'{key}.circle.{part}', 'missing (required)')
                center = []
                for j, c in enumerate(r.sequence(circle['center'], f'{key}.circle.center', 2)):
                    where = f'{key}.circle.center[{j}]'
                    if isinstance(c, str):
                        try:
                            parse(c, ('t',))
                        except ExpressionError as exc:
                            r.fail(where, str(exc))
                        center.append(c)
                    else:
                        center.append(r.number(c, where))
                radius = r.number(circle['radius'], f'{key}.circle.radius', positive=True)
                out.append(Obstacle(name, CIRCLE, center=tuple(center), radius=radius))
            else:
                points = r.sequence(raw[POLYGON], _join(key, POLYGON))
                if len(points) < 3:
                    r.fail(_join(key, POLYGON), f'needs three or more vertices, got '
                           f'{len(points)}')
                vertices = tuple(tuple(r.number(v, f'{key}.polygon[{j}][{q}]') for q, v in
                                       enumerate(r.sequence(pt, f'{key}.polygon[{j}]', 2)))
                                 for j, pt in enumerate(points))
                out.append(Obstacle(name, POLYGON, vertices=vertices))
        except CoordError as exc:
            r.fail(key, str(exc))
    return out


def _clearances(r, data, vehicles_raw, vehicles, obstacles):
    """Each vehicle with planar states keeps its clearance (its own ``clearance``, else the
    top-level one, default :data:`~coord_ros.core.obstacles.CLEARANCE`) from every
    obstacle: one :class:`~coord_ros.core.constraints.obstacle.ObstacleClearance` each."""
    if 'clearance' in data:
        default = r.number(data['clearance'], 'clearance', nonneg=True)
    else:
        default = CLEARANCE
    out, routers = [], {}
    for k, (raw, v) in enumerate(zip(vehicles_raw, vehicles)):
        clearance = default
        if isinstance(raw, dict) and 'clearance' in raw:
            clearance = r.number(raw['clearance'], f'vehicles[{k}].clearance', nonneg=True)
        if not obstacles or not v.model.has_states('x', 'y'):
            continue
        for ob in obstacles:
            if ob.shape == POLYGON and clearance <= 0.0:
                r.fail(f'vehicles[{k}].clearance' if isinstance(raw, dict) and 'clearance'
                       in raw else 'clearance', f'must be > 0 from a polygon ({ob.name})')
            c = ObstacleClearance(f'obstacle:{ob.name}:{v.id}', (v.id,), (v.model,), ob,
                                  clearance)
            c.family = f'obstacle:{ob.name}'
            out.append(c)
        walls = [ob for ob in obstacles if ob.shape == POLYGON]
        if walls and 'goal' in v.nominal:       # its goal law routes round the walls
            if clearance not in routers:
                routers[clearance] = Router(walls, clearance)
            v.nominal['route'] = routers[clearance]
    return out


def _all_pairs(r, raw, key, models, leader_of, graph):
    """``between: all`` (every pair of vehicles) or ``between: {all: [a, b, ...]}`` (every
    pair of those): ``(ids, i, j)``, pair ``k`` coupling ``ids[i[k]]`` and ``ids[j[k]]``, in
    order; ``None`` for an ordinary constraint. In a leader-follower tree every pair too: a
    pair that joins a follower to its leader as ``[leader, follower]``, the others kept by
    the split (:meth:`~coord_ros.core.task.Task.off_edge`)."""
    if not isinstance(raw, dict) or 'between' not in raw:
        return None
    between = raw['between']
    if between == 'all':
        ids = list(models)
    elif isinstance(between, dict):
        ids = _listed(r, between, _join(key, 'between'), models)
    elif isinstance(between, str):
        r.fail(_join(key, 'between'), f"expected a list [a, b], 'all' or {{all: [a, b, ...]}}, "
               f'got {_kind(between)}')
    else:
        return None
    ctype = raw.get('type')
    if isinstance(ctype, str) and ctype in CONSTRAINTS and len(CONSTRAINTS[ctype].roles) != 2:
        r.fail(_join(key, 'between'), f"'all' pairs vehicles; a {ctype} constraint is on "
               'one vehicle: write vehicle: all to give it to every vehicle')
    if len(ids) < 2:
        r.fail(_join(key, 'between'), 'no pair of vehicles to constrain')
    i, j = np.triu_indices(len(ids), 1)           # (a, b) for a before b, in that order
    if graph == LEADER_FOLLOWER:     # every pair; an edge's as [leader, follower]
        at = {vid: k for k, vid in enumerate(ids)}
        leader = np.array([at.get(leader_of[vid], -1) for vid in ids], dtype=np.int64)
        flip = leader[i] == j
        i, j = np.where(flip, j, i), np.where(flip, i, j)
    return tuple(ids), i.astype(np.int64), j.astype(np.int64)


def _listed(r, value, where, models):
    """The ids of ``{all: [a, b, ...]}`` at ``where``: known vehicles, each once."""
    r.mapping(value, where, ('all',))
    if 'all' not in value:
        r.fail(where, "expected 'all' or {all: [a, b, ...]}")
    ids = [r.string(v, f'{where}.all[{k}]')
           for k, v in enumerate(r.sequence(value['all'], f'{where}.all'))]
    for vid in ids:
        if vid not in models:
            hint = difflib.get_close_matches(str(vid), list(models), n=1)
            extra = f"; did you mean '{hint[0]}'?" if hint else ''
            r.fail(f'{where}.all', f'unknown vehicle {vid!r}{extra}')
    if len(set(ids)) != len(ids):
        r.fail(f'{where}.all', 'lists a vehicle twice')
    return ids


def _all_vehicles(r, raw, key, models):
    """``vehicle: all`` (every vehicle) or ``vehicle: {all: [a, b, ...]}`` (each of those) of
    a one-vehicle constraint: the ids, in order; ``None`` for an ordinary constraint."""
    if not isinstance(raw, dict) or 'vehicle' not in raw:
        return None
    vehicle = raw['vehicle']
    where = _join(key, 'vehicle')
    if vehicle == 'all':
        ids = list(models)
    elif isinstance(vehicle, dict):
        ids = _listed(r, vehicle, where, models)
        if not ids:
            r.fail(f'{where}.all', 'no vehicle to constrain')
    else:
        return None
    ctype = raw.get('type')
    cls = CONSTRAINTS.get(ctype) if isinstance(ctype, str) else None
    if cls is not None and getattr(cls, 'min_vehicles', len(cls.roles)) != 1:
        r.fail(where, f'a {ctype} constraint couples two vehicles: use between: all for '
               'every pair')
    return ids


def _check_couples(r, made, key):
    """Refuse ``between: all`` for a constraint that reads one vehicle of each pair only (an
    ``expression`` in ``_i`` states alone): every pair would constrain its first vehicle, and
    the fleet's last vehicle none."""
    c = made[0]
    if getattr(c, 'couples', True):
        return
    r.fail(_join(key, 'between'), "'all' pairs vehicles, but this formula reads only the "
           "first vehicle's states (_i): write vehicle: all to give it to every vehicle")


def _check_leaders(r, vehicles):
    ids = {v.id for v in vehicles}
    for k, v in enumerate(vehicles):
        if v.leader is not None and v.leader not in ids:
            hint = difflib.get_close_matches(v.leader, sorted(ids), n=1)
            extra = f"; did you mean '{hint[0]}'?" if hint else ''
            r.fail(f'vehicles[{k}].leader', f'unknown leader {v.leader!r}{extra}')


def _controller(r, raw, dt):
    r.mapping(raw, 'controller', CONTROLLER_KEYS)
    kwargs = {}
    sampled = raw.get('sampled_equalities', True)
    if not isinstance(sampled, bool):
        r.fail('controller.sampled_equalities', f'expected true or false, got {_kind(sampled)}')
    kwargs['sample_time'] = dt if sampled else 0.0
    for key in ('prune', 'decompose', 'distributed'):
        if key in raw:
            if not isinstance(raw[key], bool):
                r.fail(f'controller.{key}', f'expected true or false, got {_kind(raw[key])}')
            kwargs[key] = raw[key]
    if 'prune_refresh' in raw:
        kwargs['prune_refresh'] = r.number(raw['prune_refresh'], 'controller.prune_refresh',
                                           nonneg=True)
    for key in ('alpha', 'margin', 'active_tol', 'drift_gain', 'slack_weight', 'regularization'):
        if key in raw:
            kwargs[key] = r.number(raw[key], f'controller.{key}', nonneg=True)
    if 'mode' in raw:
        if raw['mode'] not in ('barrier', 'nagumo'):
            r.fail('controller.mode', f"must be 'barrier' or 'nagumo', got {_kind(raw['mode'])}")
        kwargs['mode'] = raw['mode']
    if 'solver' in raw:
        from coord_ros.core.qp import available
        name = r.string(raw['solver'], 'controller.solver')
        known = available()
        if name not in known:
            hint = difflib.get_close_matches(name, known, n=1)
            extra = f"; did you mean '{hint[0]}'?" if hint else ''
            r.fail('controller.solver', f'unknown solver {name!r} (available here: '
                   f'{", ".join(known)}){extra}')
        kwargs['solver'] = name
    if 'solver_settings' in raw:
        settings = raw['solver_settings']
        if not isinstance(settings, dict):
            r.fail('controller.solver_settings', f'expected a mapping, got {_kind(settings)}')
        kwargs['solver_settings'] = dict(settings)
    if 'deadlock' in raw:
        kwargs['deadlock'] = _deadlock(r, raw['deadlock'])
    pursuit = r.mapping(raw.get('pursuit', {}) or {}, 'controller.pursuit', PURSUIT_KEYS)
    gains = PursuitGains(**{k: r.number(v, f'controller.pursuit.{k}', nonneg=True)
                            for k, v in pursuit.items()})
    return MotionOptions(**kwargs), gains


def _deadlock(r, raw):
    """``controller.deadlock``: a mode (``resolve``, ``report``, ``off``) or a mapping of
    ``mode`` and DeadlockOptions' settings."""
    key = 'controller.deadlock'
    if isinstance(raw, str) or isinstance(raw, bool):
        raw = {'mode': 'off' if raw is False else raw}
    r.mapping(raw, key, DEADLOCK_KEYS)
    kwargs = {}
    for name, value in raw.items():
        if name == 'mode':
            if value not in DEADLOCK_MODES:
                r.fail(_join(key, 'mode'), f'must be one of {", ".join(DEADLOCK_MODES)}, '
                       f'got {_kind(value)}')
            kwargs['mode'] = value
        else:
            kwargs[name] = r.number(value, _join(key, name), nonneg=True)
    try:
        return DeadlockOptions(**kwargs)
    except ValueError as exc:
        r.fail(key, str(exc))


def _vehicle(r, raw, key, graph):
    r.mapping(raw, key, VEHICLE_KEYS)
    for required in ('id', 'model', 'initial'):
        if required not in raw:
            r.fail(_join(key, required), 'missing (required)')
    vid = r.string(raw['id'], _join(key, 'id'))
    if not vid.replace('_', 'a').isalnum() or not vid[0].isalpha():
        r.fail(_join(key, 'id'), f'{vid!r} must start with a letter and hold only letters, '
               'digits and _ (it becomes a ROS namespace)')
    kind = raw['model']
    if not isinstance(kind, str) or kind not in MODELS:
        hint = difflib.get_close_matches(str(kind), list(MODELS), n=1)
        extra = f"; did you mean '{hint[0]}'?" if hint else ''
        r.fail(_join(key, 'model'), f'unknown model {_name(kind)} (known: '
               f'{", ".join(MODELS)}){extra}')
    declared = {p.name: p for p in MODELS[kind].params}
    params = {}
    for k in MODEL_KEYS:
        if k in raw:
            if k not in declared:
                r.fail(_join(key, k), f'model {kind!r} takes no {k!r} (it takes: '
                       f'{", ".join(declared) or "no parameters"})')
            params[k] = _param_value(r, declared[k], raw[k], _join(key, k))
    for k, p in declared.items():
        if p.required and k not in raw:
            r.fail(_join(key, k), f'missing (a {kind} model needs {", ".join(declared)})')
    try:
        model = make_model(kind, **params)
    except (CoordError, TypeError) as exc:
        r.fail(_join(key, 'model'), str(exc))
    initial = _state(r, raw['initial'], _join(key, 'initial'), model)
    lower, upper = _limits(r, raw.get('limits', {}) or {}, _join(key, 'limits'), model)
    leader = raw.get('leader')
    if leader is not None:
        leader = r.string(leader, _join(key, 'leader'))
        if graph != LEADER_FOLLOWER:
            r.fail(_join(key, 'leader'), "only a 'graph: leader_follower' scenario has leaders")
        if leader == vid:
            r.fail(_join(key, 'leader'), f'vehicle {vid!r} cannot lead itself')
    nominal = _nominal(r, raw.get('nominal', {}) or {}, _join(key, 'nominal'), model)
    constraints = []
    if raw.get('reference'):
        refs = _input_formulas(r, raw['reference'], _join(key, 'reference'), model)
        try:
            constraints.append(InputReference(f'{vid}_reference', (vid,), (model,), refs))
        except CoordError as exc:
            r.fail(_join(key, 'reference'), str(exc))
    state_limits = raw.get('state_limits', {}) or {}
    r.mapping(state_limits, _join(key, 'state_limits'), model.state_names)
    for state, bounds in state_limits.items():
        k2 = _join(_join(key, 'state_limits'), state)
        lo, hi = (r.number(b, k2) for b in r.sequence(bounds, k2, 2))
        try:
            constraints.append(StateBand(f'{vid}_{state}_limits', (vid,), (model,), state,
                                         lo, hi))
        except CoordError as exc:
            r.fail(k2, str(exc))
    vehicle = Vehicle(vid, model, tuple(initial), tuple(lower), tuple(upper), nominal, leader)
    return vehicle, constraints


def _state(r, raw, key, model):
    if isinstance(raw, dict):
        r.mapping(raw, key, model.state_names)
        missing = [s for s in model.state_names if s not in raw]
        if missing:
            r.fail(key, f'missing {", ".join(missing)} (a {model.kind} has '
                   f'{", ".join(model.state_names)})')
        return [r.number(raw[s], _join(key, s)) for s in model.state_names]
    if not isinstance(raw, (list, tuple)):
        r.fail(key, f'expected a list [{", ".join(model.state_names)}] or a mapping '
               f'{{{", ".join(f"{s}: ..." for s in model.state_names)}}}, got {_kind(raw)}')
    values = list(raw)
    if len(values) != model.n_states:
        r.fail(key, f'a {model.kind} has {model.n_states} states '
               f'({", ".join(model.state_names)}), got {len(values)} values')
    return [r.number(v, f'{key}[{k}]') for k, v in enumerate(values)]


def _limits(r, raw, key, model):
    r.mapping(raw, key, model.input_names)
    lower = [-np.inf] * model.n_inputs
    upper = [np.inf] * model.n_inputs
    for name, bounds in raw.items():
        k = model.input_names.index(name)
        sub = _join(key, name)
        lo, hi = (r.number(b, sub) for b in r.sequence(bounds, sub, 2))
        if lo > hi:
            r.fail(sub, f'lower bound {lo} is above the upper bound {hi}')
        lower[k], upper[k] = lo, hi
    return lower, upper


def _input_formulas(r, raw, key, model, symbols=('t',)):
    r.mapping(raw, key, model.input_names)
    out = {}
    for name, value in raw.items():
        out[name] = r.formula(value, _join(key, name))
        try:
            parse(out[name], symbols)
        except ExpressionError as exc:
            r.fail(_join(key, name), str(exc))
    return out


GOAL_KEYS = ('goal', 'position', 'heading', 'speed', 'bias')


def _nominal(r, raw, key, model):
    """A vehicle's ``nominal``: formulas of its own state and ``t`` by input name, a
    go-to-point law ``{goal: [x, y], position: k, heading: k_h, speed: v_max}``, or ``topic``:
    commands from outside (:mod:`coord_ros.core.commands`; zero inputs until one comes)."""
    from coord_ros.core.commands import takes_twist, TOPIC
    from coord_ros.core.models.planar import UNKNOWN
    from coord_ros.core.nominal import has_goal_law, NO_GOAL_LAW
    if isinstance(raw, str):
        if raw != TOPIC:
            r.fail(key, f'unknown nominal {raw!r} (a mapping of formulas or a goal, or '
                   f"'{TOPIC}': commands from the vehicle's nominal_cmd_vel topic)")
        if not takes_twist(model):
            r.fail(key, f'nominal: {TOPIC} takes a twist command, and the {model.kind} '
                   f'model has none: {UNKNOWN}')
        return {'source': TOPIC}
    if isinstance(raw, dict) and 'goal' in raw:
        r.mapping(raw, key, GOAL_KEYS)
        if not has_goal_law(model):
            r.fail(_join(key, 'goal'), f'the {model.kind} model has no goal law: '
                   f'{NO_GOAL_LAW}')
        goal = [r.number(v, f'{key}.goal[{k}]')
                for k, v in enumerate(r.sequence(raw['goal'], _join(key, 'goal'), 2))]
        out = {'goal': goal}
        for k in GOAL_KEYS[1:]:
            if k in raw:
                out[k] = r.number(raw[k], _join(key, k), positive=k != 'bias')
        return out
    if isinstance(raw, dict) and has_goal_law(model):
        inputs = tuple(model.input_names)
        for k in raw:
            if isinstance(k, str) and k not in inputs:
                hint = difflib.get_close_matches(k, inputs + GOAL_KEYS, n=1)
                extra = f"; did you mean '{hint[0]}'?" if hint else ''
                r.fail(_join(key, k), f'unknown key (allowed: {", ".join(inputs)} as '
                       f'formulas, or goal: [x, y] with {", ".join(GOAL_KEYS[1:])}){extra}')
    return _input_formulas(r, raw, key, model, tuple(model.state_names) + ('t',))


def _constraint(r, raw, key, models):
    if not isinstance(raw, dict):
        r.fail(key, f'expected a mapping, got {_kind(raw)}')
    if 'type' not in raw:
        r.fail(_join(key, 'type'), f'missing (known types: {", ".join(CONSTRAINTS)})')
    ctype = raw['type']
    if not isinstance(ctype, str) or ctype not in CONSTRAINTS:
        hint = difflib.get_close_matches(str(ctype), list(CONSTRAINTS), n=1)
        extra = f"; did you mean '{hint[0]}'?" if hint else ''
        r.fail(_join(key, 'type'), f'unknown constraint type {_name(ctype)} (known: '
               f'{", ".join(CONSTRAINTS)}){extra}')
    cls = CONSTRAINTS[ctype]
    declared = {p.name: p for p in cls.params}
    r.mapping(raw, key, CONSTRAINT_COMMON + _role_keys(cls) + tuple(declared))
    vehicles = _constraint_vehicles(r, raw, key, ctype, cls)
    for vid in vehicles:
        if vid not in models:
            hint = difflib.get_close_matches(str(vid), list(models), n=1)
            extra = f"; did you mean '{hint[0]}'?" if hint else ''
            r.fail(key, f'unknown vehicle {vid!r} (vehicles: {", ".join(models)}){extra}')
    required = [p.name for p in cls.params if p.required]
    params = {}
    for p in cls.params:
        if p.name not in raw:
            if p.required:
                r.fail(_join(key, p.name), f'missing (a {ctype} constraint needs '
                       f'{", ".join(required)})')
            continue
        params[p.name] = _param_value(r, p, raw[p.name], _join(key, p.name),
                                      models[vehicles[0]])
    name = raw.get('name') or f'{ctype}_{"_".join(vehicles)}'
    name = r.string(name, _join(key, 'name'))
    try:
        return cls(name, tuple(vehicles), tuple(models[v] for v in vehicles), **params)
    except CoordError as exc:
        r.fail(key, str(exc))


def _pair_family(r, raw, key, models, pairs, base, start):
    """The :class:`~coord_ros.core.pair_family.PairFamily` of a ``between: all`` line
    (``pairs`` as :func:`_all_pairs` gives them): one constraint per pair, named
    ``<base>_<a>_<b>``, its members to stand at ``start`` in the task's constraints. A
    constraint depends on its vehicles only through their models: the line is read and
    checked once per pair of models (equal ``batch_key``: the same dynamics), and every
    other pair of the same models is that constraint renamed (``Constraint.renamer``), made
    only when something asks for it (:class:`~coord_ros.core.pair_family.Constraints`)."""
    ids, i, j = pairs
    keys = {}
    # equal batch keys: equal models; each key as a small number, hashed once
    kind = np.array([keys.setdefault(models[vid].batch_key(), len(keys)) for vid in ids],
                    dtype=np.int64)
    pair_kind = kind[i] * len(keys) + kind[j]
    _, first, shape = np.unique(pair_kind, return_index=True, return_inverse=True)
    column = np.array(ids, dtype=object)
    base = str(base)
    # each name '<base>_<a>_' + '<b>': one object-array sum (a third quicker than formatting
    # half a million names one by one)
    prefix = np.array([f'{base}_{x}_' for x in ids], dtype=object)
    names = tuple((prefix[i] + column[j]).tolist())
    reps, makers = [], []
    for k in first.tolist():                    # each shape's first pair, in shape order
        c = _constraint(r, {**raw, 'between': [ids[i[k]], ids[j[k]]], 'name': names[k]},
                        key, models)
        c.batch_key()                           # asked once, kept by every renamed copy
        c.family = base
        reps.append(c)
        makers.append(c.renamer(base))
    return PairFamily(base, start, ids, i, j, shape.astype(np.int64), tuple(reps), names,
                      tuple(makers), patterned=True)


@contextlib.contextmanager
def _no_collection():
    """The cyclic garbage collector paused: making half a million objects (a pair family's
    constraints, their names and rows) otherwise sets it off every 700 allocations, each
    pass over everything made so far (measured: 3 s of the 4 the family of 499,500 pairs
    took). Nothing made here holds a cycle that would need it."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _role_keys(cls):
    """Keys that name a constraint's vehicles besides ``between`` and ``vehicle``: its roles
    when they have names of their own (target, observer)."""
    return tuple(cls.roles) if cls.roles not in (('i', 'j'), ('vehicle',)) else ()


def _constraint_vehicles(r, raw, key, ctype, cls):
    roles = cls.roles
    named = [k for k in roles if k not in ('i', 'j', 'vehicle')]
    if named and any(k in raw for k in named):
        for k in named:
            if k not in raw:
                r.fail(_join(key, k), f'missing (give {" and ".join(named)})')
        return [r.string(raw[k], _join(key, k)) for k in named]
    sizes = tuple(range(getattr(cls, 'min_vehicles', len(roles)), len(roles) + 1))
    if 'vehicle' in raw:
        if 1 not in sizes:
            r.fail(_join(key, 'vehicle'), f'a {ctype} constraint couples two vehicles: '
                   'use between: [a, b]')
        return [r.string(raw['vehicle'], _join(key, 'vehicle'))]
    if 'between' not in raw:
        r.fail(key, "missing 'between: [a, b]' (or 'vehicle: a' for a one-vehicle constraint)")
    between = r.sequence(raw['between'], _join(key, 'between'))
    if len(between) not in sizes:
        want = ' or '.join(str(n) for n in sizes)
        r.fail(_join(key, 'between'), f'a {ctype} constraint couples {want} vehicles '
               f'({", ".join(roles)}), got {len(between)}')
    return [r.string(v, f'{key}.between[{k}]') for k, v in enumerate(between)]


def _param_value(r, p, value, key, model=None):
    """A declared parameter's value from the file, checked against its declaration."""
    from coord_ros.core import declarations as d
    if p.kind == d.NUMBER:
        number = r.number(value, key)
        problem = p.check_number(number)
        if problem:
            r.fail(key, problem)
        return number
    if p.kind == d.FORMULA:
        return r.formula(value, key)
    if p.kind == d.OFFSET:
        return [r.formula(v, f'{key}[{k}]') for k, v in enumerate(r.sequence(value, key, 2))]
    if p.kind == d.INPUTS:
        return _input_formulas(r, value, key, model)
    if p.kind == d.STRING:
        text = r.string(value, key)
        if p.choices and text not in p.choices:
            r.fail(key, f"must be {' or '.join(repr(c) for c in p.choices)}, got {text!r}")
        return text
    if p.kind == d.NAMES:
        return [r.string(v, f'{key}[{k}]') for k, v in enumerate(r.sequence(value, key))]
    if p.kind == d.FORMULA_LIST:
        return [r.formula(v, f'{key}[{k}]') for k, v in enumerate(r.sequence(value, key))]
    if p.kind == d.FORMULA_ROWS:
        return [[r.formula(v, f'{key}[{k}][{q}]')
                 for q, v in enumerate(r.sequence(row, f'{key}[{k}]'))]
                for k, row in enumerate(r.sequence(value, key))]
    raise AssertionError(f'undeclared parameter kind {p.kind!r}')


def _check_initial(r, task, place_initial):
    """The initial state keeps every state row; one a little off its equality rows (within
    :data:`~coord_ros.core.placement.PLACE_TOL`) is placed on them when ``place_initial``:
    ``(task, Placement or None)``."""
    P = task.initial_state()
    placement = None
    off = [(name, value) for name, value in residuals(task, P)
           if not (abs(value) <= INITIAL_TOL)]
    if off:
        name, value = max(off, key=lambda nv: abs(nv[1]) if math.isfinite(nv[1]) else math.inf)
        far = not (abs(value) <= PLACE_TOL)
        if far or not place_initial:
            why = (f'beyond {PLACE_TOL:g}, within which it is placed on its equality rows'
                   if far else 'place_initial is false')
            r.fail('vehicles', f'the initial state violates {name} (equality): value '
                   f'{value:.6g}, needs = 0 (tolerance {INITIAL_TOL:g}; {why})')
        placement = place(task, P, tol=INITIAL_TOL / 10)
        if placement.state is None:
            r.fail('vehicles', f'the initial state violates {name} (equality): value '
                   f'{value:.6g}, and no nearby state keeps every equality row '
                   f'(still {placement.after:.3g} after placing)')
        X = placement.state
        vehicles = [dataclasses.replace(v, initial=tuple(float(x) for x in
                                                         X[task.state_slices[v.id]]))
                    for v in task.vehicles]
        task = Task(vehicles, task.constraints, task.graph, task.families)
    # every state row at once (a pair family's half a million in one call per family)
    layout = state_layout(task)
    eq = layout.is_eq[layout.report]
    state_row = (layout.order == 0)[layout.report]
    with np.errstate(invalid='ignore'):          # a non-finite value is reported below
        values = layout.evaluate(task.initial_state(), 0.0)
        bad = state_row & ~(np.where(eq, np.abs(values), values) <= INITIAL_TOL)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        name, value = layout.report_names[k], float(values[k])
        c = task.constraints[_constraint_index(task, name)]
        what = '= 0' if c.kind == EQUALITY else '<= 0'
        moved = ' after placing it on its equality rows' if placement else ''
        r.fail('vehicles', f'the initial state{moved} violates {name} '
               f'({c.type_name}): value {value:.6g}, needs {what} (tolerance '
               f'{INITIAL_TOL:g})')
    return task, placement


def _constraint_index(task, row):
    """The index of the constraint of ``task`` that has the row named ``row``."""
    return next(k for k, c in enumerate(task.constraints) if row in c.row_names)
