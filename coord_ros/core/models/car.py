"""The kinematic car (rear-axle reference point), paper eq. (32)."""
import math

import numpy as np

from coord_ros.core.declarations import Param
from coord_ros.core.errors import ModelError
from coord_ros.core.models.base import VehicleModel
from coord_ros.core.models.planar import PlanarMotion, STEERED


class Car(VehicleModel):
    """Car-like vehicle: state ``(x, y, theta, phi)``, inputs ``(v, steer_rate)``.

    ``x' = v cos th, y' = v sin th, th' = v tan(phi) / l, phi' = steer_rate`` with wheelbase
    ``l`` [m]. Codistribution (paper, after eq. (32), right as printed): the front-wheel no-slip
    covector ``sin(th+phi) dx - cos(th+phi) dy - l cos(phi) dth`` and the rear-wheel one
    ``sin th dx - cos th dy``, ``T_K = 0``. Singular at ``phi = +-pi/2``.
    """

    kind = 'car'
    params = (Param('wheelbase', unit='m', default=1.0, low=0.0, open_low=True,
                    doc='the wheelbase l'),)
    doc = "rear-axle kinematic car, `theta' = v tan(phi) / l`, `phi' = steer_rate` (eq. 32)"
    state_names = ('x', 'y', 'theta', 'phi')
    input_names = ('v', 'steer_rate')
    drift_free = True

    def __init__(self, wheelbase=1.0):
        wheelbase = float(wheelbase)
        if not (math.isfinite(wheelbase) and wheelbase > 0.0):
            raise ModelError(f'car: wheelbase must be a positive number, got {wheelbase}')
        self.wheelbase = wheelbase

    def drift(self, p):
        return np.zeros(4)

    def input_matrix(self, p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([[c, 0.0], [s, 0.0], [math.tan(p[3]) / self.wheelbase, 0.0],
                         [0.0, 1.0]])

    def vector_fields(self, p):
        return np.zeros(4), self.input_matrix(p)

    def vector_fields_floats(self, p):
        return None, [[math.cos(p[2]), math.sin(p[2]), math.tan(p[3]) / self.wheelbase, 0.0],
                      [0.0, 0.0, 0.0, 1.0]]

    def vector_fields_batch(self, X):
        N = X.shape[0]
        F = np.zeros((N, 4, 2))
        F[:, 0, 0], F[:, 1, 0] = np.cos(X[:, 2]), np.sin(X[:, 2])
        F[:, 2, 0], F[:, 3, 1] = np.tan(X[:, 3]) / self.wheelbase, 1.0
        return np.zeros((N, 4)), F

    def planar_motion(self):
        return PlanarMotion(STEERED, 0, 1, heading=2, speed=0, turn=1, steer=3,
                            wheelbase=self.wheelbase)

    def codistribution(self, p):
        th, phi = p[2], p[3]
        return (np.array([
            [math.sin(th + phi), -math.cos(th + phi), -self.wheelbase * math.cos(phi), 0.0],
            [math.sin(th), -math.cos(th), 0.0, 0.0],
        ]), np.zeros(2))

    def input_map(self, p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([[c, s, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

    def describe(self):
        return {'model': self.kind, 'wheelbase': self.wheelbase}
