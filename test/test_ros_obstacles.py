"""Obstacles on ROS: a distributed lock-step swap past obstacles equals ``coord sim`` to 1e-9,
every vehicle keeps its clearance, and the obstacles are on ``/coord/obstacles`` (in the bag).

Uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every process it
started is gone at the end."""
import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.swarms import antipodal_swap  # noqa: E402
from ros_helpers import (  # noqa: E402,I100
    assert_bag_equals_sim, finished, private_domain, start_bringup, wait_no_processes)
from test_obstacles import brute_force_clearance  # noqa: E402,I100,I201

DURATION = 3.0


def test_distributed_lockstep_swap_past_obstacles_equals_coord_sim(tmp_path):
    doc = antipodal_swap(4, 'single_integrator', duration=DURATION, dt=0.05)
    doc['controller']['distributed'] = True
    doc['clearance'] = 0.1
    doc['obstacles'] = [
        {'name': 'pillar', 'circle': {'center': [0.7, 0.5], 'radius': 0.2}},
        {'name': 'cart', 'circle': {'center': ['-1 + 0.3*t', '-0.6'], 'radius': 0.15}},
        {'name': 'wall', 'polygon': [[-0.3, 1.4], [0.3, 1.4], [0.3, 1.5], [-0.3, 1.5]]}]
    path = tmp_path / 'swap_obstacles.yaml'
    path.write_text(yaml.safe_dump(doc))
    scenario = load_scenario(path)
    domain = private_domain(95)
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(path, domain, '--lockstep', '--composed',
                                       '--record', bag, '--duration', DURATION), timeout=300)
    assert wait_no_processes(domain) == []
    assert code in (0, 1) and 'Traceback' not in out, out
    rec = simulate(scenario, duration=DURATION)
    assert brute_force_clearance(scenario, rec) >= -1e-6
    steps = int(round(DURATION / scenario.dt))
    assert_bag_equals_sim(bag, scenario, rec, steps=steps)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    arrays = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/coord/obstacles']
        assert conns, [c.topic for c in reader.connections]
        for conn, stamp, raw in reader.messages(connections=conns):
            arrays.append((stamp, reader.deserialize(raw, conn.msgtype)))
    assert arrays
    _, last = arrays[-1]
    by_ns = {}
    for m in last.markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert sorted(by_ns) == ['obstacle/cart', 'obstacle/pillar', 'obstacle/wall']
    pillar = next(m for m in by_ns['obstacle/pillar'] if m.type == m.CYLINDER)
    assert (pillar.pose.position.x, pillar.pose.position.y) == (0.7, 0.5)
    assert pillar.scale.x == pytest.approx(0.4)
    # the clearance ring: every point 0.2 + 0.1 m from the pillar's centre
    ring = next(m for m in by_ns['obstacle/pillar'] if m.type == m.LINE_STRIP)
    r = [np.hypot(p.x - 0.7, p.y - 0.5) for p in ring.points]
    assert np.allclose(r, 0.3)
    # the cart moves: its marker follows 1 + 0.3 t
    carts = [(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.pose.position.x)
             for _, a in arrays for m in a.markers
             if m.ns == 'obstacle/cart' and m.type == m.CYLINDER]
    assert len({x for _, x in carts}) > 1
    assert all(abs(x - (-1 + 0.3 * t)) < 1e-6 for t, x in carts)
