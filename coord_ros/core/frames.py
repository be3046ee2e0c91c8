"""Planar frames: where a robot's odometry frame sits in the task's map frame.

A real base reports its pose in its own odometry frame (REP 105's ``odom``), which starts
wherever the robot was switched on; the task's states are in the map frame. The odometry
frame's origin in the map is the planar pose ``o = (o_x, o_y, o_theta)``, and a pose
``q = (q_x, q_y, q_theta)`` in odometry is, in the map,

    p_xy = R(o_theta) q_xy + o_xy,      p_theta = q_theta + o_theta,

its velocity ``p'_xy = R(o_theta) q'_xy`` and ``p'_theta = q'_theta`` (a rigid motion of the
plane). :func:`anchor` is the origin that puts a pose read in odometry at a given map pose:
the robot placed at its initial state when it starts.
"""
from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class PlanarFrame:
    """The map pose ``(x, y, theta)`` of a frame's origin (the identity: the odometry is
    already in the map frame)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def __post_init__(self):
        if not all(math.isfinite(v) for v in (self.x, self.y, self.theta)):
            raise ValueError(f'a frame origin needs three finite numbers, got '
                             f'{(self.x, self.y, self.theta)}')

    def to_map(self, p, pdot, xy_heading):
        """``(p, pdot)`` of a model's planar state read in this frame, in the map frame;
        ``xy_heading``: the positions of ``x, y`` and the heading in the state."""
        ix, iy, ih = xy_heading
        c, s = math.cos(self.theta), math.sin(self.theta)
        out, vel = np.array(p, dtype=float), np.array(pdot, dtype=float)
        out[ix] = c * p[ix] - s * p[iy] + self.x
        out[iy] = s * p[ix] + c * p[iy] + self.y
        out[ih] = p[ih] + self.theta
        vel[ix] = c * pdot[ix] - s * pdot[iy]
        vel[iy] = s * pdot[ix] + c * pdot[iy]
        return out, vel


def anchor(read, wanted, xy_heading):
    """The :class:`PlanarFrame` in which the state ``read`` (in odometry) is the map state
    ``wanted``: the odometry frame of a robot that stands at ``wanted`` when ``read`` is
    taken."""
    ix, iy, ih = xy_heading
    theta = float(wanted[ih] - read[ih])
    c, s = math.cos(theta), math.sin(theta)
    return PlanarFrame(float(wanted[ix] - (c * read[ix] - s * read[iy])),
                       float(wanted[iy] - (s * read[ix] + c * read[iy])), theta)
