"""Angle wrapping used by heading and bearing constraints (corrections items 1 and 3)."""
import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap(angle):
    """Wrap a scalar angle [rad] to (-pi, pi]."""
    a = math.fmod(angle + math.pi, TWO_PI)
    if a <= 0.0:
        a += TWO_PI
    return a - math.pi


def wrap_array(angles):
    """Wrap an array of angles [rad] to (-pi, pi]."""
    a = np.mod(np.asarray(angles, dtype=float) + np.pi, TWO_PI)
    a = np.where(a <= 0.0, a + TWO_PI, a)
    return a - np.pi
