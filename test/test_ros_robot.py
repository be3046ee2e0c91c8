"""One computer per robot, on one host: each robot's nodes started on their own (``coord
robot ID SCENARIO``, without a mode), and the operator's side (``coord run``), which waits
for them, sets the run's mode on them, runs, records and judges, and leaves them unconfigured
for the next run; ``coord bringup`` is the two in one command."""
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.orchestration.graph import node_specs, robot_spec  # noqa: E402
from ros_helpers import (assert_bag_equals_sim, finished, private_domain,  # noqa: E402
                         read_until, ros_env, SCEN, stop, wait_no_processes)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'
DOORWAY = SCEN / 'doorway_two.yaml'


def _coord(domain, *args):
    return subprocess.Popen([sys.executable, '-m', 'coord_ros', *[str(a) for a in args],
                             '--domain-id', str(domain)], env=ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def _robots(domain, scenario, *args):
    return {v: _coord(domain, 'robot', v, scenario, *args)
            for v in load_scenario(scenario).task.ids}


def _stop_all(robots):
    return {v: stop(p, signal.SIGINT, 20) for v, p in robots.items()}


def test_a_robot_spec_is_one_robots_nodes_without_a_mode():
    scenario = load_scenario(THREE)
    spec = robot_spec(scenario, str(THREE), 'follower1', namespace='fleet')
    assert [n.fqn for n in spec.nodes] == ['/fleet/follower1/vehicle',
                                           '/fleet/follower1/follower']
    assert all(n.parameters['lockstep'] is False and 'use_sim_time' not in n.parameters
               and n.parameters['autostart'] is False for n in spec.nodes)
    # a namespaced robot hears its run's clock, whichever mode the run takes
    assert all(n.remaps == (('/clock', '/fleet/clock'),) for n in spec.nodes)
    # the same parameters as the run's own specification has for it, but for the mode
    run = {s.fqn: s for s in node_specs(scenario, str(THREE), True, namespace='fleet')}
    for n in spec.nodes:
        mine = dict(run[n.fqn].parameters, lockstep=False)
        mine.pop('use_sim_time')
        assert n.parameters == mine


def test_robots_started_on_their_own_take_the_operators_mode_run_after_run(tmp_path):
    """Three robots started without a mode: a lock-step run equal to ``coord sim`` to 1e-9,
    then a free-running run on the same robot processes that keeps every constraint, then
    Ctrl-C ends each robot (130) with nothing left behind."""
    domain = private_domain(87)
    robots = _robots(domain, THREE)
    try:
        bag = tmp_path / 'lockstep'
        code, out = finished(_coord(domain, 'run', THREE, '--lockstep', '--duration', 1.5,
                                    '--record', bag), timeout=120)
        assert code == 0, out
        assert 'robots started elsewhere' in out and 'lock-step' in out, out
        scenario = load_scenario(THREE)
        assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.5), steps=150)
        assert all(p.poll() is None for p in robots.values()), 'a robot ended with the run'
        code, out = finished(_coord(domain, 'run', THREE, '--duration', 2.0,
                                    '--record', tmp_path / 'free'), timeout=120)
        assert code == 0 and 'free-running' in out, out
        summary = json.loads((tmp_path / 'free' / 'summary.json').read_text())
        assert summary['exit_code'] == 0 and not summary['problems'], summary
        # the second run started again from the scenario's initial states
        from coord_ros.bag import read_states
        first = {v: msgs[0][1] for v, msgs in read_states(tmp_path / 'free',
                                                          scenario.task).items()}
        for v in scenario.task.vehicles:
            assert np.allclose(first[v.id], v.initial, atol=1e-9), v.id
        assert all(p.poll() is None for p in robots.values()), 'a robot ended with the run'
        # a third, stopped by SIGINT to the operator alone: 130, its bag and summary written,
        # the robots stopped and left for the next
        proc = _coord(domain, 'run', THREE, '--duration', 60.0, '--record', tmp_path / 'cut')
        before = read_until(proc, 'graph up and active')
        time.sleep(1.0)
        code, out = stop(proc, signal.SIGINT, 60)
        out = before + out
        assert code == 130 and 'Traceback' not in out, out
        summary = json.loads((tmp_path / 'cut' / 'summary.json').read_text())
        assert summary['steps'] > 50, summary['steps']
        assert all(p.poll() is None for p in robots.values()), 'a robot ended with the run'
    finally:
        ends = _stop_all(robots)
    assert all(code == 130 for code, _ in ends.values()), ends
    assert all('Traceback' not in out for _, out in ends.values()), ends
    assert wait_no_processes(domain) == []


def test_a_distributed_run_on_robots_started_on_their_own_equals_coord_sim(tmp_path):
    domain = private_domain(88)
    robots = _robots(domain, DOORWAY, '--distributed')
    try:
        bag = tmp_path / 'bag'
        code, out = finished(_coord(domain, 'run', DOORWAY, '--distributed', '--lockstep',
                                    '--duration', 2.0, '--record', bag), timeout=120)
    finally:
        ends = _stop_all(robots)
    assert 'lock-step' in out, out
    assert code == 1 and 'goals: 0 of 2 reached' in out, out       # 2 s of a 30 s run
    import dataclasses
    scenario = load_scenario(DOORWAY)
    scenario = dataclasses.replace(scenario, options=dataclasses.replace(scenario.options,
                                                                         distributed=True))
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=2.0), steps=40)
    assert all(code == 130 for code, _ in ends.values()), ends
    assert wait_no_processes(domain) == []


def test_the_operator_says_which_robots_are_missing_and_fails(tmp_path):
    domain = private_domain(89)
    robots = {v: _coord(domain, 'robot', v, THREE) for v in ('leader', 'follower1')}
    try:
        code, out = finished(_coord(domain, 'run', THREE, '--lockstep', '--startup-timeout',
                                    7), timeout=120)
    finally:
        ends = _stop_all(robots)
    assert code == 1, out
    assert 'waiting for 2 of 6 nodes to come on the graph: /follower2/vehicle, ' \
        '/follower2/follower' in out, out
    problems = [line for line in out.splitlines() if 'problem:' in line]
    assert len(problems) == 1 and '/follower2/vehicle' in problems[0], out
    assert 'coord robot ID SCENARIO' in problems[0], out
    assert 'did not answer' not in out, out      # a robot never seen is not asked to stop
    # the robots that were there were left unconfigured and still run
    assert all(code == 130 for code, _ in ends.values()), ends
    assert wait_no_processes(domain) == []
