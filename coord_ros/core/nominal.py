"""Nominal motions that the motion QP stays closest to.

* :func:`input_nominal`: ``p'_nom = f0 + F u_nom(t)`` from nominal input formulas (zero
  inputs where none are given).
* :func:`pursuit`: a follower's nominal velocity: move with the leader and close the gap to
  the point at distance ``d*`` on the line of sight, turning to face the leader.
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


def pursuit(leader_model, p_leader, v_leader, model, p, distance, gains=PursuitGains()):
    """Nominal velocity of a follower at ``p`` for a leader at ``p_leader`` moving ``v_leader``.

    ``a = p_leader - p`` (positions); the follower's planar velocity is the leader's plus
    ``gains.position * a (1 - d*/|a|)``, its heading rate ``gains.heading * wrap(angle(a) - th)``.
    States other than ``x, y, theta`` get 0.
    """
    ix, iy = model.index('x'), model.index('y')
    lx, ly = leader_model.index('x'), leader_model.index('y')
    ax, ay = p_leader[lx] - p[ix], p_leader[ly] - p[iy]
    r = math.hypot(ax, ay)
    out = np.zeros(model.n_states)
    k = gains.position * (1.0 - distance / r) if r > 1e-9 else 0.0
    out[ix] = v_leader[lx] + k * ax
    out[iy] = v_leader[ly] + k * ay
    if 'theta' in model.state_names and r > 1e-9:
        out[model.index('theta')] = gains.heading * wrap(math.atan2(ay, ax)
                                                         - p[model.index('theta')])
    return out
