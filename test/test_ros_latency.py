"""Followers that tolerate latency: a follower computes with its leader's
state predicted to its own control time from the stamp and velocity the message carries,
keeps tracking on the prediction while messages are late, and goes STALE and stops only
after ``leader_timeout``. In-process nodes on one LeanExecutor, private domain."""
import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.prediction import predict  # noqa: E402
from coord_ros.nodes.executor import LeanExecutor  # noqa: E402
from ros_helpers import private_context, SCEN, within  # noqa: E402

THREE = SCEN / 'three_unicycles_leader_follower.yaml'
LAG = 0.08                        # how old every leader state is when it is sent [s]


def test_a_late_leader_is_predicted_tracked_and_only_then_stale():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.follower_node import FollowerNode
    from coord_ros.nodes.vehicle_node import VehicleNode
    context = private_context(23)
    follower = FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('scenario_file', value=str(THREE)), Parameter('leader_timeout', value=0.5),
        Parameter('predict_horizon', value=0.25), Parameter('diagnostics_period', value=0.0)])
    vehicle = VehicleNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('initial_state', value=[-1.5, 0.5, -0.32175])])
    probe = rclpy.create_node('probe', context=context)
    nodes = (follower, vehicle, probe)
    executor = LeanExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    leader = probe.create_publisher(JointState, '/leader/state', 10)
    diags = []
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: diags.extend((time.monotonic(), s) for s in m.status
                                                     if s.name.endswith('/follower')), 100)
    calls = []
    step = follower.step

    def spy(states, lead_v, t, *rest):   # what the follower hands the core step
        calls.append((time.monotonic(), {k: np.array(v) for k, v in states.items()},
                      np.array(lead_v)))
        return step(states, lead_v, t, *rest)
    follower.step = spy
    sent = {'last': 0.0}
    v_lead = np.array([1.0, 0.0, 0.5])          # a unicycle leader turning: v = 1, omega = .5

    def publish_leader():
        now = time.monotonic()
        if now - sent['last'] < 0.01:
            return
        sent['last'] = now
        stamp_ns = probe.get_clock().now().nanoseconds - int(LAG * 1e9)
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.name = ['x', 'y', 'theta']
        msg.position = [0.0, 0.0, 0.0]
        msg.velocity = v_lead.tolist()
        leader.publish(msg)

    def spin(seconds, talk):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.002)
            if talk:
                publish_leader()
    try:
        spin(2.0, True)
        # measured beside two busy processes: 180-186 (5 runs)
        assert within('steps in 2 s', len(calls), low=51)
        # the leader's state reached the step predicted by its age: LAG plus the transport,
        # at most the horizon. The leader starts at the origin heading along x, so each
        # step's prediction says how old the state was: x = (v / omega) sin(omega age)
        model = follower.leader_model
        ahead = [c[1]['leader'] for c in calls[-20:]]
        for p in ahead:
            age = math.asin(min(p[0] * v_lead[2] / v_lead[0], 1.0)) / v_lead[2]
            assert LAG - 1e-9 <= age <= 0.25 + 1e-9, (p, age)
            assert np.allclose(p, predict(model, np.zeros(3), v_lead, age)[0], atol=1e-9), p
        ages = [math.asin(p[0] * v_lead[2] / v_lead[0]) / v_lead[2] for p in ahead]
        # the median of the last 20 (one step taken late by a busy machine, once 77 ms in a
        # full suite, does not move it); beside two busy processes 0.11-0.30 ms (4 runs)
        assert within('median transport of 20 steps [s]', float(np.median(ages)) - LAG,
                      -1e-9, 0.03)
        assert follower.lead_age >= LAG - 1e-9     # the age it used: the state's, not less
        # late: no leader state for 0.3 s (< leader_timeout): it keeps computing at its rate
        n, predicted = len(calls), follower.predicted
        quiet = time.monotonic()
        spin(0.3, False)
        # every step of the silence is computed on the prediction: 30 at 100 Hz; measured
        # beside two busy processes 21-29 (5 runs) and 28-29 (4 runs), once 14 in a full
        # suite run (the rate is the machine's; the property is one prediction a step)
        assert follower.predicted - predicted >= len(calls) - n - 1
        assert within('predicted steps in 0.3 s', follower.predicted - predicted, low=10)
        assert within('steps in 0.3 s', len(calls) - n, low=10)
        assert follower.status != 'leader stale'
        assert max(c[1]['leader'][0] for c in calls[n:]) > ahead[-1][0]   # predicted on
        # silent past leader_timeout: stale, then safe
        spin(0.5, False)
        stale = [t for t, s in diags if s.level == DiagnosticStatus.STALE and t > quiet]
        heard = follower.lead[3]          # when the follower got its last leader state
        # measured beside two busy processes: 0.502-0.509 s (5 runs)
        assert stale and within('stale after last heard [s]', stale[0] - heard, 0.5, 0.5 + 0.1)
        assert follower.status == 'leader stale'
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
