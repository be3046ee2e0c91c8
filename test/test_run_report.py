"""What a ROS run reports of itself from what its supervisor measured (no ROS here): a run the
monitor never reported on fails and says its rows were not evaluated, never "max violation 0"."""
import math

from coord_ros.core.scenario import load_scenario
from coord_ros.orchestration.judging import finish, RunResult
from coord_ros.orchestration.summary import summary_document, summary_lines
from ros_helpers import SCEN

SWAP = SCEN / 'swap_sixteen_mixed.yaml'


def test_a_run_no_step_reached_fails_and_says_its_rows_were_not_evaluated():
    scenario = load_scenario(SWAP)
    rows = scenario.task.row_names()
    never = RunResult(0, steps=0, worst={n: math.nan for n in rows})
    assert finish(scenario, never, True, None).exit_code == 1
    assert never.problems == ['no step was evaluated: the monitor reported no constraint '
                              'values during the run']
    lines = summary_lines(scenario, never)
    sep = next(line for line in lines if line.lstrip().startswith('sep '))
    assert 'not evaluated' in sep and 'max violation' not in sep, sep
    assert all(e['max_violation'] is None
               for e in summary_document(scenario, never)['constraints'])
    # stopped by a signal before a step: the interruption's exit code, no verdict on the rows
    stopped = RunResult(0, steps=0, worst={n: math.nan for n in rows})
    assert finish(scenario, stopped, True, 2).exit_code == 130 and not stopped.problems


def test_a_run_the_monitor_reported_on_keeps_its_figures():
    scenario = load_scenario(SWAP)
    rows = scenario.task.row_names()
    worst = {n: 0.0 for n in rows}
    worst[rows[5]] = 0.002                  # within the free-running tolerance
    worst[rows[0]] = math.nan               # one row never evaluated beside evaluated ones
    done = RunResult(0, steps=40, worst=worst)
    assert finish(scenario, done, False, None).exit_code == 0, done.problems
    sep = next(line for line in summary_lines(scenario, done)
               if line.lstrip().startswith('sep '))
    assert 'max violation 0.002 m^2 over 120 pairs' in sep, sep
    entries = summary_document(scenario, done)['constraints']
    assert [e['max_violation'] for e in entries[:6]] == [None, 0.0, 0.0, 0.0, 0.0, 0.002]
