"""Nominals from outside, without ROS: a twist mapped to each model's inputs, a stale command
counted as zero, a goal set during the run, and recorded commands replayed through the filter
(``coord sim --commands``), with the refusals of a malformed log."""
import math
from pathlib import Path

import numpy as np
import pytest

from coord_ros.core.commands import CommandLog, overlay, twist_inputs, with_goal
from coord_ros.core.errors import CoordError
from coord_ros.core.models import Car, SingleIntegrator, Unicycle
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import Simulator
from standins import head_on_doc, straight_log

SCENARIOS = Path(__file__).parents[1] / 'config' / 'scenarios'

TIMEOUT = 0.3


def test_a_twist_maps_to_each_models_inputs_and_a_stale_command_is_zero():
    assert np.allclose(twist_inputs(Unicycle(), np.zeros(3), 0.4, 9.0, -0.2), [0.4, -0.2])
    assert np.allclose(twist_inputs(SingleIntegrator(), np.zeros(2), 0.4, -0.1, 3.0),
                       [0.4, -0.1])
    car = Car(wheelbase=0.5)
    u = twist_inputs(car, np.array([0.0, 0.0, 0.0, 0.1]), 1.0, 0.0, 0.2)
    # steering towards the angle whose turn rate v tan(phi) / l is the one asked for
    assert math.isclose(u[0], 1.0) and math.isclose(u[1], 2.0 * (math.atan(0.5 * 0.2) - 0.1))
    with pytest.raises(ValueError, match='non-finite'):
        twist_inputs(Unicycle(), np.zeros(3), float('nan'), 0.0, 0.0)
    task = parse_scenario(head_on_doc()).task
    P = task.initial_state()
    got = {'r0': ((0.3, 0.1, 0.0), 10.0)}
    u, stale = overlay(np.full(4, 9.0), task, P, got, 10.2, TIMEOUT)
    assert np.allclose(u, [0.3, 0.1, 0.0, 0.0]) and stale == ['r1']      # r1: no command
    u, stale = overlay(np.full(4, 9.0), task, P, got, 10.4, TIMEOUT)
    assert np.allclose(u, 0.0) and stale == ['r0', 'r1']                 # r0's: too old


def test_nominal_topic_is_refused_where_no_node_reads_it():
    """Every controller node takes commands (coordinator, distributed, a tree's followers); a
    tree's root, which drives open loop on ROS, is refused in one line; a misspelt source
    is named."""
    import yaml
    from coord_ros.orchestration.graph import check_supported
    doc = head_on_doc()
    for controller in ({'deadlock': 'resolve'}, {'distributed': True}):
        doc['controller'] = controller
        check_supported(parse_scenario(doc))
    tree = yaml.safe_load((SCENARIOS / 'three_unicycles_leader_follower.yaml').read_text())
    tree['vehicles'][1]['nominal'] = 'topic'          # a follower: its follower node reads it
    check_supported(parse_scenario(tree))
    tree['vehicles'][0].pop('reference')
    tree['vehicles'][0]['nominal'] = 'topic'          # the root: no node of the tree would
    with pytest.raises(CoordError, match="root 'leader': nominal: topic"):
        check_supported(parse_scenario(tree, source='tree.yaml'))
    doc['vehicles'][0]['nominal'] = 'topics'
    with pytest.raises(CoordError, match="unknown nominal 'topics'"):
        parse_scenario(doc)


