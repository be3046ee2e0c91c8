"""Shared test helpers: finite differences, small tasks built in code, and the check that
each vehicle's own distributed controller equals the bulk step."""
import numpy as np

from coord_ros.core.constraints import DistanceBand, VisibilityCone
from coord_ros.core.models import ConstantSpeedUnicycle, Unicycle
from coord_ros.core.task import LEADER_FOLLOWER, Task, Vehicle


def finite_difference(fn, x, eps=1e-6):
    """Central differences of a vector function ``fn`` at ``x``: shape ``(len(fn(x)), len(x))``."""
    x = np.asarray(x, dtype=float)
    f0 = np.atleast_1d(fn(x))
    out = np.zeros((f0.size, x.size))
    for k in range(x.size):
        step = np.zeros_like(x)
        step[k] = eps
        out[:, k] = (np.atleast_1d(fn(x + step)) - np.atleast_1d(fn(x - step))) / (2 * eps)
    return out


def leader_follower_pair(leader_state, follower_state, follower_model=None, lower=1.0,
                         upper=2.0, angle=0.4):
    """A two-vehicle tree: a unicycle leader and a follower with a band and a cone."""
    lm, fm = Unicycle(), follower_model or Unicycle()
    vehicles = [Vehicle('leader', lm, tuple(leader_state)),
                Vehicle('follower', fm, tuple(follower_state), leader='leader')]
    constraints = [
        DistanceBand('band', ('leader', 'follower'), (lm, fm), lower, upper),
        VisibilityCone('view', ('leader', 'follower'), (lm, fm), angle),
    ]
    return Task(vehicles, constraints, LEADER_FOLLOWER)


__all__ = ['finite_difference', 'leader_follower_pair', 'ConstantSpeedUnicycle']


def each_vehicle_equals_bulk(task, options, rec, controllers, watch=None):
    """Step each of ``controllers`` (``{vid: VehicleController}``) along the recorded bulk
    run ``rec`` and assert its inputs equal the bulk step's for its vehicle at every step,
    to 1e-9; ``watch(k, t)`` is called after each step (to count what the controllers did).
    """
    for k in range(rec.steps_done):
        P, t = rec.states[k], rec.t[k]
        for vid, ctl in controllers.items():
            u, status, _, _ = ctl.step(P, t)
            np.testing.assert_allclose(u, rec.inputs[k][task.input_slices[vid]], atol=1e-9,
                                       rtol=0, err_msg=f'{vid} at t = {t}')
            assert status == 'optimal', (vid, t, status)
        if watch is not None:
            watch(k, t)


def sparse_rows(rng, rows, cols, most=2, fewest=0):
    """A random ``(rows, cols)`` matrix whose every row has between ``fewest`` and ``most``
    non-zero entries at random columns: the block patterns a fleet's rows make."""
    A = np.zeros((rows, cols))
    for r in range(rows):
        picked = rng.choice(cols, size=min(cols, int(rng.integers(fewest, most + 1))),
                            replace=False)
        A[r, picked] = rng.normal(size=picked.size)
    return A


def random_small_qps(rng, N, K, m):
    """``N`` random QPs of ``m`` variables and ``K`` rows, ``(H, f, G, h)``: ``H`` positive
    definite, rows ``G u <= h`` that often bind."""
    L = rng.normal(size=(N, m, m))
    H = np.einsum('nij,nkj->nik', L, L) + 0.1 * np.eye(m)
    return (H, rng.normal(size=(N, m)) * 2, rng.normal(size=(N, K, m)),
            rng.normal(size=(N, K)) * 0.5 + 0.3)
