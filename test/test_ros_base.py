"""A real robot's base in the place of the simulated vehicle (``base_adapter``): odometry in,
placed in the map and published as ``state``; the controller's commands out to the base at a
steady rate; the base stopped when commands stop, when odometry stops and when the node
stops; lock-step and models odometry cannot carry refused with the reason. The bases are
stand-ins written here (:class:`test_ros_robots.StandInRobot`: a unicycle integrator with
Odometry out in its own frame, a plain Twist in), no coord_ros vehicle node."""
import json
import math
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')
import rclpy.lifecycle  # noqa: E402, I202

from ros_helpers import (finished, in_process_rig, private_domain, ros_env, SCEN,  # noqa: E402
                         spin, stop, wait_no_processes, within)
from test_ros_robots import Recording, StandInRobot  # noqa: E402, I100, I201

TWO = SCEN / 'two_unicycles.yaml'
SUCCESS = rclpy.lifecycle.TransitionCallbackReturn.SUCCESS
FAILURE = rclpy.lifecycle.TransitionCallbackReturn.FAILURE


@pytest.fixture()
def rig():
    yield from in_process_rig(25)


def _adapter(context, **params):
    from rclpy.parameter import Parameter
    from coord_ros.nodes.base_adapter import BaseAdapterNode
    values = {'vehicle_id': 'uni2', 'model': 'unicycle', 'initial_state': [0.6, -1.4, 0.2],
              'cmd_vel_stamped': False, 'rate_hz': 50.0, 'autostart': False, **params}
    return BaseAdapterNode(namespace='/uni2', context=context, cli_args=[
        '--ros-args', '-r', 'base/odom:=/tb/odom', '-r', 'base/cmd_vel:=/tb/cmd_vel'],
        parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])


