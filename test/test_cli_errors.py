"""What a newcomer trips over on the command line: every documented error
case of every subcommand ends with one ``coord: error:`` line and exit code 2, checked before
any work is done, never with a traceback; a closed pipe ends quietly."""
import json
import subprocess
import sys
import time

import pytest

from ros_helpers import ROOT, SCEN

THREE = SCEN / 'three_unicycles_leader_follower.yaml'


def coord(*args, timeout=120):
    start = time.monotonic()
    proc = subprocess.run([sys.executable, '-m', 'coord_ros', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    return proc.returncode, proc.stdout, proc.stderr, time.monotonic() - start


def error_cases(tmp_path):
    a_file = tmp_path / 'a_file'
    a_file.write_text('x')
    a_dir = tmp_path / 'a_dir'
    a_dir.mkdir()
    return [
        # (arguments, what the one line says)
        (['check', tmp_path / 'missing.yaml'], 'no such file'),
        (['check', a_dir], 'is a directory'),
        (['check', THREE, '--active-tol', '-1'], 'active'),
        (['sim', THREE, '--out', a_file], 'is a file'),
        (['sim', THREE, '--out', tmp_path / 'run', '--dt', '0'], '--dt'),
        (['sim', THREE, '--out', tmp_path / 'run', '--solver', 'nope'], 'unknown solver'),
        (['plot', tmp_path / 'empty', '--out', tmp_path / 'f'], 'no such'),
        (['plot', a_dir, '--out', tmp_path / 'f'], 'neither a run directory'),
        (['sweep', THREE, '--samples', '2', '--vary', 'leader.x=0:1', '--out', a_file],
         'is a file'),
        (['sweep', THREE, '--samples', '2', '--vary', 'nobody.x=0:1', '--out',
          tmp_path / 's'], 'nobody'),
        (['sweep', THREE, '--samples', '0', '--vary', 'leader.x=0:1', '--out',
          tmp_path / 's'], 'at least 1'),
        (['params', a_dir / 'missing.yaml', '--out', tmp_path / 'p.yaml'], 'no such file'),
        (['params', THREE, '--out', a_dir], 'is a directory'),
        (['bringup', THREE, '--record', a_dir], 'exists'),
        (['bringup', THREE, '--domain-id', '999'], '--domain-id'),
        (['bringup', THREE, '--lockstep', '--drop', '0.5'], 'fault injection'),
        (['bringup', THREE, '--startup-timeout', '0'], '--startup-timeout must be > 0'),
        (['bringup', THREE, '--startup-timeout', 'nan'], '--startup-timeout must be > 0'),
        (['bringup', THREE, '--distributed'], 'leader-follower tree'),
        (['bringup', THREE.parent / 'two_unicycles.yaml', '--distributed'],
         'distance_12 is an equality between vehicles'),
        (['bringup', THREE.parent / 'swap_sixteen_mixed.yaml', '--listen-radius', '0.2'],
         'below the reach of the pair rows'),
        (['bringup', THREE.parent / 'swap_twenty.yaml', '--listen-radius', '2'],
         'applies to a distributed run'),
        (['robot', 'nobody', THREE], "no vehicle 'nobody'"),
        (['robot', 'leader', THREE, '--domain-id', '999'], '--domain-id'),
        (['robot', 'leader', THREE, '--rate', '0'], '--rate must be > 0'),
        (['robot', 'leader', THREE, '--distributed'], 'leader-follower tree'),
        (['robot', 'leader', THREE, '--namespace', '1x'], 'namespace'),
        (['run', THREE, '--record', a_dir], 'exists'),
        (['run', THREE, '--discovery', 'everywhere'], 'one of localhost, subnet'),
        (['robot', 'leader', THREE, '--discovery', 'server:nohost'], 'HOST:PORT'),
        (['robot', 'leader', THREE, '--odom-origin', '1,2,3'],
         '--odom-origin is for a real base: add --base'),
        (['robot', 'leader', THREE, '--base', '--odom-origin', '1,x'], 'three finite numbers'),
        (['robot', 'car', THREE.parent / 'car_unicycle_narrow.yaml', '--base'],
         'Odometry carries a planar pose'),
        (['bringup', THREE, '--discovery', 'peers:'], 'one of localhost, subnet'),
        (['run', THREE, '--startup-timeout', '0'], '--startup-timeout must be > 0'),
        (['run', THREE.parent / 'swap_twenty.yaml', '--listen-radius', '2'],
         'applies to a distributed run'),
        (['run', THREE, '--commands', a_file], '--commands plays recorded commands'),
        # places that cannot be created or written, refused before any work
        (['sim', THREE, '--out', '/proc/forbidden'], 'cannot be created or written'),
        (['plot', a_dir, '--out', '/proc/figs'], 'cannot be created or written'),
        (['params', THREE, '--out', '/proc/p.yaml'], 'cannot be created or written'),
        (['sweep', THREE, '--samples', '2', '--vary', 'leader.x=0:1', '--out', '/proc/sw'],
         'cannot be created or written'),
        (['bringup', THREE, '--record', '/proc/bag'], 'cannot be created or written'),
        (['bringup', THREE, '--summary', '/proc/s.json'], 'cannot be created or written'),
        (['bringup', THREE, '--summary', a_dir], 'is a directory'),
        (['bringup', THREE, '--summary', a_file], 'exists; give a new file, or --overwrite'),
    ]


def test_every_documented_error_is_one_line_and_exit_2(tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    cases = error_cases(tmp_path)
    with ThreadPoolExecutor(max_workers=3) as pool:     # each case its own process
        results = list(pool.map(lambda case: coord(*case[0]), cases))
    for (args, says), (code, out, err, took) in zip(cases, results):
        assert 'Traceback' not in err + out, (args, err)
        assert code == 2, (args, code, err)
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith('coord: error:'), (args, err)
        assert says in lines[0], (args, lines[0])
        assert took < 30, (args, took)         # checked before any work


def test_an_existing_output_file_is_refused_before_simulating(tmp_path):
    target = tmp_path / 'taken'
    target.write_text('keep me')
    code, _, err, took = coord('sim', THREE, '--out', target, '--no-progress')
    assert code == 2 and 'is a file' in err and target.read_text() == 'keep me'
    assert took < 10                       # the 20 s scenario was not run


def test_an_unreachable_dask_scheduler_is_reported_within_seconds(tmp_path):
    pytest.importorskip('distributed')
    code, _, err, took = coord('sweep', THREE, '--samples', '2', '--vary', 'leader.x=0:1',
                               '--out', tmp_path / 's', '--dask', '127.0.0.1:1', '--no-progress')
    assert code == 2 and 'Traceback' not in err, err
    assert 'scheduler' in err and '127.0.0.1:1' in err, err
    assert took < 20, took
    # another process's in-process cluster address (LocalCluster(processes=False)): refused
    code, _, err, _ = coord('sweep', THREE, '--samples', '2', '--vary', 'leader.x=0:1',
                            '--out', tmp_path / 's2', '--dask', 'inproc://192.0.2.2/1/1',
                            '--no-progress')
    assert code == 2 and 'Traceback' not in err, err
    assert 'tcp://HOST:PORT' in err, err


def test_a_closed_pipe_ends_quietly():
    proc = subprocess.run(f'"{sys.executable}" -m coord_ros check "{THREE}" | head -1',
                          shell=True, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.stdout.count('\n') == 1
    assert 'Traceback' not in proc.stderr and 'BrokenPipe' not in proc.stderr, proc.stderr


@pytest.mark.parametrize('text, value', [('1e4', 1e4), ('1e-6', 1e-6), ('1E4', 1e4),
                                         ('1.0e4', 1e4), ('1.0e+4', 1e4), ('-2.5e-1', -0.25),
                                         ('.5', 0.5), ('10000', 10000.0), ('1_000.5', 1000.5)])
def test_numbers_in_every_form_are_numbers_in_a_scenario(tmp_path, text, value):
    """PyYAML's YAML 1.1 reads 1e4 as a string; scenario files do not."""
    import yaml
    from coord_ros.core.scenario import load_scenario
    path = tmp_path / 's.yaml'
    path.write_text(f'dt: 1e-2\nduration: 1\ncontroller: {{slack_weight: 1e4}}\n'
                    f'vehicles:\n  - {{id: a, model: single_integrator, initial: [{text}, 0]}}\n')
    scenario = load_scenario(path)
    assert scenario.dt == 0.01 and scenario.options.slack_weight == 1e4
    assert scenario.task.initial_state()[0] == pytest.approx(value)
    assert yaml.safe_load('1e4') == '1e4'      # the global SafeLoader is left as it is


def test_trajectory_titles_name_only_what_is_drawn():
    """A single integrator has no heading arrows."""
    from coord_ros.core.scenario import load_scenario, parse_scenario
    from coord_ros.plotting import trajectory_title
    from coord_ros.swarms import antipodal_swap
    si = parse_scenario(antipodal_swap(4, 'single_integrator')).task
    assert trajectory_title(si) == 'trajectories (o: start, x: goals)'
    three = load_scenario(THREE).task
    assert trajectory_title(three) == 'trajectories (o: start, arrows: headings)'


def test_messages_read_as_sentences(tmp_path):
    """Names quoted as names, what a key allows, --vary named."""
    cases = [
        ('[{id: a, model: bicycle, initial: [0, 0, 0]}]', [],
         "vehicles[0].model: unknown model 'bicycle' (known: "),
        ("[{id: a, model: unicycle, initial: '-1.5, 0, 0'}]", [],
         'vehicles[0].initial: expected a list [x, y, theta] or a mapping {x: ..., y: ..., '
         "theta: ...}, got the string '-1.5, 0, 0'"),
        ('[{id: a, model: unicycle, initial: [0, 0, 0]}, {id: b, model: unicycle, '
         'initial: [1, 0, 0]}]', ['{type: distance_bnd, between: [a, b]}'],
         "constraints[0].type: unknown constraint type 'distance_bnd' (known: ")]
    for k, (vehicles, constraints, says) in enumerate(cases):
        path = tmp_path / f's{k}.yaml'
        path.write_text(f'dt: 0.01\nduration: 1\nvehicles: {vehicles}\n'
                        f'constraints: [{", ".join(constraints)}]\n')
        code, out, err, _ = coord('check', path)
        assert code == 2 and says in err, err
    code, out, err, _ = coord('sweep', THREE, '--samples', '2', '--vary', 'follower1.z=-1:1',
                              '--out', tmp_path / 'sw')
    assert code == 2 and err.startswith('coord: error: --vary follower1.z: follower1 (a '
                                        "unicycle) has no state 'z'"), err


def test_help_says_a_shipped_name_works_and_reference_rows_have_units():
    """Every command's help names a shipped scenario that works, and gives units."""
    from coord_ros.core.scenario import load_scenario
    for command in ('check', 'sim', 'sweep', 'params', 'bringup'):
        code, out, _, _ = coord(command, '--help')
        assert code == 0 and 'shipped scenario by name' in ' '.join(out.split()), command
    ref = [c for c in load_scenario(THREE).task.constraints if c.type_name == 'reference']
    assert ref and all(c.units == 'input units' for c in ref)


def test_input_limits_are_not_reported_as_singular_rows():
    """Limit rows (always in the system, active or not) get no
    constraint-geometry hint; the README says what a kinematics: row is."""
    from coord_ros.cli import check_scenario
    from coord_ros.paths import load
    report = check_scenario(load('unicycle_constant_speed'))
    assert not [s for s in report['singularities'] if ' <= ' in s or ' >= ' in s], report
    assert '`kinematics:<id>[k]`' in (ROOT / 'README.md').read_text()


def test_a_relaxed_step_names_the_input_limits_it_sits_on(tmp_path):
    """Coord sim's reason names the limits as coord check does."""
    path = tmp_path / 'runaway.yaml'
    path.write_text(
        'graph: leader_follower\ndt: 0.01\nduration: 1.0\nvehicles:\n'
        '  - {id: lead, model: single_integrator, initial: [0.9, 0], '
        "reference: {vx: '2', vy: '0'}}\n"
        '  - {id: fol, model: single_integrator, initial: [0, 0], leader: lead, '
        'limits: {vx: [-0.5, 0.5], vy: [-0.5, 0.5]}}\n'
        'constraints:\n  - {type: distance_band, name: band, between: [lead, fol], '
        'lower: 0.5, upper: 1.0}\n')
    code, out, err, _ = coord('sim', path, '--out', tmp_path / 'run', '--no-progress')
    assert code == 1, err
    assert 'least violation on band.upper; at the input limits fol.vx <= 0.5' in out, out


def test_bad_launch_arguments_are_refused_before_any_node_starts():
    """``ros2 launch coord_ros bringup.launch.py duration:=abc`` is one clear line
    from the launch file's argument check, before any node is started."""
    from coord_ros.core.errors import CoordError
    from coord_ros.launching import ARGUMENTS, check_arguments
    base = {name: default for name, default, _ in ARGUMENTS}
    for name, value in (('duration', 'abc'), ('duration', '-1'), ('duration', 'inf'),
                        ('rate_hz', 'fast'), ('rate_hz', 'nan'), ('lockstep', 'maybe'),
                        ('listen_radius', '-2'), ('listen_radius', 'far')):
        with pytest.raises(CoordError, match=f'^{name}:={value}: expected'):
            check_arguments({**base, name: value})
    assert check_arguments(base) == (False, None, None, 0.0)
    assert check_arguments({**base, 'duration': '0', 'rate_hz': '50', 'lockstep': 'true',
                            'listen_radius': '1.5'}) == (True, 50.0, 0.0, 1.5)


def test_launch_record_and_nav2_style_arguments_are_checked_before_any_node(tmp_path):
    """``record:=`` that exists or cannot be written, and a bad ``log_level``,
    ``autostart``, ``use_composition``, ``use_sim_time``, ``discovery_range`` or
    ``params_file``, are one line before any node starts; good values come back parsed."""
    from coord_ros.core.errors import CoordError
    from coord_ros.launching import ARGUMENTS, check_arguments, options
    base = {name: default for name, default, _ in ARGUMENTS}
    (tmp_path / 'exists').mkdir()
    with pytest.raises(CoordError, match=r'^record:=\S+exists: exists; give a new folder'):
        check_arguments({**base, 'record': str(tmp_path / 'exists')})
    with pytest.raises(CoordError, match=r'^record:=/proc/nope/bag: cannot be created'):
        check_arguments({**base, 'record': '/proc/nope/bag'})
    assert not (tmp_path / 'new').exists()
    check_arguments({**base, 'record': str(tmp_path / 'new' / 'bag')})
    assert not (tmp_path / 'new' / 'bag').exists()          # its parent made, itself not
    assert options(base) == {'use_sim_time': False, 'params_file': '', 'log_level': 'info',
                             'autostart': True, 'use_composition': False,
                             'discovery_range': 'LOCALHOST', 'startup_timeout': 120.0}
    bad_yaml, not_params = tmp_path / 'bad.yaml', tmp_path / 'plain.yaml'
    bad_yaml.write_text('a: [1,\n')
    not_params.write_text('rate_hz: 50\n')
    for name, value, says in (('log_level', 'loud', 'one of debug, info'),
                              ('autostart', 'sometimes', 'expected true or false'),
                              ('use_composition', '2', 'expected true or false'),
                              ('use_sim_time', 'yes please', 'expected true or false'),
                              ('discovery_range', 'planet', 'one of LOCALHOST, SUBNET'),
                              ('params_file', str(tmp_path / 'none.yaml'), 'no such file'),
                              ('params_file', str(bad_yaml), 'not YAML'),
                              ('params_file', str(not_params), 'not a ROS 2 params file'),
                              ('startup_timeout', '0', 'expected seconds > 0'),
                              ('startup_timeout', 'soon', 'expected seconds > 0'),
                              ('startup_timeout', 'nan', 'expected seconds > 0')):
        with pytest.raises(CoordError, match=f'^{name}:=.*{says}'):
            options({**base, name: value})
    good = tmp_path / 'good.yaml'
    good.write_text('/**:\n  ros__parameters:\n    diagnostics_period: 0.5\n')
    assert options({**base, 'log_level': 'DEBUG', 'autostart': 'false',
                    'use_composition': 'true', 'use_sim_time': 'true',
                    'discovery_range': 'subnet', 'params_file': str(good),
                    'startup_timeout': '300'}) == {
        'use_sim_time': True, 'params_file': str(good), 'log_level': 'debug',
        'autostart': False, 'use_composition': True, 'discovery_range': 'SUBNET',
        'startup_timeout': 300.0}
    # discovery:= as --discovery, over discovery_range:=
    from coord_ros.launching import discovery_env
    assert discovery_env(base) == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    assert discovery_env({**base, 'discovery': 'server:10.1.0.1:11811'}) == {
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DISCOVERY_SERVER': '10.1.0.1:11811'}
    with pytest.raises(CoordError, match='^discovery:=planet: one of localhost'):
        discovery_env({**base, 'discovery': 'planet'})
    # every process a launch starts: exit 0 when launch stops it, and end with the launch
    # (this process: the one ros2 launch runs a launch file in)
    import os
    from coord_ros.launching import process_env
    assert process_env(base) == {'COORD_ROS_SIGNAL_EXIT': 'zero',
                                 'COORD_ROS_STOP_WITH_PARENT': str(os.getpid()),
                                 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def test_an_earlier_run_is_not_overwritten_without_being_asked(tmp_path):
    """``coord sim --out`` into a folder holding an earlier run: one line, exit 2, the run
    untouched; ``--overwrite`` replaces it. A bag folder is never written into."""
    out = tmp_path / 'run'
    code, _, err, _ = coord('sim', THREE, '--out', out, '--duration', '0.2', '--no-progress')
    assert code == 0, err
    before = (out / 'summary.json').read_text()
    code, _, err, took = coord('sim', THREE, '--out', out, '--duration', '0.4',
                               '--no-progress')
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and 'holds' in lines[0] and '--overwrite' in lines[0]
    assert (out / 'summary.json').read_text() == before and took < 10
    code, _, err, _ = coord('sim', THREE, '--out', out, '--duration', '0.4', '--no-progress',
                            '--overwrite')
    assert code == 0, err
    assert json.loads((out / 'summary.json').read_text())['steps'] == 41
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    code, _, err, _ = coord('sim', THREE, '--out', bag, '--overwrite', '--no-progress')
    assert code == 2 and 'is a rosbag2 bag' in err, err
    params = tmp_path / 'p.yaml'
    params.write_text('keep me')
    code, _, err, _ = coord('params', THREE, '--out', params)
    assert code == 2 and 'exists' in err and params.read_text() == 'keep me', err


def test_plot_overwrite_leaves_only_the_new_figures(tmp_path):
    out, figures = tmp_path / 'run', tmp_path / 'figures'
    assert coord('sim', THREE, '--out', out, '--duration', '0.2', '--no-progress')[0] == 0
    figures.mkdir()
    (figures / 'stale_from_before.png').write_bytes(b'old')
    code, _, err, _ = coord('plot', out, '--out', figures)
    assert code == 2 and 'stale_from_before.png' in err, err
    code, _, err, _ = coord('plot', out, '--out', figures, '--overwrite')
    assert code == 0, err
    names = {p.name for p in figures.glob('*.png')}
    assert names and 'stale_from_before.png' not in names
