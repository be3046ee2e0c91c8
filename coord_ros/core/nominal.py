"""Nominal motions that the motion QP stays closest to.

* :func:`input_nominal`: ``p'_nom = f0 + F u_nom(t)`` from nominal input formulas (zero
  inputs where none are given).
* :func:`make_pursuit`: a follower's nominal velocity: move with the leader and close the gap
  to the point at distance ``d*`` on the line of sight, turning to face the leader.
"""
from dataclasses import dataclass
import math

import numpy as np

from coord_ros.core.angles import wrap


@dataclass(frozen=True)
class PursuitGains:
    """Gains of :func:`pursuit`: ``position`` [1/s], ``heading`` [1/s]."""

    position: float = 1.0
    heading: float = 2.0


def input_nominal(model, p, u_nom):
    """``f0(p) + F(p) u_nom``."""
    f0, F = model.vector_fields(p)
    return f0 + F @ np.asarray(u_nom, dtype=float)


def make_pursuit(leader_model, model, distance, gains=PursuitGains()):
    """A follower's pursuit nominal as ``nominal(p, p_leader, v_leader, t) -> p'_nom``.

    With ``a = p_leader - p`` (positions), the follower's planar velocity is the leader's plus
    ``gains.position * a (1 - d*/|a|)`` (closing on the point at distance ``d*`` on the line of
    sight) and its heading rate ``gains.heading * wrap(angle(a) - th)`` (turning to face the
    leader); other states get 0. State indices are resolved once (this runs every step).
    """
    ix, iy = model.index('x'), model.index('y')
    lx, ly = leader_model.index('x'), leader_model.index('y')
    ith = model.index('theta') if 'theta' in model.state_names else None
    n = model.n_states
    kp, kh = gains.position, gains.heading

    def nominal(p, p_leader, v_leader, t):
        ax, ay = p_leader[lx] - p[ix], p_leader[ly] - p[iy]
        r = math.hypot(ax, ay)
        out = [0.0] * n
        k = kp * (1.0 - distance / r) if r > 1e-9 else 0.0
        out[ix] = v_leader[lx] + k * ax
        out[iy] = v_leader[ly] + k * ay
        if ith is not None and r > 1e-9:
            out[ith] = kh * wrap(math.atan2(ay, ax) - p[ith])
        return out
    return nominal


def make_input_nominal(model, u_nom):
    """``nominal(p, p_leader, v_leader, t) -> f0 + F u_nom(t)`` for a vehicle without a leader
    to pursue (or with its own nominal inputs)."""
    def nominal(p, p_leader, v_leader, t):
        return input_nominal(model, p, u_nom(t))
    return nominal