def test_a_base_is_driven_from_its_odometry_and_stopped_when_anything_stops(rig):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState
    from coord_ros.nodes.base import STATE_QOS
    context, add, executor = rig
    world = add(rclpy.create_node('world', context=context))
    base = Recording(world, 'tb', [0.0, 0.0, 0.0])       # its odometry frame: from here

    def got():                                 # the base's commands as they came: (t, v, w)
        return [(t, float(u[0]), float(u[1])) for t, u in base.received]
    states, errors = [], []
    world.create_subscription(JointState, '/uni2/state',
                              lambda m: states.append((time.monotonic(), list(m.position))),
                              STATE_QOS)
    world.create_subscription(DiagnosticArray, '/diagnostics', lambda m: errors.extend(
        s.message for s in m.status if s.level == s.ERROR and 'uni2' in s.name), 100)
    cmd = world.create_publisher(TwistStamped, '/uni2/cmd_vel', STATE_QOS)
    node = add(_adapter(context))
    assert node.get_name() == 'vehicle'          # the robot's vehicle, to whoever runs it
    assert node.trigger_configure() == SUCCESS, node.configure_error
    assert node.trigger_activate() == SUCCESS
    assert spin(executor, 5.0, lambda: len(states) >= 5)
    # the first odometry is the initial state: the frame placed there
    assert np.allclose(states[0][1], [0.6, -1.4, 0.2], atol=1e-9), states[0]

    def command(v, w, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = TwistStamped()
            msg.twist.linear.x, msg.twist.angular.z = v, w
            cmd.publish(msg)
            spin(executor, 0.02)
    command(0.5, 0.0, 1.0)
    last_cmd = time.monotonic()
    assert any(abs(v - 0.5) < 1e-12 and w == 0.0 for _, v, w in got()), got()[-5:]
    start, end = np.array(states[0][1]), np.array(states[-1][1])
    moved = end[:2] - start[:2]
    # the base drove along its own x, which is the map's heading 0.2
    assert within('moved [m]', float(np.hypot(*moved)), low=0.3)
    assert within('direction in the map [rad]', abs(math.atan2(moved[1], moved[0]) - 0.2),
                  high=1e-6)
    # commands stop: the base gets the safe input (stop) within cmd_timeout (0.1 s: 5
    # periods of 50 Hz) and a period or two; beside two busy processes 0.104-0.118 s (4 runs)
    spin(executor, 1.0)
    stopped = next(t for t, v, w in got() if t > last_cmd and v == 0.0 and w == 0.0)
    assert within('stopped after the last command [s]', stopped - last_cmd, high=0.5)
    assert all(v == 0.0 for t, v, w in got() if t > stopped)
    # odometry stops: the base stands still (commands or not), no state goes out, ERROR
    quiet = base.pub.publish
    base.pub.publish = lambda msg: None
    command(0.5, 0.0, 1.2)
    blind = time.monotonic()
    n_states = len(states)
    command(0.5, 0.0, 0.5)
    assert any('no odometry on /tb/odom' in e for e in errors), errors
    assert len(states) == n_states, 'a state went out without odometry'
    assert all(v == 0.0 for t, v, w in got() if t > blind - 0.5), got()[-5:]
    # odometry again: commanded again
    base.pub.publish = quiet
    command(0.5, 0.0, 0.5)
    assert len(states) > n_states and got()[-1][1] == 0.5, got()[-3:]
    # deactivated while commanded: the base is stopped at once
    assert node.trigger_deactivate() == SUCCESS
    spin(executor, 0.3)
    assert got()[-1][1:] == (0.0, 0.0), got()[-3:]


def test_a_base_refuses_lockstep_and_a_model_odometry_cannot_carry(rig):
    context, add, executor = rig
    node = add(_adapter(context, lockstep=True))
    assert node.trigger_configure() == FAILURE
    assert 'real base' in node.configure_error and 'free-running' in node.configure_error
    car = add(_adapter(context, vehicle_id='car1', model='car', initial_state=[0.0] * 4))
    assert car.trigger_configure() == FAILURE
    assert 'Odometry carries a planar pose' in car.configure_error, car.configure_error


def _coord(domain, *args):
    return subprocess.Popen([sys.executable, '-m', 'coord_ros', *[str(a) for a in args],
                             '--domain-id', str(domain)], env=ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def test_coord_run_drives_real_bases_started_with_coord_robot(tmp_path):
    """Two stand-in bases, each with its odometry frame where it stands, and ``coord robot
    ID SCENARIO --base`` on each: the operator's free-running run keeps the distance and the
    heading band and exits 0; a lock-step run is refused in one line."""
    from coord_ros.core.scenario import load_scenario
    from coord_ros.nodes.executor import LeanExecutor
    domain = private_domain(26)
    scenario = load_scenario(TWO)
    robots = {v.id: _coord(domain, 'robot', v.id, TWO, '--base', '--base-twist',
                           '--base-odom', f'/tb_{v.id}/odom',
                           '--base-cmd-vel', f'/tb_{v.id}/cmd_vel')
              for v in scenario.task.vehicles}
    import os
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.context.Context()
    rclpy.init(context=context)
    world = rclpy.create_node('bases', context=context)
    bases = {v.id: StandInRobot(world, f'tb_{v.id}', [0.0, 0.0, 0.0])
             for v in scenario.task.vehicles}
    executor = LeanExecutor(context=context)
    executor.add_node(world)
    done = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.01)
                                               for _ in iter(done.is_set, True)])
    spinner.start()
    try:
        code, out = finished(_coord(domain, 'run', TWO, '--lockstep', '--startup-timeout', 30),
                             timeout=120)
        assert code == 1 and 'lock-step is for simulated vehicles' in out, out
        code, out = finished(_coord(domain, 'run', TWO, '--duration', 3.0, '--record',
                                    tmp_path / 'run'), timeout=120)
        assert code == 0, out
        summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
        assert summary['exit_code'] == 0 and not summary['problems'], summary
        assert all(len(b.trace) > 100 for b in bases.values())
        from coord_ros.bag import read_states
        runs = read_states(tmp_path / 'run', scenario.task)
        first = {v: msgs[0][1] for v, msgs in runs.items()}
        for v in scenario.task.vehicles:       # each base's frame placed at its start
            assert np.allclose(first[v.id], v.initial, atol=0.05), (v.id, first[v.id])
        # the bases were driven as the task drives them: each as far from its start as in
        # coord sim's 3 s (0.84 and 1.88 m), within a free-running run's lag: beside two busy
        # processes 0.79-0.84 and 0.97-1.00 of it (4 runs)
        from coord_ros.core.simulation import simulate
        rec = simulate(scenario, duration=3.0)
        for v, msgs in runs.items():
            sim = rec.states[:, scenario.task.state_slices[v]][:, :2]
            moved = float(np.hypot(*(msgs[-1][1][:2] - msgs[0][1][:2])))
            assert within(f'{v} moved [m], of {np.hypot(*(sim[-1] - sim[0])):.2f} in coord sim',
                          moved / float(np.hypot(*(sim[-1] - sim[0]))), low=0.6, high=1.4)
    finally:
        done.set()
        spinner.join()
        ends = {v: stop(p, signal.SIGINT, 20) for v, p in robots.items()}
        executor.shutdown()
        world.destroy_node()
        rclpy.shutdown(context=context)
    assert all(c == 130 and 'Traceback' not in o for c, o in ends.values()), ends
    assert wait_no_processes(domain) == []
