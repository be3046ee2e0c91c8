"""The row rule: what one constraint row imposes on a motion, for every consumer of rows (the
centralized motion QP, the distributed filter, a tree's follower, the feasibility systems).

With ``d/dt g_k = J p' + dt_k`` (the row's rate, :mod:`coord_ros.core.layout`):

* an inequality row in mode ``'barrier'`` (every row, a control barrier function):
  ``J p' <= -(dt_k + alpha (g_k + margin))``, the row's *allowance*;
* in mode ``'nagumo'`` (the paper, Theorems 1-3 on the active set ``chi(P)``): the same with
  ``alpha = 0``, on the rows with ``g_k >= -active_tol`` only (:func:`nagumo_active`);
* an equality row: ``J p' = -(dt_k + k Phi_k)`` (drift correction, gain ``drift_gain``);
* a pair row kept by the *reciprocal split* (the distributed filter; a tree's pairs off its
  edges): each side imposes ``share`` of the allowance on its own motion, ``share =
  SPLIT_SHARE``; the halves add up to the row (Wang, Ames and Egerstedt 2017).
"""
import numpy as np

BARRIER = 'barrier'
NAGUMO = 'nagumo'
#: each side's share of a pair row's allowance in the reciprocal split: both halves kept,
#: the row holds
SPLIT_SHARE = 0.5


def allowance(gain, values, margin, rate):
    """``-(rate + gain (values + margin))``: the most a row's motion part ``J p'`` may be
    (inequality) or must be (equality) [row units / s]; arrays of equal shape."""
    return -rate - gain * (values + margin)


def nagumo_active(values, active_tol):
    """The rows Nagumo's condition applies to: ``g >= -active_tol`` (a boolean mask)."""
    return np.asarray(values) >= -active_tol
