"""Supervision through the graph: whoever starts the node processes (here
the test, as ``ros2 launch`` does: one ``robot_node`` per vehicle; or one process per node, as
by hand with ``ros2 run``), the launch file's ``bringup_manager`` reports a node that was
killed or deactivated during the run at once: a ``problem:`` line, a STALE status on
``/diagnostics`` on its behalf, and exit code 1, as ``coord bringup`` does for its children.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from coord_ros.orchestration.graph import (EXECUTABLES, node_specs,  # noqa: E402
                                           robot_processes, write_params)
from coord_ros.orchestration.processes import start_robot  # noqa: E402
from coord_ros.paths import load  # noqa: E402
from ros_helpers import (private_domain, probe_node, ros_env, SCEN,  # noqa: E402
                         wait_no_processes)

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


class Run:
    """The three-unicycle graph's nodes started by the test, unconfigured, and
    ``bringup_manager`` running it until stopped: as the launch file starts them (one
    ``robot_node`` per vehicle; the manager runs the monitor), or ``by_hand``, one process per
    node (the manager only supervises). ``nodes``: namespace (robots) or full name (by hand)
    -> process."""

    def __init__(self, tmp_path, domain, by_hand=False):
        self.domain, env = domain, ros_env(domain)
        specs = node_specs(load(THREE), str(THREE))
        params = write_params(specs, tmp_path / 'params.yaml')
        self.nodes = {}
        self.log = open(tmp_path / 'nodes.log', 'w')
        if by_hand:
            for spec in specs:
                self.nodes[spec.fqn] = subprocess.Popen(
                    [sys.executable, '-m', 'coord_ros.nodes.start', EXECUTABLES[spec.kind],
                     '--ros-args', '-r', f'__ns:={spec.namespace}', '-r',
                     f'__node:={spec.name}', '--params-file', str(params)], env=env,
                    stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)
        else:
            for robot in robot_processes(specs)[0]:
                self.nodes[robot.namespace] = start_robot(robot, params, env, self.log)
        self.manager = subprocess.Popen(
            [sys.executable, '-m', 'coord_ros.nodes.start', 'bringup_manager', str(THREE),
             '--duration', '0', *(['--supervise-only'] if by_hand else [])], env=env,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        self.lines = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.manager.stdout),
                                       daemon=True)
        self.reader.start()

    def wait_running(self, timeout=120):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.manager.poll() is None:
            if any('graph up and active' in line for line in self.lines):
                return True
            time.sleep(0.1)
        return False

    def end(self, timeout=30):
        """Wait for the manager to end by itself (else stop it); stop every node."""
        try:
            self.manager.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.manager.send_signal(signal.SIGINT)
            self.manager.wait(timeout=30)
        for proc in self.nodes.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.nodes.values():
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        self.reader.join(timeout=10)
        assert wait_no_processes(self.domain) == []
        return self.manager.returncode, ''.join(self.lines)


def test_a_killed_robot_process_is_reported_and_fails_the_run(tmp_path):
    """``kill -9`` of follower2's robot process (its vehicle and follower)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    stale = []
    with probe_node(64) as (probe, executor):
        probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: stale.extend(
            s for s in m.status if s.level == DiagnosticStatus.STALE
            and s.name.startswith('coord_ros/supervisor/')), 50)
        run = Run(tmp_path, private_domain(64))
        try:
            assert run.wait_running(), ''.join(run.lines)
            time.sleep(2.0)
            killed_at = time.monotonic()
            run.nodes['/follower2'].kill()                          # kill -9
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and run.manager.poll() is None:
                executor.spin_once(timeout_sec=0.05)
            took = time.monotonic() - killed_at
            for _ in range(20):
                executor.spin_once(timeout_sec=0.05)
        finally:
            code, out = run.end()
    assert code == 1, out
    assert re.search(r'problem: /follower2/(follower|vehicle) not heard from for', out), out
    assert 'Traceback' not in out, out
    assert took < 3.0 + 5.0, took                   # SILENCE and the diagnostics period
    assert any(s.name in ('coord_ros/supervisor/follower2/follower',
                          'coord_ros/supervisor/follower2/vehicle') for s in stale), stale
    # its steps after it was found gone are not counted as optimal
    (line,) = [ln for ln in out.splitlines() if ln.strip().startswith('follower2:')]
    assert 'gone' in line, line


