"""A fleet spread over hosts: robots started with ``coord robot`` in three network namespaces
(:mod:`netns`: each its own address on one subnet, a bridge with no address or uplink) and
the operator's ``coord run`` in a fourth, over subnet discovery and over Fast DDS's
discovery server; one host's cable pulled mid-run. Nothing here touches the root namespace,
and no process in it uses a discovery range beyond localhost.

Skipped, with the reason, where namespaces cannot be made (not root, no permission)."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip('rclpy')

from netns import Hosts, unavailable  # noqa: E402, I100, I202

WHY = unavailable()
if WHY:
    pytest.skip(f'no network namespaces here: {WHY}', allow_module_level=True)

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from ros_helpers import (assert_bag_equals_sim, finished, private_domain,  # noqa: E402
                         read_until, SCEN)

#: every node here runs inside the namespaces, whose traffic never leaves them: their domains
#: meet no other test's (conftest.uses_ros_domains), and these tests share both workers
ROS_DOMAINS = False
THREE = SCEN / 'three_unicycles_leader_follower.yaml'
#: the robots' nodes of THREE
NODES = ('/leader/vehicle', '/follower1/vehicle', '/follower1/follower', '/follower2/vehicle',
         '/follower2/follower')
PORT = 11811


def swap(tmp_path, n=6, radius=None):
    """The antipodal swap of ``n`` (half single integrators, half unicycles), distributed, on
    a circle of ``radius`` [m] (default 3 for six: all home by t = 8.6 s in ``coord sim``;
    1 m: by 5.7 s)."""
    import yaml
    from coord_ros.swarms import antipodal_swap
    doc = antipodal_swap(n, 'mixed', radius=radius, duration=20.0, dt=0.05)
    doc['controller']['distributed'] = True
    path = tmp_path / f'swap{n}.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


class Fleet:
    """Robots on ``hosts[:3]`` (vehicle ``i`` on host ``i % 3``), the operator on host 3;
    ``discovery`` ``subnet``, ``peers`` (every host's address as a static peer), or
    ``server``: Fast DDS's discovery server on host 3 (``coord discovery-server``), every
    node its client."""

    def __init__(self, hosts, scenario, domain, discovery='subnet'):
        self.hosts, self.scenario, self.domain = hosts, scenario, domain
        self.ids = load_scenario(scenario).task.ids
        self.where = {v: hosts[i % 3] for i, v in enumerate(self.ids)}
        self.robots = {}
        self.server = None
        self.discovery = discovery
        if discovery == 'peers':            # unicast to every other host, no multicast
            self.discovery = 'peers:' + ','.join(h.address for h in hosts)
        if discovery == 'server':
            self.discovery = f'server:{hosts[3].address}:{PORT}'
            self.server = hosts[3].popen(
                [sys.executable, '-m', 'coord_ros', 'discovery-server', '--listen',
                 hosts[3].address, '--port', str(PORT)], hosts[3].env(os.environ, domain),
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def env(self, host):
        """The environment of a plain rclpy process on ``host`` in this fleet's discovery
        (a super client of the server, as the ``ros2`` CLI needs to be)."""
        from coord_ros.orchestration.processes import discovery_environment
        env = host.env(os.environ, self.domain)
        env.update({k: v for k, v in discovery_environment(self.discovery).items() if v})
        if self.server is not None:
            env['ROS_SUPER_CLIENT'] = 'TRUE'
        return env

    def coord(self, host, *args):
        cmd = [sys.executable, '-m', 'coord_ros', *[str(a) for a in args], '--domain-id',
               str(self.domain), '--discovery', self.discovery]
        return host.popen(cmd, host.env(os.environ, self.domain), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)

    def start_robots(self, *args):
        self.robots = {v: self.coord(h, 'robot', v, self.scenario, *args)
                       for v, h in self.where.items()}

    def run(self, *args, timeout=240):
        return finished(self.coord(self.hosts[3], 'run', self.scenario, *args), timeout)

    def stop_robots(self):
        """Ctrl-C to every robot (and the server): ``{id: (exit code, output)}``."""
        for p in self.robots.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        ends = {}
        for v, p in self.robots.items():
            try:
                ends[v] = (p.wait(timeout=20), p.stdout.read())
            except subprocess.TimeoutExpired:
                p.kill()
                ends[v] = (p.wait(), p.stdout.read())
        if self.server is not None:
            self.server.send_signal(signal.SIGINT)
            said = self.server.communicate(timeout=10)[0]
            assert 'Server is running' in said, said
        return ends


@pytest.mark.parametrize('discovery', ['subnet', 'server', 'peers'])
def test_a_tree_over_three_hosts_equals_coord_sim_and_seen_from_the_operator(
        tmp_path, discovery):
    """Lock-step, each robot on its own host: the bag the operator records equals ``coord
    sim`` to 1e-9; from the operator's host the graph shows each robot's nodes under its
    namespace (what ``ros2 node list`` prints; a super client of a discovery server)."""
    domain = private_domain(97 + ('subnet', 'server', 'peers').index(discovery))
    with Hosts(4) as hosts:
        fleet = Fleet(hosts, THREE, domain, discovery)
        fleet.start_robots()
        try:
            # what the graph shows on the operator's host (waiting up to 20 s for it)
            probe = hosts[3].popen([sys.executable, '-c', LIST_NODES, '20', *NODES],
                                   fleet.env(hosts[3]), stdout=subprocess.PIPE, text=True)
            bag = tmp_path / 'bag'
            code, out = fleet.run('--lockstep', '--duration', 1.5, '--record', bag)
            seen = set(json.loads(probe.communicate(timeout=60)[0]))
        finally:
            ends = fleet.stop_robots()
    assert code == 0, out
    assert set(NODES) <= seen, seen
    scenario = load_scenario(THREE)
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=1.5), steps=150)
    assert all(c == 130 and 'Traceback' not in o for c, o in ends.values()), ends


#: a probe node that prints, as JSON, every node it sees once it sees those of ``argv[2:]``,
#: or after ``argv[1]`` seconds
LIST_NODES = """
import json, sys, time
import rclpy
rclpy.init()
node = rclpy.create_node('probe')
end = time.monotonic() + float(sys.argv[1])
seen = set()
while time.monotonic() < end and not set(sys.argv[2:]) <= seen:
    rclpy.spin_once(node, timeout_sec=0.1)
    seen = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
print(json.dumps(sorted(seen)))
"""


@pytest.mark.parametrize('discovery', ['subnet', 'server'])
def test_a_distributed_swap_over_three_hosts_equals_coord_sim(tmp_path, discovery):
    domain = private_domain(92 + (discovery == 'server'))
    path = swap(tmp_path)
    with Hosts(4) as hosts:
        fleet = Fleet(hosts, path, domain, discovery)
        fleet.start_robots()
        try:
            bag = tmp_path / 'bag'
            code, out = fleet.run('--lockstep', '--duration', 2.0, '--record', bag)
        finally:
            ends = fleet.stop_robots()
    assert 'graph up and active' in out and 'Traceback' not in out, out
    # 2 of the swap's 8.6 s: a run that ends short of its goals is a failure (exit 1)
    problems = [line.strip() for line in out.splitlines() if 'problem:' in line]
    assert code == 1 and problems == ['problem: goals: 0 of 6 reached at the end'], out
    scenario = load_scenario(path)
    assert_bag_equals_sim(bag, scenario, simulate(scenario, duration=2.0), steps=40)
    assert all(c == 130 for c, _ in ends.values()), ends


def test_a_free_running_swap_over_three_hosts_arrives(tmp_path):
    domain = private_domain(94)
    path = swap(tmp_path, radius=1.0)
    with Hosts(4) as hosts:
        fleet = Fleet(hosts, path, domain)
        fleet.start_robots()
        try:
            code, out = fleet.run('--duration', 10.0, '--record', tmp_path / 'bag')
        finally:
            fleet.stop_robots()
    assert code == 0 and 'goals: 6 of 6 reached' in out, out
    summary = json.loads((tmp_path / 'bag' / 'summary.json').read_text())
    assert summary['exit_code'] == 0 and not summary['problems'], summary


#: a probe on one host: every ``/<id>/state`` it hears, as lines ``t id |velocity|``
LISTEN_STATES = """
import sys, time
import numpy as np
import rclpy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('listener')
for vid in sys.argv[2:]:
    node.create_subscription(JointState, f'/{vid}/state', lambda m, v=vid: print(
        f'{time.time():.3f} {v} {np.abs(np.asarray(m.velocity)).max():.6f}', flush=True), 50)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
"""


@pytest.mark.parametrize('discovery', ['subnet', 'server'])
def test_a_host_cut_off_mid_run_holds_its_robots_and_fails_the_run(tmp_path, discovery):
    """Free-running: host 2's cable pulled 2 s in. Its robots hold (their vehicles stop,
    seen on that host), the others report their partners STALE and hold, the operator names
    every node that vanished and exits 1, and the bag and summary are complete."""
    domain = private_domain(95 + (discovery == 'server'))
    path = swap(tmp_path)
    with Hosts(4) as hosts:
        fleet = Fleet(hosts, path, domain, discovery)
        cut = [v for v, h in fleet.where.items() if h is hosts[2]]
        fleet.start_robots()
        listener = hosts[2].popen([sys.executable, '-c', LISTEN_STATES, '60', *cut],
                                  fleet.env(hosts[2]), stdout=subprocess.PIPE, text=True)
        try:
            proc = fleet.coord(hosts[3], 'run', path, '--duration', 14.0, '--record',
                               tmp_path / 'bag')
            before = read_until(proc, 'graph up and active')
            time.sleep(2.0)
            pulled = time.time()
            hosts[2].link(False)
            out, _ = proc.communicate(timeout=120)
            out = before + out
            time.sleep(1.0)
        finally:
            listener.send_signal(signal.SIGINT)
            heard = listener.communicate(timeout=20)[0]
            fleet.stop_robots()
    assert proc.returncode == 1, out
    problems = [line.strip() for line in out.splitlines() if 'problem:' in line]
    for v in cut:                        # every node of the host cut off, named
        for node in ('vehicle', 'controller'):
            assert any(f'/{v}/{node} ' in p and 'vanished' in p for p in problems), \
                (v, node, problems)
    # its own vehicles, seen on the host cut off: stopped within a second of the cut
    after = [line.split() for line in heard.splitlines() if line.count(' ') == 2]
    late = [(float(t) - pulled, v, float(s)) for t, v, s in after if float(t) > pulled + 1.0]
    assert late and all(s == 0.0 for _, _, s in late), late[:10]
    # the bag closed with its summary; the others held on their stale partners
    summary = json.loads((tmp_path / 'bag' / 'summary.json').read_text())
    assert summary['exit_code'] == 1
    others = [v for v in fleet.ids if v not in cut]
    stale = {v: summary['status_counts'].get(v, {}).get('neighbour_stale', 0) for v in others}
    assert all(n > 0 for n in stale.values()), stale
    from coord_ros.bag import read_states
    states = read_states(tmp_path / 'bag', load_scenario(path).task)
    assert all(len(states[v]) > 0 for v in fleet.ids)
    assert all(np.isfinite(p).all() for msgs in states.values() for _, p, _ in msgs)
