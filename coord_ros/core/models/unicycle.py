"""The unicycle ``x' = v cos th, y' = v sin th, th' = omega`` (paper eq. (29))."""
import math

import numpy as np

from coord_ros.core.models.base import VehicleModel
from coord_ros.core.models.planar import HEADING, PlanarMotion


class Unicycle(VehicleModel):
    """Unicycle with state ``(x, y, theta)`` and inputs ``(v, omega)``.

    Kinematic codistribution (paper, below eq. (29)): ``sin th dx - cos th dy``, ``T_K = 0``.
    """

    kind = 'unicycle'
    doc = "`x' = v cos theta, y' = v sin theta, theta' = omega` (eq. 29)"
    state_names = ('x', 'y', 'theta')
    input_names = ('v', 'omega')
    drift_free = True
    constant_gram = ((1.0, 0.0), (0.0, 1.0))

    def drift(self, p):
        return np.zeros(3)

    def input_matrix(self, p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    def vector_fields(self, p):
        return np.zeros(3), self.input_matrix(p)

    def vector_fields_floats(self, p):
        return None, [[math.cos(p[2]), math.sin(p[2]), 0.0], [0.0, 0.0, 1.0]]

    def vector_fields_batch(self, X):
        N = X.shape[0]
        F = np.zeros((N, 3, 2))
        F[:, 0, 0], F[:, 1, 0], F[:, 2, 1] = np.cos(X[:, 2]), np.sin(X[:, 2]), 1.0
        return np.zeros((N, 3)), F

    def velocity_batch(self, X, U):
        out = np.empty_like(X)
        v = U[:, 0]
        np.multiply(v, np.cos(X[:, 2]), out=out[:, 0])
        np.multiply(v, np.sin(X[:, 2]), out=out[:, 1])
        out[:, 2] = U[:, 1]
        return out

    def planar_motion(self):
        return PlanarMotion(HEADING, 0, 1, heading=2, speed=0, turn=1)

    def codistribution(self, p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([[s, -c, 0.0]]), np.zeros(1)

    def input_map(self, p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([[c, s, 0.0], [0.0, 0.0, 1.0]])
