"""One small interface to many QP solvers, chosen by name: a registry of backends.

Each backend is one module of :mod:`coord_ros.core.qp.backends` that declares a
:class:`~coord_ros.core.qp.backend.Backend` (dense or sparse, finite bounds needed...) and
registers only when its library imports:

* ``'daqp'`` (DAQP direct) and ``'proxsuite'`` (ProxQP dense direct);
* every solver ``qpsolvers`` finds here, by its name (``'osqp'``, ``'clarabel'``,
  ``'proxqp'``, ``'quadprog'``...), and as ``'qpsolvers:<name>'`` to force the wrapper;
* ``'auto'``: the dense backend up to ``AUTO_DENSE_MAX`` variables, else the first registered
  sparse one of ``AUTO_SPARSE`` (the crossover is measured: ``BENCHMARKS.md``).

Every backend returns a :class:`~coord_ros.core.qp.problem.QPSolution`; "no solution" is data
(``found=False``), never an exception. An unknown or missing name raises
:class:`~coord_ros.core.errors.SolverNotFound` with what is installed.
"""
import importlib
import time

from coord_ros.core.errors import SolverNotFound
from coord_ros.core.qp.backend import row_scale  # noqa: F401  (part of the interface)
from coord_ros.core.qp.problem import QPSolution

#: Largest number of variables solved densely by ``'auto'``.
AUTO_DENSE_MAX = 600
#: ``'auto'``'s dense backend, and its sparse ones in order of preference.
AUTO_DENSE = 'daqp'
AUTO_SPARSE = ('osqp', 'clarabel', 'proxqp')

#: name -> Backend, for every backend that imports here
BACKENDS = {}
#: name -> why it is missing (its import error)
MISSING = {}


def _register():
    for module in ('daqp_', 'proxsuite_'):
        try:
            backend = importlib.import_module(f'coord_ros.core.qp.backends.{module}').BACKEND
        except ImportError as exc:
            MISSING[module.rstrip('_')] = str(exc)
            continue
        BACKENDS[backend.name] = backend


_register()
_WRAPPED = []


def _wrap():
    """Register the solvers ``qpsolvers`` has here, on first need: importing it imports
    every solver it wraps (about 0.2 s), which a process that solves with DAQP alone need
    not pay."""
    if _WRAPPED:
        return
    _WRAPPED.append(True)
    try:
        wrapper = importlib.import_module('coord_ros.core.qp.backends.qpsolvers_')
    except ImportError as exc:
        MISSING['qpsolvers'] = str(exc)
        return
    for backend in wrapper.backends():
        BACKENDS[f'qpsolvers:{backend.name}'] = backend
        BACKENDS.setdefault(backend.name, backend)


def resolve(name, n):
    """The backend name ``solve`` would use for ``name`` on ``n`` variables."""
    if name != 'auto':
        if name not in BACKENDS:
            _wrap()
        return name
    if n <= AUTO_DENSE_MAX and AUTO_DENSE in BACKENDS:
        return AUTO_DENSE
    _wrap()
    for candidate in AUTO_SPARSE:
        if candidate in BACKENDS:
            return candidate
    if BACKENDS:
        return next(iter(BACKENDS))
    raise SolverNotFound('no QP solver is installed (pip install daqp or qpsolvers[osqp])')


def backend(name, n=0):
    """The :class:`~coord_ros.core.qp.backend.Backend` for ``name`` (``'auto'`` resolved for
    ``n`` variables); :class:`SolverNotFound` naming what is installed when it is missing."""
    resolved = resolve(name, n)
    if resolved not in BACKENDS:
        why = MISSING.get(resolved.split(':')[-1])
        raise SolverNotFound(
            f'QP solver {resolved!r} is not available here'
            + (f' ({why})' if why else '')
            + f'; installed: {", ".join(available()) or "none"}')
    return BACKENDS[resolved]


def solve(qp, solver='auto', warm_start=None, **settings):
    """Solve a :class:`~coord_ros.core.qp.problem.QP` with the solver named ``solver``.

    Extra keyword arguments are forwarded to the backend as its settings.
    """
    start = time.perf_counter()
    chosen = backend(solver, qp.n)
    bad = _non_finite(qp)
    if bad:                         # never feed NaN to a solver: not run, and say why
        return QPSolution(None, None, chosen.name, f'not run: {bad} is not finite', 0.0,
                          time.perf_counter() - start)
    sol = chosen.solve(qp, warm_start, **settings)
    total = time.perf_counter() - start
    return QPSolution(sol.x, sol.found, sol.solver, sol.status, sol.solve_time,
                      max(total - sol.solve_time, 0.0))


def _non_finite(qp):
    """The name of the first QP array holding NaN or inf (bounds may be infinite), or ''.
    Matrices are checked through their sum (one pass; a NaN or inf entry makes it so)."""
    import numpy as np
    total = 0.0                      # one sum over everything: NaN or inf anywhere shows
    for name in ('f', 'b', 'h', 'H', 'A', 'G'):
        value = getattr(qp, name)
        total += float((value.data if hasattr(value, 'tocsc') else value).sum())
    if np.isfinite(total) and not (np.isnan(qp.lb).any() or np.isnan(qp.ub).any()):
        return ''
    for name in ('f', 'b', 'h', 'H', 'A', 'G'):
        value = getattr(qp, name)
        data = value.data if hasattr(value, 'tocsc') else value
        finite = (np.all(np.isfinite(data)) if name in ('f', 'b', 'h')
                  else np.isfinite(np.sum(data)))
        if not finite:
            return name
    if np.any(np.isnan(qp.lb)) or np.any(np.isnan(qp.ub)):
        return 'lb/ub'
    return ''


def available():
    """Names ``solve`` accepts on this machine (only backends that import)."""
    _wrap()
    return (['auto'] if BACKENDS else []) + list(BACKENDS)
