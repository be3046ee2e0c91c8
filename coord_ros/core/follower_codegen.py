"""The single follower's float fill, generated once per compiled layout.

For one deciding vehicle the whole step is a few dozen float operations whose shape is fixed
when the layout is compiled: which constraints, in which order, how many rows each, which side
is the follower's own, the state and input dimensions, the per-row gain and margin, the mode.
:func:`generate` writes that step out as straight-line Python (no loop over rows, columns or
constraints, no list built per row) and compiles it; each constraint's values and Jacobians
still come from its own scalar ``evaluate`` (one truth per formula), and the rows are the
layout's rows in the layout's order. The generated code only uses names it is given: no text
from a scenario file enters it (names reach it as a tuple constant).

Per step, row ``k`` in the follower's inputs (paper eq. (13) with the leader's motion known):
``a_k = J_own,k F``, ``h_k = -(dt_k + J_leader,k p_leader' + J_own,k f0) - gain_k (g_k +
margin_k)``. Then, in order:

1. as many equality rows as inputs and nothing else (a root that follows references): the one
   admissible ``u`` solves ``A u = h``;
2. no equality rows and a constant Hessian: ``u = -H^-1 f`` when it keeps the bounds and every
   imposed row (the QP's minimiser, no solver call);
3. otherwise DAQP on unit-norm rows (its tolerances are absolute).

The step returns ``None`` when DAQP finds nothing or returns non-finite values; the caller then
takes the layout's bulk path, which relaxes the problem. ``test/test_layout.py`` compares this
path with the bulk path on every constraint family and model, in both modes.
"""
from dataclasses import dataclass
import math
import time

import numpy as np

from coord_ros.core.motion import assemble_motion
from coord_ros.core.qp.backend import BIG, DAQP_EQUALITY, daqp_stacked
from coord_ros.core.row_rule import allowance, BARRIER, nagumo_active, Source


@dataclass(frozen=True)
class FollowerPlan:
    """Everything the generated step of one follower is written from, fixed when its layout
    is compiled (:func:`plan_of`): who it reads, its rows in layout order and their numbers,
    how its QP is solved, and the buffers DAQP's bounds are written into.

    Attributes:
        vid, leader: the follower and its leader (None for a root); ``model``: its model.
        partners, whole, n_states: the partners of its rows off the tree's edges, those whose
            velocity it is given, and every known vehicle's state size.
        items: per constraint in layout order ``(constraint, own side first, unary, the other
            vehicle or None, the share of its allowance the row imposes)``.
        gain, margin: per row its gain (the row rule's, share included) and margin.
        n_eq, n_rows: its equality rows and all its rows; ``names``: the inequality rows.
        nagumo, active_tol: Nagumo mode and its active-set width; ``drift_free``: ``f0 = 0``.
        square: as many equality rows as inputs and nothing else (one admissible ``u``);
        gram, hinv: the model's constant ``F'F + eps I`` and its inverse, or None.
        lb, ub: input bounds (floats); ``lower``, ``upper``, ``sense``: DAQP's stacked bounds
            and flags (simple bounds, then rows), ``lower_rows`` and ``upper_rows`` their
            rows' part (views, filled each step).
    """

    vid: str
    leader: object
    model: object
    partners: tuple
    whole: frozenset
    n_states: dict
    items: tuple
    gain: tuple
    margin: tuple
    n_eq: int
    n_rows: int
    names: tuple
    nagumo: bool
    active_tol: float
    drift_free: bool
    square: bool
    gram: object
    hinv: object
    lb: tuple
    ub: tuple
    lower: np.ndarray
    upper: np.ndarray
    sense: np.ndarray

    @property
    def lower_rows(self):
        return self.lower[self.model.n_inputs:]

    @property
    def upper_rows(self):
        return self.upper[self.model.n_inputs:]


