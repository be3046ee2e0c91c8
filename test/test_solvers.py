"""The solver registry: backends register only when they import, say what they take, and a
QP with non-finite data is not run."""
import subprocess
import sys

import numpy as np
import pytest

from coord_ros.core.errors import SolverNotFound
from coord_ros.core.qp import QP, solve
from coord_ros.core.qp.solvers import available, backend, BACKENDS, resolve


def small_qp():
    return QP(np.eye(2), np.array([-1.0, -1.0]), np.zeros((0, 2)), np.zeros(0),
              np.array([[1.0, 1.0]]), np.array([1.0]), np.full(2, -np.inf), np.full(2, np.inf))


def test_every_listed_backend_solves_and_declares_itself():
    for name in available():
        sol = solve(small_qp(), name)
        assert sol.found is True, name
        np.testing.assert_allclose(sol.x, [0.5, 0.5], atol=1e-4)   # proxqp: 1.2e-5
        assert sol.solve_time >= 0.0 and sol.build_time >= 0.0
        if name != 'auto':
            b = backend(name)
            assert b.dense or b.sparse


def test_auto_is_dense_when_small_and_sparse_when_large():
    assert backend('auto', 10).dense
    large = resolve('auto', 10_000)
    assert large != 'daqp' and BACKENDS[large].sparse


def test_unknown_solver_names_what_is_installed():
    with pytest.raises(SolverNotFound, match='installed: auto, daqp'):
        solve(small_qp(), 'gurobi_that_is_not_here')


def test_non_finite_data_is_not_run():
    qp = small_qp()
    bad = QP(qp.H, np.array([np.nan, 0.0]), qp.A, qp.b, qp.G, qp.h, qp.lb, qp.ub)
    sol = solve(bad, 'daqp')
    assert sol.found is None and sol.x is None and 'not run: f' in sol.status


def test_a_backend_whose_library_is_missing_is_not_listed():
    code = ('import sys; sys.modules["proxsuite"] = None\n'
            'from coord_ros.core.qp.solvers import available, MISSING, solve, backend\n'
            'from coord_ros.core.errors import SolverNotFound\n'
            'assert "proxsuite" not in available() and "proxsuite" in MISSING\n'
            'try:\n    backend("proxsuite")\nexcept SolverNotFound as e:\n    print(e)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert "QP solver 'proxsuite' is not available here" in out.stdout
