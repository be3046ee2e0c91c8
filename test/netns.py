"""Hosts on one machine for tests that cross a network: Linux network namespaces, each with
its own address on one subnet, joined by veth pairs to a bridge that lives in a namespace of
its own (no address, no uplink). Nothing is made or changed in the root namespace: the
hosts' subnet discovery and multicast route exist only inside them.

    with Hosts(4) as hosts:
        proc = hosts[0].popen([...], env)      # runs inside host 0 (10.77.x.1)
        hosts[2].link(False)                   # host 2's cable pulled

:func:`unavailable` says why a test cannot make them (not root, no ``ip``, no permission),
for ``pytest.skip``. Processes started on a host get the environment of :meth:`Host.env`:
UDP only (Fast DDS would otherwise pass messages between namespaces through the shared
memory they still share, as if the hosts were one), the subnet discovery range."""
import os
import shutil
import signal
import subprocess
import sys
import time

#: the subnet's first three octets (10.77.<k>.0/24: k from the pid, so parallel runs differ)
PREFIX = '10.77'


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check,
                          timeout=30)


def unavailable():
    """Why network namespaces cannot be made here (a reason for ``pytest.skip``), or None."""
    if shutil.which('ip') is None:
        return 'no ip command (iproute2)'
    if os.geteuid() != 0:
        return 'network namespaces need root (ip netns add)'
    name = f'coordprobe{os.getpid()}'
    probe = _ip('netns', 'add', name, check=False)
    if probe.returncode != 0:
        return f'ip netns add failed: {probe.stderr.strip()}'
    try:
        veth = _ip('link', 'add', 'p0', 'netns', name, 'type', 'veth', 'peer', 'name', 'p1',
                   'netns', name, check=False)
        if veth.returncode != 0:
            return f'no veth pairs: {veth.stderr.strip()}'
        bridge = _ip('-n', name, 'link', 'add', 'b0', 'type', 'bridge', check=False)
        if bridge.returncode != 0:
            return f'no bridges: {bridge.stderr.strip()}'
        inside = _ip('netns', 'exec', name, sys.executable, '-c', 'pass', check=False)
        if inside.returncode != 0:
            return f'ip netns exec failed: {inside.stderr.strip()}'
    finally:
        _ip('netns', 'del', name, check=False)
    return None


class Host:
    """One namespace: ``name``, ``address``, its end of the veth pair ``dev``."""

    def __init__(self, name, address, dev):
        self.name, self.address, self.dev = name, address, dev

    def env(self, base, domain):
        """``base`` for a process on this host: ``ROS_DOMAIN_ID`` ``domain``, subnet
        discovery, UDP transport only."""
        env = {k: v for k, v in base.items()
               if k not in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER')}
        env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
                   FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
        return env

    def popen(self, cmd, env, **kwargs):
        """``cmd`` started inside this host (``ip netns exec``), in a session of its own."""
        return subprocess.Popen(['ip', 'netns', 'exec', self.name, *cmd], env=env,
                                start_new_session=True, **kwargs)

    def link(self, up):
        """Plug (True) or pull (False) this host's cable."""
        _ip('-n', self.name, 'link', 'set', self.dev, 'up' if up else 'down')

    def pids(self):
        out = _ip('netns', 'pids', self.name, check=False).stdout.split()
        return [int(p) for p in out if p.isdigit()]


class Hosts:
    """``n`` hosts on ``PREFIX.<k>.0/24`` (host ``i`` at ``.i+1``) behind one bridge."""

    def __init__(self, n):
        k = os.getpid() % 200 + 20
        self.tag = f'c{os.getpid() % 100000}'
        self.bridge_ns = f'{self.tag}br'
        self.hosts = [Host(f'{self.tag}h{i}', f'{PREFIX}.{k}.{i + 1}', f'eth{i}')
                      for i in range(n)]
        self._made = []

    def __enter__(self):
        try:
            _ip('netns', 'add', self.bridge_ns)
            self._made.append(self.bridge_ns)
            _ip('-n', self.bridge_ns, 'link', 'add', 'br0', 'type', 'bridge')
            _ip('-n', self.bridge_ns, 'link', 'set', 'br0', 'up')
            for i, h in enumerate(self.hosts):
                _ip('netns', 'add', h.name)
                self._made.append(h.name)
                _ip('link', 'add', h.dev, 'netns', h.name, 'type', 'veth', 'peer', 'name',
                    f'port{i}', 'netns', self.bridge_ns)
                _ip('-n', self.bridge_ns, 'link', 'set', f'port{i}', 'master', 'br0')
                _ip('-n', self.bridge_ns, 'link', 'set', f'port{i}', 'up')
                _ip('-n', h.name, 'link', 'set', 'lo', 'up')
                _ip('-n', h.name, 'addr', 'add', f'{h.address}/24', 'dev', h.dev)
                _ip('-n', h.name, 'link', 'set', h.dev, 'up')
                # discovery's multicast leaves by the host's one link (no default route)
                _ip('-n', h.name, 'route', 'add', '224.0.0.0/4', 'dev', h.dev)
        except Exception:
            self.__exit__(None, None, None)
            raise
        return self

    def __getitem__(self, i):
        return self.hosts[i]

    def __iter__(self):
        return iter(self.hosts)

    def __exit__(self, *exc):
        """End every process still inside a host (SIGKILL), then remove the namespaces."""
        for h in self.hosts:
            for pid in h.pids():
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(h.pids() for h in self.hosts):
            time.sleep(0.05)
        for name in reversed(self._made):
            _ip('netns', 'del', name, check=False)
        self._made = []