def plan_of(task, vid, options, layout, kept):
    """The :class:`FollowerPlan` of follower ``vid`` on its compiled ``layout`` (one deciding
    vehicle, its known ones as in ``kept``, a :class:`~coord_ros.core.task.KeptRows`)."""
    vehicle = task.by_id[vid]
    model = vehicle.model
    m, rows = model.n_inputs, layout.n_rows
    items = []
    for c in layout.constraints:
        other = None if len(c.vehicles) == 1 else (
            c.vehicles[1] if c.vehicles[0] == vid else c.vehicles[0])
        items.append((c, c.vehicles[0] == vid, len(c.vehicles) == 1, other,
                      float(kept.shares.get(c.name, 1.0))))
    sense = np.zeros(m + rows, dtype=np.int32)
    sense[m:m + layout.n_eq] = DAQP_EQUALITY
    gram = getattr(model, 'constant_gram', None)
    gram = None if gram is None else np.asarray(gram) + options.regularization * np.eye(m)
    known = {v: task.by_id[v].model.n_states for v in kept.known}
    return FollowerPlan(
        vid=vid, leader=vehicle.leader, model=model, partners=kept.partners,
        whole=kept.whole, n_states=known, items=tuple(items),
        gain=tuple(layout.gain.tolist()), margin=tuple(layout.margin.tolist()),
        n_eq=layout.n_eq, n_rows=rows, names=layout.ineq_names,
        nagumo=options.mode != BARRIER, active_tol=options.active_tol,
        drift_free=getattr(model, 'drift_free', False),
        square=layout.n_eq == rows == m and m <= 4, gram=gram,
        hinv=None if gram is None else np.linalg.inv(gram).tolist(),
        lb=tuple(vehicle.input_lower), ub=tuple(vehicle.input_upper),
        lower=np.concatenate([np.clip(vehicle.input_lower, -BIG, BIG), np.full(rows, -BIG)]),
        upper=np.concatenate([np.clip(vehicle.input_upper, -BIG, BIG), np.zeros(rows)]),
        sense=sense)


def _floats(x):
    """A state or velocity as a list of Python floats (numpy arrays, lists or tuples)."""
    return x.tolist() if hasattr(x, 'tolist') else [float(v) for v in x]


def _dot(a, b, n):
    """``a[0]*b[0] + ... + a[n-1]*b[n-1]`` as source text."""
    return ' + '.join(f'{a}[{k}]*{b}[{k}]' for k in range(n)) if n else '0.0'