def test_replayed_commands_are_the_nominal_and_the_filter_keeps_the_pair():
    """Commands replayed into the simulator are each step's nominal (the latest at or before
    the step); the filter keeps every pair 0.3 m apart while the commands drive them head
    on; once the log ends the commands go stale and the vehicles stop."""
    doc = head_on_doc(2)
    doc['controller'] = {'deadlock': 'resolve'}             # centralized: one QP
    scenario = parse_scenario(doc)
    log = CommandLog(straight_log(doc))
    sim = Simulator(scenario.task, scenario.options, scenario.dt, commands=log,
                    command_timeout=0.3)
    rec = sim.run(int(round(10.0 / scenario.dt)))
    k_end = int(round(6.0 / scenario.dt))
    # while commands come: the nominal is exactly the command
    assert np.allclose(rec.nominal[:k_end + 1, :2], [0.4, 0.0])
    assert np.allclose(rec.nominal[:k_end + 1, 2:], [-0.4, 0.0])
    # 0.3 s after the last command: zero, and the vehicles stand still
    later = int(round(6.5 / scenario.dt))
    assert np.allclose(rec.nominal[later:], 0.0) and np.allclose(rec.inputs[later:], 0.0)
    xy = rec.states[:, [0, 1]] - rec.states[:, [2, 3]]
    assert np.min(np.hypot(xy[:, 0], xy[:, 1])) >= 0.3 - 1e-6
    # head on: without the filter they would have met at 3.75 s; with it they passed
    assert rec.states[-1, 0] > rec.states[-1, 2]


def test_coord_sim_replays_a_command_log_and_refuses_a_bad_one(tmp_path):
    """``coord sim --commands``: a CSV log replayed (the run's nominals are its commands);
    a malformed log is refused in one line naming the row."""
    import subprocess
    import sys
    import yaml
    doc = head_on_doc(2)
    doc['duration'] = 8.0
    path = tmp_path / 'head_on.yaml'
    path.write_text(yaml.safe_dump(doc))
    log = tmp_path / 'commands.csv'
    log.write_text('t,vehicle,linear_x,linear_y,angular_z\n' + ''.join(
        f'{t:g},{vid},{lx:g},{ly:g},{az:g}\n' for t, vid, lx, ly, az in straight_log(doc)))

    def sim(*args):
        return subprocess.run([sys.executable, '-m', 'coord_ros', 'sim', str(path), '--out',
                               str(tmp_path / 'run'), '--overwrite', '--no-progress', *args],
                              capture_output=True, text=True, timeout=300)
    done = sim('--commands', str(log))
    assert done.returncode == 0, done.stdout + done.stderr
    import csv
    with open(tmp_path / 'run' / 'timeseries.csv') as f:
        rows = list(csv.DictReader(f))
    assert float(rows[10]['r0.nominal.vx']) == pytest.approx(0.4)
    assert float(rows[10]['r1.nominal.vx']) == pytest.approx(-0.4)
    for text, says in (('t,vehicle,linear_x,linear_y,angular_z\n0,r9,0,0,0\n',
                        "commands.csv:2: unknown vehicle 'r9'"),
                       ('t,vehicle,linear_x,linear_y,angular_z\n0,r0,fast,0,0\n',
                        'commands.csv:2: not a number'),
                       ('time,who\n', 'the first row must be the header')):
        log.write_text(text)
        done = sim('--commands', str(log))
        assert done.returncode == 2 and says in done.stderr, done.stderr
        assert 'Traceback' not in done.stderr


def test_a_goal_set_during_the_run_keeps_the_gains_and_refuses_an_unreachable_one():
    doc = head_on_doc(2)
    doc['vehicles'][0]['nominal'] = {'goal': [1.0, 1.0], 'speed': 0.3}
    doc['obstacles'] = [{'name': 'pillar', 'circle': {'center': [0.0, 1.0], 'radius': 0.2}}]
    task = parse_scenario(doc).task
    moved = with_goal(task, 'r0', (-1.0, 1.2), 0.05)
    assert moved.by_id['r0'].nominal['goal'] == [-1.0, 1.2]
    assert moved.by_id['r0'].nominal['speed'] == 0.3          # its gains stay
    assert with_goal(task, 'r1', (2.0, 0.5), 0.05).by_id['r1'].nominal['goal'] == [2.0, 0.5]
    assert task.by_id['r0'].nominal['goal'] == [1.0, 1.0]     # the task itself unchanged
    with pytest.raises(CoordError, match=r'r0 cannot reach the goal \[0.05, 1\]: '
                                         r'obstacle:pillar:r0'):
        with_goal(task, 'r0', (0.05, 1.0), 0.05)
    with pytest.raises(CoordError, match='two finite numbers'):
        with_goal(task, 'r0', (float('nan'), 1.0), 0.05)
