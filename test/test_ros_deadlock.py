"""Deadlocks on ROS: the coordinator node resolves a crowd's deadlock the
way coord sim does (lock-step equals it to 1e-9), reports a deadlock on /diagnostics (WARN,
its vehicles and rows), and coord bringup prints goals reached and exits 1 on an unresolved
deadlock.

Every test uses its own ROS_DOMAIN_ID with localhost-only discovery and checks that every
process it started is gone at the end."""
import re

import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from coord_ros.core.scenario import load_scenario  # noqa: E402
from coord_ros.core.simulation import simulate  # noqa: E402
from coord_ros.swarms import antipodal_swap  # noqa: E402
from ros_helpers import (  # noqa: E402
    assert_bag_equals_sim, finished, private_domain, start_bringup, wait_no_processes)


def _lockstep_swap(tmp_path, doc, offset):
    """Run the swap ``doc`` composed in lock-step, recorded: ``(path, code, out, bag)``."""
    path = tmp_path / 'swap8.yaml'
    path.write_text(yaml.safe_dump(doc))
    domain = private_domain(offset)
    bag = tmp_path / 'bag'
    code, out = finished(start_bringup(path, domain, '--lockstep', '--composed',
                                       '--record', bag))
    assert wait_no_processes(domain) == []
    return path, code, out, bag


def test_lockstep_swap_with_resolution_equals_coord_sim_and_arrives(tmp_path):
    path, code, out, bag = _lockstep_swap(tmp_path, antipodal_swap(8, 'mixed', duration=10.0),
                                          91)
    assert code == 0, out
    assert 'goals: 8 of 8 reached by t = ' in out, out
    # the 28 pairs of the one separation line are one summary line
    (line,) = [ln for ln in out.splitlines() if ln.startswith('  sep ')]
    assert 'max violation 0 m^2 over 28 pairs; worst pair sep_' in line, line
    distance = float(line.split('min distance ')[1].split()[0])
    assert 0.3 - 1e-6 <= distance < 0.7, line
    assert not [ln for ln in out.splitlines() if ln.startswith('  sep_')], out
    scenario = load_scenario(path)
    rec = simulate(scenario)
    assert_bag_equals_sim(bag, scenario, rec, steps=scenario.n_steps)
    # every pair in the bag's summary.json, as coord sim's summary.json has them
    import json
    summary = json.loads((bag / 'summary.json').read_text())
    assert summary['exit_code'] == 0 and summary['interrupted'] is None
    assert summary['progress']['goals_reached'] == '8'
    offline = {e['name']: e for e in rec.summary(scenario.task.constraints, scenario)
               ['constraints']}
    pairs = [e for e in summary['constraints'] if e.get('family') == 'sep']
    assert len(pairs) == 28
    for e in pairs:
        ref = offline[e['name']]
        assert e['vehicles'] == ref['vehicles'] and e['family'] == ref['family']
        assert e['max_violation'] == pytest.approx(ref['max_violation'], abs=1e-9)
        assert e['min_distance'] == pytest.approx(ref['min_distance'], abs=1e-6), e['name']
    assert min(e['min_distance'] for e in pairs) == pytest.approx(distance, abs=1e-3)
    assert f'summary of every row: {bag / "summary.json"}' in out


def test_an_unresolved_deadlock_is_reported_and_fails_the_run(tmp_path):
    doc = antipodal_swap(8, 'single_integrator', duration=5.0, deadlock='report')
    _, code, out, bag = _lockstep_swap(tmp_path, doc, 92)
    assert code == 1, out
    assert re.search(r'goals: 0 of 8 reached \(all within \d+\.\d\d m of their goals\); '
                     'deadlock from t = ', out), out
    assert 'problem: deadlock unresolved at the end: s0 s1 s2 s3 s4 s5 s6 s7' in out, out
    # the coordinator's WARN on /diagnostics, recorded in the bag
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    warned = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            for s in reader.deserialize(raw, conn.msgtype).status:
                if s.name == 'coord_ros/coordinator/progress' and s.level == 1:
                    warned.append({kv.key: kv.value for kv in s.values})
    assert warned, 'no WARN progress status recorded'
    assert warned[-1]['deadlock_vehicles'].split() == [f's{k}' for k in range(8)]
    assert 'sep_s0_s1' in warned[-1]['deadlock_rows'].split()
