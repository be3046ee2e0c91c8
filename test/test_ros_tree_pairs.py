"""A tree's pairs off its edges on ROS: each follower node hears its partners' states and
keeps its share of their rows.

Lock-step, ``two_trees_crossing`` (every pair but the roots' 0.4 m apart, split off the edges)
equals ``coord sim`` to 1e-9, composed and one process per robot; a follower whose partner
falls silent goes ``partner stale``, names it and holds its safe inputs.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from ros_helpers import (  # noqa: E402
    assert_bag_equals_sim, finished, private_context, private_domain, SCEN, start_bringup,
    wait_no_processes)

TREES = SCEN / 'two_trees_crossing.yaml'
#: two siblings pushed into each other by their nominals, their leader still: their split
#: separation row holds them, balanced (coord sim: a deadlock from t = 1.1 s, exit 1)
HELD = """
name: held_siblings
graph: leader_follower
dt: 0.05
duration: 4.0
controller: {mode: barrier, alpha: 5.0, margin: 0.001}
vehicles:
  - {id: r, model: single_integrator, initial: [0, 0], reference: {vx: '0', vy: '0'}}
  - {id: a, model: single_integrator, initial: [-1, 1], leader: r,
     nominal: {vx: '0', vy: '-1'}, limits: {vx: [-2, 2], vy: [-2, 2]}}
  - {id: b, model: single_integrator, initial: [-1, -1], leader: r,
     nominal: {vx: '0', vy: '1'}, limits: {vx: [-2, 2], vy: [-2, 2]}}
constraints:
  - {type: distance_band, name: band_a, between: [r, a], lower: 0.5, upper: 3}
  - {type: distance_band, name: band_b, between: [r, b], lower: 0.5, upper: 3}
  - {type: separation, name: sep, between: all, distance: 0.5}
