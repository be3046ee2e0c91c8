"""The node processes of a run: their environment, starting, checking on and stopping the ones
``coord bringup`` started (one per robot: :func:`coord_ros.orchestration.graph.robot_processes`;
composed into this process instead: :func:`coord_ros.nodes.kinds.compose`)."""
import os
import signal
import subprocess
import sys
import time

from coord_ros.nodes.kinds import EXECUTORS
from coord_ros.stopping import PARENT_ENV


#: the ``--discovery`` choices (README: One computer per robot)
DISCOVERY_HELP = ('how nodes find each other: localhost (this computer only, the default), '
                  'subnet (multicast on the local network: robots on other computers), '
                  'peers:HOST[,HOST...] (this computer and those unicast addresses, where '
                  "multicast does not pass), or server:HOST:PORT[,...] (Fast DDS's discovery "
                  'server, for large fleets: fastdds discovery -i 0 -p PORT on one host)')


def discovery_environment(discovery):
    """``{name: value or None}``: the environment a ``--discovery`` choice sets (None:
    removed): ``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_STATIC_PEERS`` and Fast DDS's
    ``ROS_DISCOVERY_SERVER``. Raises :class:`CoordError` for a malformed one."""
    from coord_ros.core.errors import CoordError
    text = str(discovery or 'localhost').strip()
    kind, _, rest = text.partition(':')
    kind = kind.lower()
    none = {'ROS_LOCALHOST_ONLY': None, 'ROS_STATIC_PEERS': None, 'ROS_DISCOVERY_SERVER': None,
            'ROS_SUPER_CLIENT': None}
    if kind in ('localhost', 'subnet') and not rest:
        return {**none, 'ROS_AUTOMATIC_DISCOVERY_RANGE': kind.upper()}
    hosts = [h.strip() for h in rest.replace(';', ',').split(',') if h.strip()]
    if kind == 'peers' and hosts:
        return {**none, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'ROS_STATIC_PEERS': ';'.join(hosts)}
    if kind == 'server' and hosts:
        for h in hosts:
            host, _, port = h.rpartition(':')
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise CoordError(f'--discovery {text}: each server as HOST:PORT, got {h!r}')
        return {**none, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                'ROS_DISCOVERY_SERVER': ';'.join(hosts)}
    raise CoordError(f'--discovery {text}: one of localhost, subnet, peers:HOST[,HOST...] or '
                     'server:HOST:PORT[,...]')


def ros_environment(domain_id, discovery='localhost'):
    """This process's environment for a run's nodes: ``ROS_DOMAIN_ID`` (None: as it is) and
    the discovery of :func:`discovery_environment`."""
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    for name, value in discovery_environment(discovery).items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value
    return env


def start_robot(process, params_file, env, output=None, executor=EXECUTORS[0]):
    """Start ``process`` (a :class:`~coord_ros.orchestration.graph.ProcessSpec`) as
    ``robot_node`` with ``params_file``, in a session of its own (a terminal's Ctrl-C reaches
    it through us), sent SIGTERM when this process ends however it ends (even killed:
    :data:`~coord_ros.stopping.PARENT_ENV`); ``output``: a file for its stdout and stderr
    (default: ours)."""
    cmd = [sys.executable, '-m', 'coord_ros.nodes.start', 'robot_node',
           *process.arguments(executor),
           '--params-file', str(params_file)]
    env = {**env, PARENT_ENV: str(os.getpid())}        # ends when we end, however we end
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
