"""Predicting a vehicle's state a short time ahead from one state message (``p`` and the
velocity ``p'`` it carries), for a follower whose leader's state arrives late (Theorem 3 needs
the leader's state *and motion* at the follower's control time).

The inputs the vehicle applied are recovered from its velocity (``p' = f0(p) + F(p) u``, least
squares, as :meth:`~coord_ros.core.models.base.ControlAffineModel.inputs_from_velocity`) and
held over the horizon (zero-order hold, the simulator's assumption too), and the state is
integrated with one classical RK4 step: exact up to RK4's error for a leader whose inputs do
not change in between; a leader whose inputs change at rate ``u'`` is mispredicted by about
``|F u'| tau^2 / 2``. On floats (the model's ``vector_fields_floats``): a follower runs it on
every control step, about 10 us for a unicycle.
"""
import math

import numpy as np

#: the longest a state is predicted ahead by default [s] (a follower's ``predict_horizon``,
#: the monitor's evaluation)
HORIZON = 0.25


def _inputs(f0, cols, r):
    """Least-squares ``u`` with ``sum_j u_j cols[j] = r - f0`` (normal equations)."""
    if f0 is not None:
        r = [a - b for a, b in zip(r, f0)]
    m = len(cols)
    G = [[sum(a * b for a, b in zip(ci, cj)) for cj in cols] for ci in cols]
    g = [sum(a * b for a, b in zip(ci, r)) for ci in cols]
    if m == 1 and G[0][0] > 1e-12:
        return [g[0] / G[0][0]]
    if m == 2:
        det = G[0][0] * G[1][1] - G[0][1] * G[1][0]
        if abs(det) > 1e-12:
            return [(g[0] * G[1][1] - G[0][1] * g[1]) / det,
                    (G[0][0] * g[1] - G[1][0] * g[0]) / det]
    F = np.array(cols, dtype=float).T
    return np.linalg.lstsq(F, np.array(r, dtype=float), rcond=None)[0].tolist()


def _velocity(model, q, u):
    f0, cols = model.vector_fields_floats(q)
    out = [0.0] * len(q) if f0 is None else list(f0)
    for uj, col in zip(u, cols):
        for i, c in enumerate(col):
            out[i] += uj * c
    return out


def predict(model, p, pdot, tau, horizon=math.inf):
    """``(p, p')`` (arrays) of a ``model`` vehicle ``tau`` [s] after it was at ``p`` moving
    with ``pdot``, its inputs held, predicting at most ``horizon`` ahead; ``tau <= 0`` returns
    the state as given."""
    tau = min(tau, horizon)
    if tau <= 0.0:
        return p, pdot
    p = [float(x) for x in p]
    f0, cols = model.vector_fields_floats(p)
    u = _inputs(f0, cols, [float(x) for x in pdot])
    k1 = _velocity(model, p, u)
    k2 = _velocity(model, [a + 0.5 * tau * b for a, b in zip(p, k1)], u)
    k3 = _velocity(model, [a + 0.5 * tau * b for a, b in zip(p, k2)], u)
    k4 = _velocity(model, [a + tau * b for a, b in zip(p, k3)], u)
    q = [a + tau / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
         for a, b1, b2, b3, b4 in zip(p, k1, k2, k3, k4)]
    return np.array(q), np.array(_velocity(model, q, u))
