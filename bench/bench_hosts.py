"""A fleet over hosts: how long the operator's ``coord run`` takes to find every robot and
bring the graph up (discovery over the subnet, and through Fast DDS's discovery server), and
how fast a lock-step run goes when its robots sit on three hosts against all on one.

Network namespaces stand in for the hosts (``test/netns.py``; needs root): robots of an
antipodal swap of N (distributed, half single integrators, half unicycles) spread over three
of them, the operator (and the discovery server) on a fourth. For each N and discovery, per
round: the seconds from the operator's start to ``graph up and active`` (its robots started
and idle beforehand), and a lock-step run of ``--steps`` steps: steps per second after tick 0.
The same run on one host (every process in one namespace, localhost discovery: ``one host``).
Medians over ``--rounds``.

    python bench/bench_hosts.py [--sizes 6 12 24] [--rounds 3] [--steps 100]
"""
import argparse
import json
import os
from pathlib import Path
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

from netns import Hosts, unavailable  # noqa: E402


def _scenario(n, folder, steps):
    import yaml
    from coord_ros.swarms import antipodal_swap
    doc = antipodal_swap(n, 'mixed', duration=steps * 0.05, dt=0.05)
    doc['controller']['distributed'] = True
    path = Path(folder) / f'swap{n}.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path, [v['id'] for v in doc['vehicles']]


def _coord(host, domain, discovery, *args):
    cmd = [sys.executable, '-m', 'coord_ros', *[str(a) for a in args], '--domain-id',
           str(domain), '--discovery', discovery]
    env = host.env(os.environ, domain)
    if discovery == 'localhost':
        env.pop('FASTDDS_BUILTIN_TRANSPORTS')        # one host: shared memory, as deployed
    return host.popen(cmd, env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def one_round(hosts, n, steps, discovery, folder, domain):
    """``(seconds to graph up, steps per second)`` of one run."""
    path, ids = _scenario(n, folder, steps)
    server = None
    if discovery == 'server':
        from coord_ros.orchestration.discovery_server import server_command
        argv, env = server_command(hosts[3].address, env=hosts[3].env(os.environ, domain))
        server = hosts[3].popen(argv, env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        how = f'server:{hosts[3].address}:11811'
    elif discovery == 'subnet':
        how = 'subnet'
    else:
        how = 'localhost'
    spread = discovery != 'localhost'
    robots = [_coord(hosts[i % 3] if spread else hosts[3], domain, how, 'robot', v, path)
              for i, v in enumerate(ids)]
    try:
        time.sleep(3.0 + 0.3 * n)             # every robot process started and idle
        start = time.monotonic()
        op = _coord(hosts[3], domain, how, 'run', path, '--lockstep', '--startup-timeout',
                    300)
        up = None
        lines = []
        for line in op.stdout:
            lines.append(line)
            if up is None and 'graph up and active' in line:
                up = time.monotonic() - start
        op.wait()
        text = ''.join(lines)
        m = re.search(r'(\d+) steps .* in ([0-9.]+) s wall time after tick 0', text)
        rate = int(m.group(1)) / float(m.group(2)) if m else float('nan')
        if up is None or not m:
            print(text[-2000:], file=sys.stderr)
        return up, rate
    finally:
        for r in robots:
            r.send_signal(signal.SIGINT)
        for r in robots:
            try:
                r.wait(timeout=20)
            except subprocess.TimeoutExpired:
                r.kill()
        if server is not None:
            server.send_signal(signal.SIGINT)
            server.wait(timeout=10)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[6, 12, 24])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--steps', type=int, default=100)
    args = parser.parse_args()
    why = unavailable()
    if why:
        sys.exit(f'bench_hosts: no network namespaces here: {why}')
    out = {}
    with tempfile.TemporaryDirectory() as folder, Hosts(4) as hosts:
        for n in args.sizes:
            for discovery in ('subnet', 'server', 'localhost'):
                ups, rates = [], []
                for r in range(args.rounds):
                    domain = 150 + (len(out) * args.rounds + r) % 80
                    up, rate = one_round(hosts, n, args.steps, discovery, folder, domain)
                    ups.append(up if up is not None else float('nan'))
                    rates.append(rate)
                    print(f'N = {n:3d} {discovery:9s} round {r + 1}: graph up {ups[-1]:.2f} s, '
                          f'lock-step {rates[-1]:.1f} steps/s', flush=True)
                key = f'{n}/{"one host" if discovery == "localhost" else discovery}'
                out[key] = {'graph_up_s': statistics.median(ups),
                            'steps_per_s': statistics.median(rates)}
    print(f'\n{"N":>4s} {"discovery":>10s} {"graph up [s]":>13s} {"lock-step [steps/s]":>20s}')
    for key, row in out.items():
        n, how = key.split('/')
        print(f'{n:>4s} {how:>10s} {row["graph_up_s"]:13.2f} {row["steps_per_s"]:20.1f}')
    print(json.dumps(out))


if __name__ == '__main__':
    main()