"""
DURATION = 4.0         # the followers cross the other tree from about 1.5 s on


@pytest.mark.parametrize('mode', [('--composed',), ()], ids=['composed', 'processes'])
def test_lockstep_tree_with_pairs_off_its_edges_equals_coord_sim(tmp_path, mode):
    domain = private_domain(60 + len(mode))
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(TREES, domain, '--lockstep', *mode, '--duration',
                                       DURATION, '--record', bag), timeout=400)
    assert wait_no_processes(domain) == []
    assert code == 0, out
    scenario = load_scenario(TREES)
    rec = simulate(scenario, duration=DURATION)
    n = int(round(DURATION / scenario.dt))
    assert_bag_equals_sim(bag, scenario, rec, steps=n, velocities=True)
    # and the run pressed the pairs off the edges: some follower pair of the two trees came
    # within 0.45 m, none closer than 0.4 m
    task = scenario.task
    xy = {v: rec.states[:, task.state_slices[v]][:, :2] for v in task.ids}
    cross = [np.hypot(*(xy[a] - xy[b]).T).min() for a in ('a1', 'b1') for b in ('a2', 'b2')]
    assert min(cross) < 0.45 and min(cross) >= 0.4 - 1e-6, cross
    assert 'sep' in out and 'over 6 pairs' in out, out


@pytest.mark.parametrize('mode', [('--lockstep', '--composed'), ()],
                         ids=['lockstep', 'free-running'])
def test_a_deadlock_in_a_tree_is_reported_and_fails_the_run(tmp_path, mode):
    """Each follower's node finds itself held against its rows (the core's detection on its
    own rows) and says so on /diagnostics; the run's summary names the deadlock, the vehicles
    and the row, and exits 1, as coord sim does."""
    path = tmp_path / 'held.yaml'
    path.write_text(HELD)
    domain = private_domain(63 + len(mode))
    code, out = finished(start_bringup(path, domain, *mode), timeout=300)
    assert wait_no_processes(domain) == []
    assert code == 1, out
    assert 'deadlock unresolved at the end: a b held since' in out and 'sep_a_b' in out, out
    rec = simulate(load_scenario(path))
    assert rec.summary(load_scenario(path).task.constraints,
                       load_scenario(path))['deadlocks'], 'coord sim finds it too'


def test_a_listen_radius_keeps_the_tree_exact_in_lockstep(tmp_path):
    """``--listen-radius 1.8`` (the rows off the edges reach 1.79 m): each follower needs a
    partner only while it can be that close, so it computes without waiting for far ones,
    and lock-step (composed) still equals ``coord sim`` to 1e-9."""
    from coord_ros.core.leader_follower import partner_floors
    scenario = load_scenario(TREES)
    assert max(partner_floors(scenario.task, scenario.options).values()) < 1.8
    domain = private_domain(66)
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(TREES, domain, '--lockstep', '--composed',
                                       '--listen-radius', 1.8, '--duration', DURATION,
                                       '--record', bag), timeout=400)
    assert wait_no_processes(domain) == []
    assert code == 0, out
    rec = simulate(scenario, duration=DURATION)
    assert_bag_equals_sim(bag, scenario, rec, steps=int(round(DURATION / scenario.dt)))


class _FollowerA1:
    """Follower a1 of ``two_trees_crossing`` in this process (``leader_timeout`` 0.2 s,
    diagnostics on every step, ``params`` besides), and a probe that publishes every
    vehicle's state at 50 Hz from :attr:`where` with :attr:`velocity`, recording a1's
    commands (``vx, vy``) and its statuses."""

    def __init__(self, offset, **params):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from coord_ros.nodes.executor import make_executor
        from coord_ros.nodes.follower_node import FollowerNode
        self.JointState = JointState
        task = load_scenario(TREES).task
        self.context = private_context(offset)
        self.follower = FollowerNode(namespace='/a1', context=self.context, parameter_overrides=[
            Parameter('scenario_file', value=str(TREES)),
            Parameter('leader_timeout', value=0.2), Parameter('diagnostics_period', value=0.0),
            *(Parameter(k, value=v) for k, v in params.items())])
        self.probe = rclpy.create_node('probe', context=self.context)
        self.executor = make_executor('lean', self.context)
        self.executor.add_node(self.follower)
        self.executor.add_node(self.probe)
        self.pubs = {v: self.probe.create_publisher(JointState, f'/{v}/state', 10)
                     for v in task.ids}
        self.where = {v.id: list(v.initial) for v in task.vehicles}
        self.velocity = {v: [0.0, 0.0] for v in task.ids}
        self.cmds, self.diags, self.last, self.sent = [], [], 0.0, []
        self.probe.create_subscription(
            JointState, '/a1/cmd_inputs',
            lambda m: self.cmds.append((time.monotonic(), *m.position)), 100)
        self.probe.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: self.diags.extend((time.monotonic(), s) for s in m.status
                                        if s.name == 'coord_ros/a1/follower'), 100)

    def _publish(self, silent):
        now = time.monotonic()
        if now - self.last < 0.02:
            return
        self.last = now
        self.sent.append(now)
        stamp = self.probe.get_clock().now().to_msg()
        for vid, p in self.where.items():
            if vid not in silent:
                msg = self.JointState(name=['x', 'y'], position=p, velocity=self.velocity[vid])
                msg.header.stamp = stamp
                self.pubs[vid].publish(msg)

    def spin(self, seconds, silent=()):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)
            self._publish(silent)

    def close(self):
        self.executor.shutdown()
        self.follower.destroy_node()
        self.probe.destroy_node()
        rclpy.shutdown(context=self.context)


def _status(s):
    return {kv.key: kv.value for kv in s.values}['status']


def test_a_silent_partner_makes_a_follower_stale_and_hold_its_safe_inputs():
    """a1's partners off its tree's edges are b1 (a sibling), a2, b2 (the other tree) and r2
    (the other root, whose motion it needs). Until b2 is first heard a1 waits, naming it;
    when b2 falls silent a1 reports ``partner stale`` naming b2 and commands zero; once b2 is
    heard again it computes again."""
    from diagnostic_msgs.msg import DiagnosticStatus
    rig = _FollowerA1(62)
    try:
        assert set(rig.follower.partners) == {'b1', 'a2', 'b2', 'r2'}
        assert rig.follower.whole == {'r2'}
        rig.velocity.update(r1=[0.5, 0.0], r2=[-0.5, 0.0])
        rig.spin(1.5, silent=('b2',))
        waiting = [s for _, s in rig.diags if _status(s) == 'waiting']
        assert waiting and 'no state from b2 yet' in waiting[-1].message, waiting[-1:]
        rig.spin(1.5)
        silent_from = time.monotonic()
        rig.spin(1.5, silent=('b2',))
        stale = [s for t, s in rig.diags if t > silent_from
                 and s.level == DiagnosticStatus.STALE and _status(s) == 'partner stale']
        assert stale, [(s.level, s.message) for _, s in rig.diags[-5:]]
        assert 'b2' in stale[-1].message and 'safe inputs' in stale[-1].message
        assert rig.cmds and all(abs(vx) < 1e-12 and abs(vy) < 1e-12
                                for _, vx, vy in rig.cmds[-5:])
        heard_at = time.monotonic()
        rig.spin(2.0)
        after = [(t, s) for t, s in rig.diags if t > heard_at + 0.5]
        assert after and after[-1][1].level == DiagnosticStatus.OK, after[-1:]
        # anything but OK once b2 is heard again is a stale link after a real gap: this one
        # process (which sends the leader's state too) stalled on a busy machine and sent
        # nothing for over the 0.2 s timeout, so its partners and its leader went stale
        sent = np.array(rig.sent)
        for t, s in after:
            if s.level != DiagnosticStatus.OK:
                assert _status(s) in ('partner stale', 'leader stale'), (s.level, s.message)
                before = sent[(sent <= t) & (sent > heard_at)]
                assert before.size and np.max(np.diff(np.r_[before, t])) > 0.2, \
                    (s.message, np.diff(before[-5:]))
        moving = [vx for t, vx, _ in rig.cmds if t > heard_at + 0.5]
        assert moving and max(moving) > 0.1            # its nominal: 0.9 m/s east
    finally:
        rig.close()


def test_with_a_listen_radius_a_far_silent_partner_is_not_needed():
    """a1 with ``listen_radius`` 1.8: the other tree's a2, b2 and r2 start 2.3-4.4 m away, so
    a1 needs only its sibling b1, and computes (OK) while the far root r2 (at most 0.71 m/s)
    is silent for a second; a silent partner is needed again once it could have come within
    reach. b2 brought within reach is needed, and when it falls silent a1 holds, naming it."""
    from diagnostic_msgs.msg import DiagnosticStatus
    rig = _FollowerA1(67, listen_radius=1.8)
    try:
        rig.spin(1.0)                           # everyone heard once, far ones included
        rig.spin(1.0, silent=('r2',))           # r2 far and silent: not needed
        recent = [s for t, s in rig.diags if t > time.monotonic() - 0.5]
        assert recent and all(s.level == DiagnosticStatus.OK for s in recent), \
            [(s.level, s.message) for s in recent[-3:]]
        assert rig.follower.need == {'b1': True, 'a2': False, 'b2': False, 'r2': False}
        a1 = rig.where['a1']
        rig.where['b2'] = [a1[0] + 1.0, a1[1]]  # b2 comes within reach
        rig.spin(1.0)
        assert rig.follower.need['b2'] is True
        silent_from = time.monotonic()
        rig.spin(1.0, silent=('b2',))
        stale = [s for t, s in rig.diags if t > silent_from and _status(s) == 'partner stale']
        assert stale and 'b2' in stale[-1].message, \
            [(s.level, s.message) for _, s in rig.diags[-3:]]
    finally:
        rig.close()
