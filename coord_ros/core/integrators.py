"""Integrating ``p' = f0(p) + F(p) u`` under a zero-order-hold input."""
import numpy as np


def rk4_step(model, p, u, dt, substeps=1):
    """Advance ``p`` by ``dt`` [s] with ``u`` held, by ``substeps`` classic RK4 steps."""
    u = np.asarray(u, dtype=float)
    h = dt / substeps
    x = np.asarray(p, dtype=float).copy()
    for _ in range(substeps):
        k1 = model.velocity(x, u)
        k2 = model.velocity(x + 0.5 * h * k1, u)
        k3 = model.velocity(x + 0.5 * h * k2, u)
        k4 = model.velocity(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
