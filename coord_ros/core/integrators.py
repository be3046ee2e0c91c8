"""Integrating ``p' = f0(p) + F(p) u`` under a zero-order-hold input (classic RK4).

:func:`rk4_batch` advances every vehicle of one model at once (``vector_fields_batch``);
:func:`rk4_step` is the same arithmetic for one vehicle, so that a vehicle node and the
offline simulator produce the same states to the last bit.
"""
import numpy as np


def _velocity(model, X, U):
    return model.velocity_batch(X, U)


def rk4_batch(model, X, U, dt, substeps=1):
    """Advance the states ``X`` ``(N, n)`` by ``dt`` [s] with inputs ``U`` ``(N, l)`` held, by
    ``substeps`` classic RK4 steps each."""
    U = np.asarray(U, dtype=float)
    h = dt / substeps
    X = np.asarray(X, dtype=float)
    for _ in range(substeps):
        k1 = _velocity(model, X, U)
        k2 = _velocity(model, X + 0.5 * h * k1, U)
        k3 = _velocity(model, X + 0.5 * h * k2, U)
        k4 = _velocity(model, X + h * k3, U)
        X = X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return X


def rk4_step(model, p, u, dt, substeps=1):
    """Advance one state ``p`` by ``dt`` [s] with ``u`` held (:func:`rk4_batch` of one)."""
    return rk4_batch(model, np.asarray(p, dtype=float)[None, :],
                     np.asarray(u, dtype=float)[None, :], dt, substeps)[0]
