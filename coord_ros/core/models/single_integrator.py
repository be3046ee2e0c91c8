"""The planar single integrator ``x' = vx, y' = vy``: the model of most CBF examples.

Robotarium's barrier certificates and most control-barrier-function libraries start from it.
``F = I``, no drift: every planar velocity is admissible, so its kinematic codistribution is
empty (``Omega_K`` has no rows, paper eq. (8) with ``Delta = T M``).
"""
import numpy as np

from coord_ros.core.models.base import VehicleModel
from coord_ros.core.models.planar import HOLONOMIC, PlanarMotion


class SingleIntegrator(VehicleModel):
    """State ``(x, y)`` [m], inputs ``(vx, vy)`` [m/s]."""

    kind = 'single_integrator'
    doc = "`x' = vx, y' = vy`: every planar velocity (the model of most CBF examples)"
    state_names = ('x', 'y')
    input_names = ('vx', 'vy')
    drift_free = True
    constant_gram = ((1.0, 0.0), (0.0, 1.0))

    def drift(self, p):
        return np.zeros(2)

    def input_matrix(self, p):
        return np.eye(2)

    def vector_fields_floats(self, p):
        return None, [[1.0, 0.0], [0.0, 1.0]]

    def vector_fields_batch(self, X):
        N = X.shape[0]
        return np.zeros((N, 2)), np.broadcast_to(np.eye(2), (N, 2, 2)).copy()

    def planar_motion(self):
        return PlanarMotion(HOLONOMIC, 0, 1, speed=0, turn=1)

    def codistribution(self, p):
        return np.zeros((0, 2)), np.zeros(0)

    def input_map(self, p):
        return np.eye(2)

    def planar_speed_bound(self, lower, upper):
        return float(np.hypot(max(abs(lower[0]), abs(upper[0])),
                              max(abs(lower[1]), abs(upper[1]))))
