"""The constant-speed unicycle ``p' = f0 + f1 u`` (paper eq. (31))."""
import math

import numpy as np

from coord_ros.core.declarations import Param
from coord_ros.core.errors import ModelError
from coord_ros.core.models.base import VehicleModel
from coord_ros.core.models.planar import HEADING, PlanarMotion


class ConstantSpeedUnicycle(VehicleModel):
    """Unicycle moving at a fixed speed ``speed`` [m/s]; the only input is ``omega``.

    ``f0 = (v cos th, v sin th, 0)``, ``f1 = (0, 0, 1)``. Codistribution (paper, after eq. (31)):
    ``sin th dx - cos th dy`` and ``cos th dx + sin th dy`` with ``T_K = (0, v)``.
    """

    kind = 'constant_speed'
    params = (Param('speed', unit='m/s', default=1.0, doc='its constant speed v'),)
    doc = 'a unicycle at a fixed speed, steered by `omega` (eq. 31)'
    state_names = ('x', 'y', 'theta')
    input_names = ('omega',)
    constant_gram = ((1.0,),)

    def __init__(self, speed=1.0):
        speed = float(speed)
        if not math.isfinite(speed):
            raise ModelError(f'constant_speed: speed must be finite, got {speed}')
        self.speed = speed

    def drift(self, p):
        return np.array([self.speed * math.cos(p[2]), self.speed * math.sin(p[2]), 0.0])

    def input_matrix(self, p):
        return np.array([[0.0], [0.0], [1.0]])

    def vector_fields_floats(self, p):
        v = self.speed
        return [v * math.cos(p[2]), v * math.sin(p[2]), 0.0], [[0.0, 0.0, 1.0]]

    def vector_fields_batch(self, X):
        N = X.shape[0]
        f0 = np.zeros((N, 3))
        f0[:, 0], f0[:, 1] = self.speed * np.cos(X[:, 2]), self.speed * np.sin(X[:, 2])
        F = np.zeros((N, 3, 1))
        F[:, 2, 0] = 1.0
        return f0, F

    def planar_motion(self):
        return PlanarMotion(HEADING, 0, 1, heading=2, turn=0, drift_speed=self.speed)

    def codistribution(self, p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([[s, -c, 0.0], [c, s, 0.0]]), np.array([0.0, self.speed])

    def input_map(self, p):
        return np.array([[0.0, 0.0, 1.0]])

    def describe(self):
        return {'model': self.kind, 'speed': self.speed}
