"""A robot stops when its controller stops: every node that commands a vehicle sends it the
safe inputs (``clip(0, lb, ub)``: zero for the three-unicycle case) before its publisher goes,
on deactivate, cleanup and shutdown, and when its process gets SIGINT or SIGTERM; the process
then ends within 2 s.

The robots are stand-ins written here (:class:`test_ros_robots.StandInRobot`: Odometry out, a
plain Twist in, as a real base takes it); each records what it received and when."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from processes import group_left  # noqa: E402
from ros_helpers import (in_process_rig, private_context, private_domain, ros_env,  # noqa
                         SCEN, within)
from test_ros_robots import Recording, StandInRobot  # noqa: E402, I100, I201

SCENARIO = str(SCEN / 'three_unicycles_leader_follower.yaml')


def _world(node):
    leader = StandInRobot(node, 'leader', [0.0, 0.0, 0.0],
                          drive=lambda t: (2 * np.sin(t), 2 * np.cos(2 * t)))
    return leader, Recording(node, 'follower1', [-1.5, 0.5, -0.32175])


def _spin_until(executor, until, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        if until():
            return True
    return False


@pytest.fixture()
def rig():
    yield from in_process_rig(71)


@pytest.mark.parametrize('transition', ['deactivate', 'cleanup', 'shutdown'])
def test_a_transition_out_of_active_sends_the_stop_command(rig, transition):
    from rclpy.parameter import Parameter
    from coord_ros.nodes.follower_node import FollowerNode
    context, add, executor = rig
    world = add(rclpy.create_node('robots', context=context))
    _, robot = _world(world)
    follower = add(FollowerNode(namespace='/follower1', context=context, parameter_overrides=[
        Parameter('scenario_file', value=SCENARIO), Parameter('state_source', value='odometry'),
        Parameter('cmd_vel_stamped', value=False)]))
    assert _spin_until(executor, robot.moving, 30), 'the follower never drove the robot'
    t = time.monotonic()
    if transition == 'shutdown':
        follower.trigger_shutdown()           # from active, straight to finalized
    else:
        follower.trigger_deactivate()
        if transition == 'cleanup':
            robot.received.clear()
            t = time.monotonic()
            follower.trigger_cleanup()
    # a command published before the transition may still be on its way: wait for the stop,
    # then a while longer, in which nothing but the stop may come
    stopped = _spin_until(executor, lambda: any(np.all(u == 0.0) for u in robot.after(t)), 5)
    after = robot.after(t)
    assert after, f'no command reached the robot after {transition}'
    assert stopped, f'no stop command after {transition}: {after[-3:]}'
    _spin_until(executor, lambda: False, 0.3)
    after = robot.after(t)
    assert np.all(after[-1] == 0.0), after[-1]
    assert np.all(robot.u == 0.0)


def _wait(until, seconds, proc):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and proc.poll() is None:
        if until():
            return True
        time.sleep(0.02)
    return False


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('executable', ['follower_node', 'robot_node'])
def test_a_signal_to_the_controller_process_stops_the_robot(sig, executable):
    """``kill -INT PID`` / ``kill -TERM PID`` to the process of a follower driving a robot:
    the robot's last command is zero, it arrived after the signal, and the process is gone
    within 2 s of it."""
    offset = 72 + (sig == signal.SIGTERM) + 2 * (executable == 'robot_node')
    context = private_context(offset)
    node = rclpy.create_node('robots', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    _, robot = _world(node)
    kinds = ['follower'] if executable == 'robot_node' else []
    proc = subprocess.Popen(
        [sys.executable, '-m', 'coord_ros.nodes.start', executable, *kinds, '--ros-args',
         '-r', '__ns:=/follower1', '-p', f'scenario_file:={SCENARIO}',
         '-p', 'state_source:=odometry', '-p', 'cmd_vel_stamped:=false'],
        env=ros_env(private_domain(offset)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and not robot.moving():
            executor.spin_once(timeout_sec=0.01)
        assert robot.moving(), proc.poll()
        _spin_until(executor, lambda: False, 0.5)        # well under way
        # the stand-ins stop publishing odometry (their commands still come in): publishing
        # to the process that has just ended stalled this executor for whole seconds at a
        # time (1.0 or 3.0 s, the middleware's, not the process's: it had ended its
        # clean-up 0.21 s after the signal), which the time measured here must not include
        for timer in list(node.timers):
            timer.cancel()
        t = time.monotonic()
        proc.send_signal(sig)
        while proc.poll() is None and time.monotonic() - t < 10:
            executor.spin_once(timeout_sec=0.01)
        took = time.monotonic() - t
        _spin_until(executor, lambda: False, 0.3)        # anything still in flight
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert not group_left(proc.pid)
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert 'Traceback' not in out + err, err
    assert took <= 2.0, f'ended {took:.2f} s after the signal'
    after = robot.after(t)
    assert after, 'no command reached the robot after the signal'
    assert np.all(after[-1] == 0.0), after[-1]
    assert np.all(robot.u == 0.0)


def test_a_vehicle_whose_controller_is_starved_stops_within_a_few_periods():
    """A follower's process paused (SIGSTOP: what a starved or hung controller looks like to
    its vehicle): the vehicle, at its default ``cmd_timeout`` of a few periods, applies its
    safe input instead of the last command, and drives again once the follower resumes."""
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.vehicle_node import CMD_TIMEOUT_PERIODS
    offset, rate = 76, 100.0
    timeout = CMD_TIMEOUT_PERIODS / rate
    context = private_context(offset)
    node = rclpy.create_node('world', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    StandInRobot(node, 'leader', [0.0, 0.0, 0.0],
                 drive=lambda t: (2 * np.sin(t), 2 * np.cos(2 * t)))
    states = []
    node.create_subscription(JointState, '/follower1/state', lambda m: states.append(
        (time.monotonic(), np.abs(np.asarray(m.velocity)).max())), 50)
    env = ros_env(private_domain(offset))
    common = ['-r', '__ns:=/follower1', '-p', f'rate_hz:={rate}']
    procs = [subprocess.Popen([sys.executable, '-m', 'coord_ros.nodes.start', exe, '--ros-args',
                               *common, *params], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True, start_new_session=True)
             for exe, params in (
                 ('vehicle_node', ['-p', 'initial_state:=[-1.5, 0.5, -0.32175]']),
                 ('follower_node', ['-p', f'scenario_file:={SCENARIO}',
                                    '-p', 'state_source:=odometry']))]
    vehicle, follower = procs
    try:
        assert _spin_until(executor, lambda: states and states[-1][1] > 1e-3, 120), \
            [p.poll() for p in procs]
        _spin_until(executor, lambda: False, 1.0)
        t = time.monotonic()
        follower.send_signal(signal.SIGSTOP)
        # a second at least, and until 20 states have come after the timeout (the test
        # process itself may be descheduled beside busy ones)
        _spin_until(executor, lambda: False, 1.0)
        _spin_until(executor, lambda: sum(when > t + timeout + 0.1 for when, _ in states) >= 20,
                    10.0)
        arrivals = np.round([when - t for when, _ in states if when > t], 3)
        moving = [when - t for when, v in states if when > t and v > 0.0]
        still = [v for when, v in states if when > t + timeout + 0.1]
        follower.send_signal(signal.SIGCONT)
        resumed = time.monotonic()
        _spin_until(executor, lambda: False, 1.0)
        again = [v for when, v in states if when > resumed]
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGCONT)
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    # the last moving state: within the timeout and a period or so of the pause (beside two
    # busy processes: see the measured spread in BENCHMARKS.md)
    assert within('vehicle moving after its controller paused [s]', max(moving, default=0.0),
                  high=timeout + 0.1)
    assert still and max(still) == 0.0, f'states after the pause at {arrivals} s'
    assert again and max(again) > 1e-3, 'the vehicle did not drive again'


@pytest.mark.parametrize('kind', ['coordinator', 'distributed'])
def test_every_commanding_node_sends_the_stop_command_on_shutdown(rig, kind):
    """The coordinator (every member) and a vehicle's own distributed controller share the
    stop command: shut down, each vehicle they command receives its safe inputs, in its own
    command type (TwistStamped for a unicycle, JointState for a single integrator)."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    context, add, executor = rig
    if kind == 'coordinator':
        from coord_ros.nodes.coordinator_node import CoordinatorNode
        node = add(CoordinatorNode(namespace='/coord', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(SCEN / 'two_unicycles.yaml'))]))
        topics = {'/uni1/cmd_vel': TwistStamped, '/uni2/cmd_vel': TwistStamped}
    else:
        from coord_ros.nodes.distributed_node import DistributedNode
        node = add(DistributedNode(namespace='/s01', context=context, parameter_overrides=[
            Parameter('scenario_file', value=str(SCEN / 'swap_sixteen_mixed.yaml'))]))
        topics = {'/s01/cmd_inputs': JointState}
    probe = add(rclpy.create_node('probe', context=context))
    got = {t: [] for t in topics}
    for topic, kind_of in topics.items():
        probe.create_subscription(kind_of, topic, lambda m, t=topic: got[t].append(m), 50)
    assert _spin_until(executor, lambda: all(probe.count_publishers(t) for t in topics), 10)
    _spin_until(executor, lambda: False, 0.5)              # matched both ways
    node.trigger_shutdown()
    assert _spin_until(executor, lambda: all(got.values()), 5), got
    for topic, msgs in got.items():
        last = msgs[-1]
        values = ([last.twist.linear.x, last.twist.angular.z] if topic.endswith('cmd_vel')
                  else list(last.position))
        assert values and all(v == 0.0 for v in values), (topic, last)
