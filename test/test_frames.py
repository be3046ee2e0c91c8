"""Planar frames (``coord_ros.core.frames``): an odometry frame placed in the map is a rigid
motion of the plane, and :func:`anchor` puts a pose read in odometry at the wanted map pose."""
import math

import numpy as np
import pytest

from coord_ros.core.frames import anchor, PlanarFrame

XYH = (0, 1, 2)


def test_a_frame_moves_poses_and_velocities_rigidly():
    rng = np.random.default_rng(3)
    for _ in range(200):
        frame = PlanarFrame(*rng.uniform(-5, 5, 2), rng.uniform(-4, 4))
        a, b = rng.uniform(-3, 3, (2, 3))
        va, vb = rng.uniform(-1, 1, (2, 3))
        (pa, wa), (pb, _) = frame.to_map(a, va, XYH), frame.to_map(b, vb, XYH)
        # distances, speeds and heading differences are kept; headings turn by theta
        assert np.hypot(*(pa[:2] - pb[:2])) == pytest.approx(np.hypot(*(a[:2] - b[:2])))
        assert np.hypot(*wa[:2]) == pytest.approx(np.hypot(*va[:2]))
        assert pa[2] - pb[2] == pytest.approx(a[2] - b[2])
        assert pa[2] - a[2] == pytest.approx(frame.theta)
        assert wa[2] == va[2]
        # a velocity along the body heading stays along the heading in the map
        body = np.array([math.cos(a[2]), math.sin(a[2]), 0.0])
        _, w = frame.to_map(a, body, XYH)
        assert math.atan2(w[1], w[0]) == pytest.approx(
            math.atan2(math.sin(pa[2]), math.cos(pa[2])))


def test_anchor_puts_the_read_pose_at_the_wanted_one_and_later_poses_follow():
    read, wanted = np.array([2.0, -1.0, 0.7]), np.array([0.6, -1.4, 0.2])
    frame = anchor(read, wanted, XYH)
    p, _ = frame.to_map(read, np.zeros(3), XYH)
    assert np.allclose(p, wanted, atol=1e-12)
    # a metre forward in odometry is a metre along the wanted heading in the map
    ahead = read + [math.cos(0.7), math.sin(0.7), 0.0]
    q, _ = frame.to_map(ahead, np.zeros(3), XYH)
    assert np.allclose(q[:2] - wanted[:2], [math.cos(0.2), math.sin(0.2)], atol=1e-12)
    # the state order of the model decides which entries are x, y and the heading
    swapped = anchor(read[[2, 0, 1]], wanted[[2, 0, 1]], (1, 2, 0))
    assert (swapped.x, swapped.y, swapped.theta) == pytest.approx(
        (frame.x, frame.y, frame.theta))


def test_a_frame_origin_must_be_finite():
    with pytest.raises(ValueError, match='three finite numbers'):
        PlanarFrame(0.0, float('nan'), 0.0)
