"""Whom a vehicle's own controller must hear: neighbour discovery by speed bounds.

In the distributed filter (:mod:`coord_ros.core.distributed`) vehicle ``i``'s QP reads a
partner ``j``'s state only through their pair rows, and a pair row farther apart than its
reach radius cannot bind (:mod:`coord_ros.core.pruning`). So ``i`` needs ``j``'s current
state only while ``j`` can be within the *listen radius* ``L`` (at least
:func:`~coord_ros.core.distributed.listen_floor`, the largest reach of ``i``'s pair rows).
Where ``j`` was last heard at ``q_j`` ``a`` seconds ago, and moves at most at ``S_j``, it is
now at least

    d_lb = |p_i - q_j| - S_j a

from ``i`` (``p_i``: ``i``'s own position now). Then

* ``need``: ``d_lb <= L``: ``j``'s rows may bind now; ``i`` computes only with a fresh state
  of ``j`` (lock-step: ``j``'s state of this tick; free-running: one younger than the
  timeout, else ``i`` holds its safe inputs and reports whom it misses);
* ``want``: ``d_lb <= L + (S_i + S_j) lead``: ``i`` listens to ``j`` (subscribes to its
  state), ``lead`` seconds before ``j`` can be needed, so that discovery has that long;
  once heard and farther, ``i`` stops listening only beyond ``L + (S_i + S_j)(lead +
  hold)`` (hysteresis, so a pair at the boundary does not subscribe and unsubscribe at
  every step).

A partner with no planar position or no finite speed bound is always wanted and needed.
With ``L = inf`` (the default) every partner is heard at every step: the distributed run on
ROS is then exactly ``coord sim``'s (a test compares them to 1e-9). With a finite ``L`` a
vehicle listens to its neighbours only: the traffic of a crowd of constant density grows as
``N`` instead of ``N^2``; its QP is still exactly the bulk step's, and only the deadlock
resolution's time-to-contact (which looks farther, over the horizon) may differ.
"""
import numpy as np


def lower_distance(own_xy, last_xy, age, speed):
    """``d_lb`` per partner: how close each can have come (module docstring). ``own_xy``
    (2,), ``last_xy`` (K, 2), ``age`` (K,) seconds since heard, ``speed`` (K,) bounds."""
    d = np.hypot(last_xy[:, 0] - own_xy[0], last_xy[:, 1] - own_xy[1])
    with np.errstate(invalid='ignore'):           # inf * 0: an unbounded partner, inf below
        moved = np.where(np.isfinite(speed), speed * np.maximum(age, 0.0), np.inf)
    return np.where(np.isfinite(d), d - moved, -np.inf)


def listening(own_xy, own_speed, last_xy, age, speed, radius, lead, hold, heard):
    """``(need, want)`` per partner (module docstring). ``heard``: whether each is listened
    to now (the hysteresis keeps those up to ``hold`` seconds' travel farther)."""
    d_lb = lower_distance(own_xy, last_xy, age, speed)
    closing = own_speed + speed
    if not np.isfinite(radius):
        everyone = np.ones(d_lb.shape, dtype=bool)
        return everyone, everyone
    with np.errstate(invalid='ignore'):
        need = d_lb <= radius
        start = d_lb <= radius + closing * lead
        keep = d_lb <= radius + closing * (lead + hold)
    need |= ~np.isfinite(closing)
    want = start | (heard & keep) | need
    return need, want
