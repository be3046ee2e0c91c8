"""The node processes of a run: their environment, starting, checking on and stopping the ones
``coord bringup`` started (one per robot: :func:`coord_ros.orchestration.graph.robot_processes`;
composed into this process instead: :func:`coord_ros.nodes.kinds.compose`)."""
import os
import signal
import subprocess
import sys
import time

from coord_ros.nodes.kinds import EXECUTORS


def ros_environment(domain_id, localhost):
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    if localhost:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def start_robot(process, params_file, env, output=None, executor=EXECUTORS[0]):
    """Start ``process`` (a :class:`~coord_ros.orchestration.graph.ProcessSpec`) as
    ``robot_node`` with ``params_file``, in a session of its own (a terminal's Ctrl-C reaches
    it through us); ``output``: a file for its stdout and stderr (default: ours)."""
    cmd = [sys.executable, '-m', 'coord_ros.nodes.start', 'robot_node',
           *process.arguments(executor),
           '--params-file', str(params_file)]
    return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, start_new_session=True,
                            stdout=output, stderr=None if output is None else subprocess.STDOUT)


def check_children(children, result):
    for process, proc in children:
        code = proc.poll()
        if code is not None and not any(process.label in p for p in result.problems):
            result.problems.append(f'{process.label} exited with code {code}')


def stop_children(children, result):
    alive = [(s, p) for s, p in children if p.poll() is None]
    for sig, wait in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        for _, p in alive:
            try:
                p.send_signal(sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(p.poll() is None for _, p in alive):
            time.sleep(0.02)
        alive = [(s, p) for s, p in alive if p.poll() is None]
        if not alive:
            break
    for process, p in alive:
        result.problems.append(f'{process.label} could not be stopped')