def generate(plan, nominal, hessian):
    """The generated ``step(states, leader_velocity, t, nominal, partner_velocities) ->
    Motion | None`` of a :class:`FollowerPlan`; ``nominal(p, p_leader, v_leader, t)`` gives
    ``p'_nom`` when a step is given no nominal inputs, ``hessian(Ft)`` ``F'F + eps I`` when
    the model has no constant one (DAQP through
    :func:`~coord_ros.core.qp.backend.daqp_stacked`)."""
    P = plan
    n, m = P.model.n_states, P.model.n_inputs
    leader = P.leader
    n_lead = P.n_states[leader] if leader is not None else 0
    drift = not P.drift_free
    n_eq, rows = P.n_eq, P.n_rows
    nagumo = P.nagumo
    L = []
    add = L.append
    add('def step(states, leader_velocity, t, nominal, partner_velocities=None):')
    add('    p = FLOATS(states[VID])')
    if leader is not None:
        add('    pl = FLOATS(states[LEADER])')
        add('    lvl = FLOATS(leader_velocity)')
    else:
        add('    pl = lvl = None')
    # the partners of the rows off a tree's edges: their states, and the velocities of those
    # whose motion is given (a split row's partner's motion is its own half's business)
    state_of, velocity_of, n_of = {leader: 'pl'}, {leader: 'lvl'}, {leader: n_lead}
    for k, pid in enumerate(P.partners):
        state_of[pid], n_of[pid] = f'pp{k}', P.n_states[pid]
        add(f'    pp{k} = FLOATS(states[PARTNERS[{k}]])')
        if pid in P.whole:
            velocity_of[pid] = f'pv{k}'
            add(f'    pv{k} = FLOATS(partner_velocities[PARTNERS[{k}]])')
    add('    f0l, Ft = FIELDS(p)')
    add(f'    {", ".join(f"c{q}" for q in range(m))}, = Ft')
    add('    if nominal is None:')
    add('        nom = NOMINAL(p, pl, lvl, t)')
    add('    else:')
    add('        u_ = [float(v) for v in nominal]')
    terms = [' + '.join(f'c{q}[{k}]*u_[{q}]' for q in range(m)) + (f' + f0l[{k}]' if drift
                                                                   else '')
             for k in range(n)]
    add(f'        nom = [{", ".join(terms)}]')
    add('    t = float(t)')
    r = 0
    for q, (c, first, unary, other, share) in enumerate(P.items):
        o_state = None if unary else state_of[other]
        args = ('(p, None, t)' if unary else
                (f'(p, {o_state}, t)' if first else f'({o_state}, p, t)'))
        add(f'    e{q} = C{q}.evaluate{args}')
        own = 'jac_i' if (unary or first) else 'jac_j'
        side = None if unary else ('jac_j' if first else 'jac_i')
        add(f'    J, V, D = e{q}.{own}, e{q}.value, e{q}.dt')
        if side is not None:
            add(f'    O = e{q}.{side}')
        for k in range(c.n_rows):
            add(f'    j = J[{k}]')
            for col in range(m):
                add(f'    a{r}_{col} = {_dot("j", f"c{col}", n)}')
            const = f'D[{k}]' if share == 1.0 else f'{share!r}*D[{k}]'
            if other is not None and velocity_of.get(other) is not None:
                const += f' + {_dot(f"O[{k}]", velocity_of[other], n_of[other])}'
            if drift:
                const += f' + {_dot("j", "f0l", n)}'
            add(f'    v{r} = V[{k}]')
            add(f'    h{r} = {allowance(P.gain[r], Source(f"v{r}"), P.margin[r], Source(const))}')
            r += 1
    # f = F' (f0 - p'_nom)
    if drift:
        add(f'    d_ = [{", ".join(f"f0l[{k}] - nom[{k}]" for k in range(n))}]')
        for col in range(m):
            add(f'    f{col} = {_dot(f"c{col}", "d_", n)}')
    else:
        for col in range(m):
            add(f'    f{col} = -({_dot(f"c{col}", "nom", n)})')

    def imposed(k):       # the row rule's active set, as text
        return nagumo_active(Source(f'v{n_eq + k}'), P.active_tol)

    add('    xs = None')
    row_a = (lambda k: f'[{", ".join(f"a{k}_{col}" for col in range(m))}]')
    bounds_ok = ' and '.join(f'LB[{q}] <= xs[{q}] <= UB[{q}]' for q in range(m))
    if P.square:
        add(f'    xs = SOLVE_SQUARE([{", ".join(row_a(k) for k in range(rows))}], '
            f'[{", ".join(f"h{k}" for k in range(rows))}])')
        add(f'    if xs is not None and not ({bounds_ok}):')
        add('        xs = None')
        add("    solver = 'unique'")
    elif P.hinv is not None and not n_eq:
        for q in range(m):
            add(f'    u{q} = -({" + ".join(f"{P.hinv[q][k]!r}*f{k}" for k in range(m))})')
        checks = [f'LB[{q}] <= u{q} <= UB[{q}]' for q in range(m)]
        for k in range(rows):
            lhs = ' + '.join(f'a{k}_{col}*u{col}' for col in range(m))
            cond = f'{lhs} <= h{k}'
            checks.append(f'(not {imposed(k - n_eq)} or {cond})' if nagumo and k >= n_eq
                          else cond)
        add(f'    if {" and ".join(checks)}:')
        add(f'        xs = [{", ".join(f"u{q}" for q in range(m))}]')
        add("    solver = 'unconstrained'")
    add('    start = PERF()')
    add('    if xs is None:')
    add("        solver = 'daqp'")
    for k in range(rows):
        add(f'        s{k} = 1.0 / max(HYPOT({", ".join(f"a{k}_{col}" for col in range(m))}), '
            '1e-12)')
        if k < n_eq:
            add(f'        UPPER[{k}] = LOWER[{k}] = h{k}*s{k}')
        elif nagumo:
            add(f'        UPPER[{k}] = h{k}*s{k} if {imposed(k - n_eq)} else BIG')
        else:
            add(f'        UPPER[{k}] = h{k}*s{k}')
    scaled = ', '.join('[' + ', '.join(f'a{k}_{col}*s{k}' for col in range(m)) + ']'
                       for k in range(rows))
    fvec = ', '.join(f'f{c}' for c in range(m))
    add(f'        x, _, _ = DAQP(HESS(Ft), ARRAY([{fvec}]), ARRAY([{scaled}]), UPPER_ALL, '
        'LOWER_ALL, SENSE)')
    add('        if x is None:')
    add('            return None')
    add('        xs = x.tolist()')
    add('    elapsed = PERF() - start')
    if n_eq:
        res = ', '.join(f'abs({" + ".join(f"a{k}_{c}*xs[{c}]" for c in range(m))} - h{k})'
                        for k in range(n_eq))
        add(f'    res = max({res})' if n_eq > 1 else f'    res = {res}')
    else:
        add('    res = 0.0')
    vel = [' + '.join(f'c{q}[{k}]*xs[{q}]' for q in range(m))
           + (f' + f0l[{k}]' if drift else '') for k in range(n)]
    add(f'    vel = [{", ".join(vel)}]')
    if nagumo and rows > n_eq:
        flags = ', '.join(imposed(k) for k in range(rows - n_eq))
        add(f'    imposed = tuple(nm for nm, on in zip(NAMES, ({flags},)) if on)')
    else:
        add('    imposed = NAMES')
    add("    return MOTION(VEHICLES, COLUMNS, ARRAY(xs), ARRAY(vel), 'optimal', {}, res, "
        'imposed, solver, elapsed, nom)')
    source = '\n'.join(L) + '\n'
    namespace = {
        'VID': P.vid, 'LEADER': leader, 'FIELDS': P.model.vector_fields_floats,
        'NOMINAL': nominal, 'LB': list(P.lb), 'UB': list(P.ub), 'BIG': BIG,
        'UPPER': P.upper_rows, 'LOWER': P.lower_rows, 'UPPER_ALL': P.upper,
        'LOWER_ALL': P.lower, 'SENSE': P.sense, 'ARRAY': np.array, 'HYPOT': math.hypot,
        'PERF': time.perf_counter, 'SOLVE_SQUARE': solve_square,
        'DAQP': daqp_stacked, 'HESS': (lambda Ft, g=P.gram: g) if P.gram is not None else hessian,
        'MOTION': assemble_motion, 'VEHICLES': (P.vid,),
        'COLUMNS': {P.vid: slice(0, m)}, 'NAMES': P.names, 'FLOATS': _floats,
        'PARTNERS': P.partners,
    }
    for q, (c, *_) in enumerate(P.items):
        namespace[f'C{q}'] = c
    code = compile(source, f'<coord_ros follower step of {P.vid!r}>', 'exec')
    exec(code, namespace)            # our own generated text only (see the module docstring)
    fn = namespace['step']
    fn.source = source
    return fn


def solve_square(rows, rhs):
    """``x`` with ``rows x = rhs`` for a small square system on floats (Gaussian elimination
    with partial pivoting), or ``None`` when it is (nearly) singular."""
    n = len(rows)
    a = [list(r) + [b] for r, b in zip(rows, rhs)]
    scale = max(max(abs(v) for v in r[:n]) for r in a) or 1.0
    for k in range(n):
        piv = max(range(k, n), key=lambda i: abs(a[i][k]))
        if abs(a[piv][k]) <= 1e-10 * scale:
            return None
        a[k], a[piv] = a[piv], a[k]
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            if f:
                a[i] = [x - f * y for x, y in zip(a[i], a[k])]
    x = [0.0] * n
    for k in range(n - 1, -1, -1):
        x[k] = (a[k][n] - sum(a[k][j] * x[j] for j in range(k + 1, n))) / a[k][k]
    return x if all(map(math.isfinite, x)) else None
