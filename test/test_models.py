import math

from hypothesis import given, strategies as st
import numpy as np
import pytest

from coord_ros.core.codistribution import affine_codistribution
from coord_ros.core.errors import ModelError
from coord_ros.core.integrators import rk4_step
from coord_ros.core.models import Car, ConstantSpeedUnicycle, GenericModel, make_model, Unicycle

angles = st.floats(-math.pi, math.pi)
coords = st.floats(-10, 10)
steer = st.floats(-1.2, 1.2)

UNICYCLE_TEXT = dict(states=['x', 'y', 'theta'], inputs=['v', 'omega'],
                     fields=[['cos(theta)', '0'], ['sin(theta)', '0'], ['0', '1']])


def same_row_space(A, B, tol=1e-9):
    r = np.linalg.matrix_rank(A, tol)
    return r == np.linalg.matrix_rank(B, tol) == np.linalg.matrix_rank(np.vstack([A, B]), tol)


def models_at(x, y, th, phi):
    return [(Unicycle(), np.array([x, y, th])),
            (ConstantSpeedUnicycle(1.7), np.array([x, y, th])),
            (Car(0.5), np.array([x, y, th, phi]))]


@given(coords, coords, angles, steer)
def test_closed_form_codistribution_matches_the_annihilator_of_F(x, y, th, phi):
    for model, p in models_at(x, y, th, phi):
        omega, tk = model.codistribution(p)
        f0, F = model.vector_fields(p)
        assert np.allclose(omega @ F, 0.0, atol=1e-12)
        assert np.allclose(omega @ f0, tk, atol=1e-12)
        num, num_t = affine_codistribution(f0, F)
        assert omega.shape == num.shape
        assert same_row_space(omega, num)
        # the affine parts agree too: T_K is determined by the covectors through f0
        coeffs = np.linalg.lstsq(num.T, omega.T, rcond=None)[0].T
        assert np.allclose(coeffs @ num_t, tk, atol=1e-9)


@given(coords, coords, angles, steer)
def test_input_map_is_a_left_inverse_and_recovers_inputs(x, y, th, phi):
    rng = np.random.default_rng(0)
    for model, p in models_at(x, y, th, phi):
        W = model.input_map(p)
        assert np.allclose(W @ model.input_matrix(p), np.eye(model.n_inputs), atol=1e-12)
        u = rng.normal(size=model.n_inputs)
        u_back, residual = model.inputs_from_velocity(p, model.velocity(p, u))
        assert np.allclose(u_back, u, atol=1e-9) and residual < 1e-9


def test_inputs_from_an_inadmissible_velocity_report_the_residual():
    u, residual = Unicycle().inputs_from_velocity(np.zeros(3), np.array([1.0, 0.5, 0.0]))
    assert residual == pytest.approx(0.5)
    assert u[0] == pytest.approx(1.0)


@given(coords, coords, angles)
def test_generic_unicycle_equals_builtin(x, y, th):
    g = GenericModel(**UNICYCLE_TEXT)
    p = np.array([x, y, th])
    assert np.allclose(g.input_matrix(p), Unicycle().input_matrix(p))
    assert same_row_space(g.codistribution(p)[0], Unicycle().codistribution(p)[0])


def test_generic_model_with_drift_gives_affine_codistribution():
    g = GenericModel(states=['x', 'y', 'theta'], inputs=['omega'],
                     fields=[['0'], ['0'], ['1']], drift=['2*cos(theta)', '2*sin(theta)', '0'])
    ref = ConstantSpeedUnicycle(2.0)
    p = np.array([0.3, -1.0, 0.8])
    omega, tk = g.codistribution(p)
    assert np.allclose(omega @ g.input_matrix(p), 0.0, atol=1e-12)
    # both describe the same affine set {p' : Omega p' = T}
    pd = ref.velocity(p, [0.37])
    assert np.allclose(omega @ pd, tk, atol=1e-12)
    assert np.allclose(ref.codistribution(p)[0] @ g.velocity(p, [0.37]), ref.codistribution(p)[1])


def test_rk4_integrates_a_circle_exactly_enough():
    model = Unicycle()
    p = np.zeros(3)
    for _ in range(100):
        p = rk4_step(model, p, [1.0, 1.0], 2 * math.pi / 100)
    assert np.allclose(p, [0.0, 0.0, 2 * math.pi], atol=1e-7)


@pytest.mark.parametrize('kind, params, match', [
    ('boat', {}, 'unknown model'),
    ('car', {'wheelbase': -1}, 'positive'),
    ('unicycle', {'speed': 1}, 'no parameter'),
    ('generic', dict(states=['x'], inputs=['u', 'w'], fields=[['1', '2']]), 'dependent'),
    ('generic', dict(states=['x', 'y'], inputs=['u'], fields=[['1']]), 'rows'),
    ('generic', dict(states=['x'], inputs=['u'], fields=[['open(1)']]), 'not an allowed'),
])
def test_bad_models_are_refused_with_a_reason(kind, params, match):
    with pytest.raises(ModelError, match=match):
        make_model(kind, **params)


@given(coords, coords, angles, steer)
def test_declared_model_shortcuts_hold(x, y, th, phi):
    for model, p in models_at(x, y, th, phi):
        f0, F = model.vector_fields(p)
        if model.drift_free:
            assert np.all(f0 == 0.0)
        if model.constant_gram is not None:
            assert np.allclose(F.T @ F, model.constant_gram, atol=1e-12)
