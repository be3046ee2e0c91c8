"""Namespaces: ``coord bringup --namespace NS`` puts every node and topic of
a run under NS, its lock-step ``/clock`` too, so that two runs share a ROS domain without
seeing each other: run at once in one domain, each equals ``coord sim`` and records only its
own topics.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.orchestration.graph import node_specs, ros_arguments  # noqa: E402
from ros_helpers import (assert_bag_equals_sim, finished, private_domain, SCEN,  # noqa: E402
                         start_bringup, wait_no_processes)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


def test_every_node_and_the_clock_go_under_the_namespace():
    specs = node_specs(load_scenario(THREE), str(THREE), lockstep=True, namespace='fleet_a/')
    assert {s.fqn for s in specs} == {'/fleet_a/leader/vehicle', '/fleet_a/follower1/vehicle',
                                      '/fleet_a/follower2/vehicle',
                                      '/fleet_a/follower1/follower',
                                      '/fleet_a/follower2/follower', '/fleet_a/coord/monitor'}
    assert all(s.remaps == (('/clock', '/fleet_a/clock'),) for s in specs)
    assert ros_arguments(specs[0])[-2:] == ['-r', '/clock:=/fleet_a/clock']
    assert all(s.remaps == () for s in node_specs(load_scenario(THREE), str(THREE)))


def test_two_namespaced_runs_share_a_domain_without_seeing_each_other(tmp_path):
    from rosbags.highlevel import AnyReader
    domain = private_domain(66)
    runs = {ns: start_bringup(THREE, domain, '--lockstep', '--composed', '--duration', 1.5,
                              '--namespace', ns, '--record', tmp_path / ns)
            for ns in ('fleet_a', 'fleet_b')}
    ends = {ns: finished(proc) for ns, proc in runs.items()}
    assert wait_no_processes(domain) == []
    scenario = load_scenario(THREE)
    rec = simulate(scenario, duration=1.5)
    for ns, (code, out) in ends.items():
        assert code == 0, out
        with AnyReader([tmp_path / ns]) as reader:
            topics = {c.topic for c in reader.connections}
        assert f'/{ns}/leader/state' in topics and f'/{ns}/clock' in topics, topics
        assert not [t for t in topics if t != '/diagnostics' and not t.startswith(f'/{ns}/')]
        assert_bag_equals_sim(tmp_path / ns, scenario, rec, steps=150)   # a state a step
        _assert_only_own_names(tmp_path / ns, ns, other=({'fleet_a', 'fleet_b'} - {ns}).pop())


def _assert_only_own_names(bag, ns, other):
    """Every status name, ``hardware_id`` and frame in ``bag`` is of run ``ns``; none names
    the ``other`` run sharing the domain."""
    from rosbags.highlevel import AnyReader
    names, ids, frames = set(), set(), set()
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/diagnostics':
                names |= {s.name for s in msg.status}
                ids |= {s.hardware_id for s in msg.status}
            elif conn.topic.endswith(('/odom', '/cmd_vel')):
                frames.add(msg.child_frame_id if conn.topic.endswith('/odom')
                           else msg.header.frame_id)
    assert f'coord_ros/{ns}/follower1/follower' in names, names
    assert f'coord_ros/{ns}/monitor' in names and f'{ns}/follower1' in ids, (names, ids)
    assert all(n.startswith(f'coord_ros/{ns}/') for n in names), names
    assert all(i.startswith(f'{ns}/') for i in ids), ids
    assert frames >= {f'{ns}/follower1/base_link', f'{ns}/leader/base_link'}, frames
    assert all(f.startswith(f'{ns}/') for f in frames), frames
    assert not [x for x in names | ids | frames if other in x]


def test_a_bad_namespace_is_one_line():
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, '-m', 'coord_ros', 'bringup', str(THREE),
                           '--namespace', 'fleet-a'], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stderr
    assert "namespace 'fleet-a': each part must start with a letter" in proc.stderr