def test_a_deactivated_follower_is_reported_at_once(tmp_path):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    with probe_node(65) as (probe, executor):
        run = Run(tmp_path, private_domain(65), by_hand=True)
        try:
            assert run.wait_running(), ''.join(run.lines)
            client = probe.create_client(ChangeState, '/follower1/follower/change_state')
            assert client.wait_for_service(timeout_sec=20)
            future = client.call_async(ChangeState.Request(transition=Transition(
                label='deactivate')))
            executor.spin_until_future_complete(future, timeout_sec=20)
            assert future.result().success
            asked = time.monotonic()
            run.manager.wait(timeout=30)
            took = time.monotonic() - asked
        finally:
            code, out = run.end()
    assert code == 1, out
    assert 'problem: /follower1/follower left the active state during the run' in out, out
    assert took < 2.0, took


def test_a_transition_whose_answer_is_lost_counts_by_the_state_the_node_reached():
    """On a loaded machine a lifecycle server can drop its reply ("failed to send response
    (timeout)") after the transition ran: the start-up asks the node's state then, and
    counts it done only if it reached the goal state; a node that really failed still
    fails, and a lost answer to ``set_parameters`` is asked again."""
    from types import SimpleNamespace
    from lifecycle_msgs.srv import ChangeState, GetState
    from rcl_interfaces.srv import SetParameters
    from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
    from coord_ros.nodes.executor import make_executor, Spinner
    from coord_ros.nodes.supervisor import Supervisor
    from ros_helpers import private_context

    class Node(LifecycleNode):
        def __init__(self, name, ok, context):
            super().__init__(name, namespace='/lost', context=context)
            self.ok = ok
            self.declare_parameter('time_origin', 0.0)

        def on_configure(self, state):
            return TransitionCallbackReturn.SUCCESS if self.ok else \
                TransitionCallbackReturn.FAILURE

    context = private_context(37)
    try:
        supervisor = Supervisor(load(THREE), False, None, 1.0, '/lost', context=context)
        good, bad = Node('good', True, context), Node('bad', False, context)
        executor = make_executor(context=context)
        for node in (supervisor, good, bad):
            executor.add_node(node)
        spinner = Spinner(executor)
        specs = [SimpleNamespace(fqn='/lost/good', kind='vehicle'),
                 SimpleNamespace(fqn='/lost/bad', kind='vehicle')]
        deadline = time.monotonic() + 20
        while not supervisor.services_up(specs) and time.monotonic() < deadline:
            time.sleep(0.05)
        dropped = {'change': 0, 'set': 0, 'get': 0}
        call_all = supervisor._call_all

        def lossy(requests, timeout):
            """Every change_state answer lost; the first get_state and set_parameters
            answer of each node lost too."""
            answers = call_all(requests, timeout)
            for spec, client, _ in requests:
                if client.srv_type is ChangeState:
                    dropped['change'] += 1
                    answers[spec.fqn] = None
                elif client.srv_type in (GetState, SetParameters):
                    key = 'get' if client.srv_type is GetState else 'set'
                    if dropped[key] < len(specs):
                        dropped[key] += 1
                        answers[spec.fqn] = None
            return answers
        supervisor._call_all = lossy
        failed = supervisor.transition(specs, 'configure', timeout=5.0)
        assert failed == ['/lost/bad']
        assert dropped == {'change': 2, 'get': 2, 'set': 0}
        assert supervisor.set_parameter(specs, 'time_origin', 12.5, timeout=10.0) == []
        assert dropped['set'] == 2
        assert good.get_parameter('time_origin').value == 12.5
        assert bad.get_parameter('time_origin').value == 12.5
        spinner.stop()
        for node in (supervisor, good, bad):
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_robot_processes_end_with_a_killed_coord_bringup():
    """``coord bringup`` killed with SIGKILL (nothing of it runs to stop anything): its robot
    processes, each in a session of its own, are sent SIGTERM as it ends
    (``COORD_ROS_STOP_WITH_PARENT``) and stop instead of driving on with nobody to stop
    them."""
    from processes import descendants, until_gone
    from ros_helpers import read_until, start_bringup
    domain = private_domain(67)
    proc = start_bringup(THREE, domain, '--duration', '0')
    try:
        out = read_until(proc, 'graph up and active')
        robots = sorted(descendants(proc.pid) - {proc.pid})
        assert len(robots) == 3, out
        proc.kill()
        proc.wait(timeout=10)
        left = until_gone(robots, 10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        stray = wait_no_processes(domain)   # (before its output: they hold its stdout open)
        proc.communicate()
    assert 'graph up and active' in out, out
    assert left == [] and stray == [], (left, stray)
