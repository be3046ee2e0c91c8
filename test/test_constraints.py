"""Every constraint's Jacobian and time derivative against finite differences."""
import math

from hypothesis import assume, given, strategies as st
import numpy as np
import pytest

from coord_ros.core.constraints import (
    Bearing, Distance, DistanceBand, ExpressionConstraint, Heading, HeadingBand, InputReference,
    RelativePosition, StateBand, VisibilityCone)
from coord_ros.core.errors import ConstraintError
from coord_ros.core.models import Car, Unicycle
from helpers import finite_difference

U, C = Unicycle(), Car(0.7)
coord = st.floats(-5, 5)
angle = st.floats(-3.0, 3.0)


def pair_constraints():
    m = (U, C)
    v = ('a', 'b')
    return [
        Distance('d', v, m, 1.3),
        DistanceBand('db', v, m, 1.0, 2.0),
        Heading('h', v, m, 0.3),
        HeadingBand('hb', v, m, -0.4, 0.5),
        Bearing('br', v, m, -0.3, 0.3),
        VisibilityCone('vis', v, m, 0.4),
        RelativePosition('rp', v, m, ['1 + 0.5*sin(t)', '-0.3*t']),
        ExpressionConstraint('ex', v, m, 'x_i*y_j - sin(theta_i + phi_j) + t**2', 'inequality'),
    ]


def check_derivatives(c, p_i, p_j, t):
    Ji, Jj = c.compute_jacobian(p_i, p_j, t)
    assert np.allclose(Ji, finite_difference(lambda x: c.compute_value(x, p_j, t), p_i),
                       atol=1e-5), c.name
    assert np.allclose(Jj, finite_difference(lambda x: c.compute_value(p_i, x, t), p_j),
                       atol=1e-5), c.name
    dt = finite_difference(lambda s: c.compute_value(p_i, p_j, s[0]), [t])[:, 0]
    assert np.allclose(c.compute_time_derivative(p_i, p_j, t), dt, atol=1e-5), c.name


@given(coord, coord, angle, coord, coord, angle, st.floats(-1.0, 1.0), st.floats(0, 5))
def test_jacobians_match_finite_differences(xi, yi, ti, xj, yj, tj, phi, t):
    p_i, p_j = np.array([xi, yi, ti]), np.array([xj, yj, tj, phi])
    assume(math.hypot(xi - xj, yi - yj) > 0.2)
    bearing = math.atan2(yi - yj, xi - xj) - tj
    for c in pair_constraints():
        if c.type_name in ('heading', 'heading_band') and abs(abs(
                (ti - tj - getattr(c, 'offset', 0.0) + math.pi) % (2 * math.pi) - math.pi)
                - math.pi) < 1e-3:
            continue                      # at the wrap point the angle jumps by 2 pi
        if c.type_name == 'bearing' and abs(abs((bearing + math.pi) % (2 * math.pi) - math.pi)
                                            - math.pi) < 1e-3:
            continue
        check_derivatives(c, p_i, p_j, t)


def test_visibility_gradient_is_the_exact_one_not_the_printed_one():
    """corrections item 2: the exact gradient of cos(D)|a| - <a, b_j>, checked at one state."""
    c = VisibilityCone('vis', ('a', 'b'), (U, U), 0.4)
    p_i, p_j = np.array([2.0, 1.0, 0.3]), np.array([0.0, 0.5, -0.2])
    a = p_i[:2] - p_j[:2]
    b = np.array([math.cos(p_j[2]), math.sin(p_j[2])])
    cj = np.array([-math.sin(p_j[2]), math.cos(p_j[2])])
    g = math.cos(0.4) * a / np.linalg.norm(a) - b
    Ji, Jj = c.compute_jacobian(p_i, p_j)
    assert np.allclose(Ji[0], [g[0], g[1], 0.0])
    assert np.allclose(Jj[0], [-g[0], -g[1], -a @ cj])


def test_heading_codistribution_is_dtheta_i_minus_dtheta_j():
    """corrections item 1: d(theta_i - theta_j - delta) = dtheta_i - dtheta_j, not theta dtheta."""
    c = Heading('h', ('a', 'b'), (U, U), 0.2)
    Ji, Jj = c.compute_jacobian(np.array([0, 0, 2.0]), np.array([1, 1, -1.0]))
    assert Ji.tolist() == [[0, 0, 1.0]] and Jj.tolist() == [[0, 0, -1.0]]


def test_heading_is_wrapped():
    c = HeadingBand('hb', ('a', 'b'), (U, U), -0.5, 0.5)
    g = c.compute_value(np.array([0, 0, math.pi - 0.1]), np.array([0, 0, -math.pi + 0.1]))
    assert g[1] == pytest.approx(-0.2 - 0.5)        # the difference is -0.2, not 2 pi - 0.2


def test_reference_rows_are_the_papers_covectors():
    c = InputReference('ref', ('a',), (U,), {'v': '2*sin(t)', 'omega': '2*cos(2*t)'})
    p = np.array([0.0, 0.0, 0.7])
    J, _ = c.compute_jacobian(p, None, 1.0)
    assert np.allclose(J, [[math.cos(0.7), math.sin(0.7), 0], [0, 0, 1]])
    assert np.allclose(c.compute_time_derivative(p, None, 1.0),
                       [-2 * math.sin(1), -2 * math.cos(2)])
    car_ref = InputReference('ref', ('c',), (C,), {'v': '1', 'steer_rate': 't'})
    J, _ = car_ref.compute_jacobian(np.array([0, 0, 0.3, 0.2]), None, 0.0)
    assert np.allclose(J, [[math.cos(0.3), math.sin(0.3), 0, 0], [0, 0, 0, 1]])


def test_state_band_rows():
    c = StateBand('lim', ('c',), (C,), 'phi', -0.5, 0.6)
    assert np.allclose(c.compute_value(np.array([0, 0, 0, 0.1])), [-0.6, -0.5])


@pytest.mark.parametrize('build, match', [
    (lambda: DistanceBand('x', ('a', 'b'), (U, U), 2.0, 1.0), 'below'),
    (lambda: VisibilityCone('x', ('a', 'b'), (U, U), 4.0), r'\(0, pi\)'),
    (lambda: Distance('x', ('a', 'a'), (U, U), 1.0), 'two different'),
    (lambda: InputReference('x', ('a',), (U,), {'speed': '1'}), "no input 'speed'"),
    (lambda: ExpressionConstraint('x', ('a', 'b'), (U, U), 'z_i + 1'), 'unknown symbol'),
    (lambda: StateBand('x', ('a',), (U,), 'phi', 0, 1), 'needs states phi'),
])
def test_bad_constraints_are_refused(build, match):
    with pytest.raises(ConstraintError, match=match):
        build()


def test_singularity_is_named_at_zero_distance():
    c = VisibilityCone('vis', ('a', 'b'), (U, U), 0.4)
    msg = c.singularity(np.array([1.0, 1.0, 0.0]), np.array([1.0, 1.0, 0.5]))
    assert msg and 'zero distance' in msg
    assert c.singularity(np.array([2.0, 1.0, 0.0]), np.array([1.0, 1.0, 0.5])) is None
