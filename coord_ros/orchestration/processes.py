"""The node processes of a run: their environment, checking on and stopping the ones ``coord
bringup`` started (composed into this process instead: :func:`coord_ros.nodes.kinds.compose`)."""
import os
import signal
import time


def ros_environment(domain_id, localhost):
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    if localhost:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def check_children(children, result):
    for spec, proc in children:
        code = proc.poll()
        if code is not None and not any(spec.fqn in p for p in result.problems):
            result.problems.append(f'{spec.fqn} exited with code {code}')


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
    for spec, p in alive:
        result.problems.append(f'{spec.fqn} could not be stopped')
