"""Predicting a late leader's state (coord_ros.core.prediction): exact under held inputs for
every model, and the error of a changing input shrinks with the square of the horizon."""
import numpy as np
import pytest

from coord_ros.core.integrators import rk4_step
from coord_ros.core.models import make_model
from coord_ros.core.prediction import predict

MODELS = [('unicycle', {}, [0.3, -0.2, 0.7], [1.2, -0.8]),
          ('constant_speed', {'speed': 1.5}, [0.0, 1.0, -2.0], [0.9]),
          ('car', {'wheelbase': 0.5}, [1.0, 0.0, 0.4, 0.2], [1.1, 0.3]),
          ('single_integrator', {}, [0.5, -0.5], [0.4, -1.0])]


@pytest.mark.parametrize('kind, params, p, u', MODELS)
def test_prediction_under_held_inputs_is_the_integrated_motion(kind, params, p, u):
    model = make_model(kind, **params)
    p, u = np.array(p), np.array(u)
    pdot = model.velocity(p, u)
    for tau in (0.01, 0.05, 0.2):
        q, qdot = predict(model, p, pdot, tau)
        assert np.allclose(q, rk4_step(model, p, u, tau), atol=1e-12)
        assert np.allclose(qdot, model.velocity(q, u), atol=1e-12)
    q, qdot = predict(model, p, pdot, 0.0)
    assert q is p and qdot is pdot


def test_prediction_error_of_a_changing_input_is_second_order_and_beats_holding_still():
    model = make_model('unicycle')
    p0 = np.array([0.0, 0.0, 0.3])

    def truth(tau, n=400):          # inputs v = 2 + t, omega = 1 - 2 t (changing)
        p, h = p0.copy(), tau / n
        for k in range(n):
            p = rk4_step(model, p, [2 + k * h, 1 - 2 * k * h], h)
        return p
    pdot0 = model.velocity(p0, [2.0, 1.0])
    errors = []
    for tau in (0.02, 0.04, 0.08):
        err = np.linalg.norm(predict(model, p0, pdot0, tau)[0] - truth(tau))
        still = np.linalg.norm(p0 - truth(tau))
        assert err < 0.05 * still
        errors.append(err)
    assert 3.0 < errors[1] / errors[0] < 5.0 and 3.0 < errors[2] / errors[1] < 5.0
