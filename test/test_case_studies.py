"""Paper Sec. VI: the analytic null spaces span what the code computes (with the corrections)."""
import math

from hypothesis import assume, given, strategies as st
import numpy as np

from coord_ros.core.constraints import Distance
from coord_ros.core.models import Car, ConstantSpeedUnicycle, Unicycle
from coord_ros.core.null_space import solve_equalities
from coord_ros.core.system import centralized_system
from coord_ros.core.task import Task, Vehicle

coord = st.floats(-5, 5)
angle = st.floats(-math.pi, math.pi)


def two_vehicle_task(m1, p1, m2, p2, d):
    vehicles = [Vehicle('v1', m1, tuple(p1)), Vehicle('v2', m2, tuple(p2))]
    return Task(vehicles, [Distance('d', ('v1', 'v2'), (m1, m2), d)])


def same_span(A, B, tol=1e-7):
    ra, rb = np.linalg.matrix_rank(A, tol), np.linalg.matrix_rank(B, tol)
    return ra == rb == np.linalg.matrix_rank(np.hstack([A, B]), tol)


@given(coord, coord, angle, coord, coord, angle)
def test_case_a_two_unicycles(x1, y1, t1, x2, y2, t2):
    ax, ay = x1 - x2, y1 - y2
    A1 = ax * math.cos(t1) + ay * math.sin(t1)
    A2 = ax * math.cos(t2) + ay * math.sin(t2)
    assume(abs(A1) > 1e-2 or abs(A2) > 1e-2)        # corrections: rank drops when both vanish
    assume(math.hypot(ax, ay) > 0.1)
    p1, p2 = [x1, y1, t1], [x2, y2, t2]
    task = two_vehicle_task(Unicycle(), p1, Unicycle(), p2, math.hypot(ax, ay))
    system = centralized_system(task, p1 + p2)
    eq = solve_equalities(system.A, system.b)
    K = np.array([
        [0, 0, 1, 0, 0, 0],
        [0, 0, 0, 0, 0, 1],
        [math.cos(t1) * A2, math.sin(t1) * A2, 0, math.cos(t2) * A1, math.sin(t2) * A1, 0],
    ]).T
    assert np.allclose(system.A @ K, 0.0, atol=1e-9)
    assert eq.kappa == 3 and same_span(eq.basis, K)


def test_case_a_rank_drop_when_a_is_orthogonal_to_both_headings():
    p1, p2 = [0.0, 0.0, 0.0], [0.0, -1.5, 0.0]
    system = centralized_system(two_vehicle_task(Unicycle(), p1, Unicycle(), p2, 1.5), p1 + p2)
    eq = solve_equalities(system.A, system.b)
    assert eq.rank == 2 and eq.kappa == 4


@given(coord, coord, angle, coord, coord, angle, st.floats(0.2, 3))
def test_case_b_constant_speed_and_unicycle(x1, y1, t1, x2, y2, t2, v1):
    ax, ay = x1 - x2, y1 - y2
    A2 = ax * math.cos(t2) + ay * math.sin(t2)
    assume(abs(A2) > 1e-2 and math.hypot(ax, ay) > 0.1)   # Remark singB
    p1, p2 = [x1, y1, t1], [x2, y2, t2]
    task = two_vehicle_task(ConstantSpeedUnicycle(v1), p1, Unicycle(), p2, math.hypot(ax, ay))
    system = centralized_system(task, p1 + p2)
    assert np.allclose(system.b, [0, v1, 0, 0])           # corrections 4: four entries
    eq = solve_equalities(system.A, system.b)
    B = v1 * (math.cos(t1) * ax + math.sin(t1) * ay)
    kbar = np.array([v1 * math.cos(t1), v1 * math.sin(t1), 0,
                     math.cos(t2) * B / A2, math.sin(t2) * B / A2, 0])
    K = np.array([[0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 1]]).T
    assert eq.consistent
    assert np.allclose(system.A @ kbar, system.b, atol=1e-9)
    assert eq.kappa == 2 and same_span(eq.basis, K)
    # the paper's Kbar and ours differ by a null-space motion
    diff = kbar - eq.particular
    assert np.allclose(eq.basis @ (eq.basis.T @ diff), diff, atol=1e-7)


@given(coord, coord, angle, coord, coord, angle, st.floats(-1.2, 1.2), st.floats(0.3, 2))
def test_case_c_unicycle_and_car(x1, y1, t1, x2, y2, t2, phi2, l2):
    ax, ay = x1 - x2, y1 - y2
    A1 = ax * math.cos(t1) + ay * math.sin(t1)
    A2 = ax * math.cos(t2) + ay * math.sin(t2)
    assume(math.hypot(ax, ay) > 0.1 and (abs(A1) > 1e-2 or abs(A2) > 1e-2))
    p1, p2 = [x1, y1, t1], [x2, y2, t2, phi2]
    task = two_vehicle_task(Unicycle(), p1, Car(l2), p2, math.hypot(ax, ay))
    system = centralized_system(task, p1 + p2)
    eq = solve_equalities(system.A, system.b)
    # corrections 5: basis order [x1, y1, th1, x2, y2, th2, phi2]
    K = np.array([
        [0, 0, 1, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 1],
        [math.cos(t1) * A2, math.sin(t1) * A2, 0, math.cos(t2) * A1, math.sin(t2) * A1,
         math.tan(phi2) / l2 * A1, 0],
    ]).T
    assert np.allclose(system.A @ K, 0.0, atol=1e-8)
    assert eq.kappa == 3 and same_span(eq.basis, K)
