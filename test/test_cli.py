"""The coord CLI: exit codes, the JSON shape, run directories, figures, bad input."""
import json
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from coord_ros.cli import main

ROOT = Path(__file__).parents[1]
SCEN = ROOT / 'config' / 'scenarios'


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize('name', ['two_unicycles', 'three_unicycles_leader_follower'])
def test_check_json_shape(capsys, name):
    code, out, _ = run_cli(capsys, 'check', SCEN / f'{name}.yaml', '--json')
    assert code == 0
    report = json.loads(out)
    for key in ('feasible', 'variables', 'state', 'particular_solution', 'null_space',
                'active', 'conflict'):
        assert key in report
    assert report['feasible'] is True and report['conflict'] == []
    n = len(report['variables'])
    assert len(report['state']) == n and len(report['particular_solution']) == n
    assert all(len(k) == n for k in report['null_space'])
    assert report['variables'][:3] == [f'{report["variables"][0].split(".")[0]}.{s}'
                                       for s in ('x', 'y', 'theta')]


def test_check_infeasible_exits_1_and_names_the_conflict(capsys, tmp_path):
    doc = {
        'graph': 'leader_follower', 'dt': 0.01, 'duration': 1.0,
        'vehicles': [
            {'id': 'lead', 'model': 'unicycle', 'initial': [0, 0, 0],
             'reference': {'v': '3', 'omega': '0'}},
            {'id': 'slow', 'model': 'constant_speed', 'speed': 1.0, 'leader': 'lead',
             'initial': [-2, 0, 0]},
        ],
        'constraints': [{'type': 'distance_band', 'name': 'band', 'between': ['lead', 'slow'],
                         'lower': 1, 'upper': 2}],
    }
    path = tmp_path / 'chase.yaml'
    path.write_text(yaml.safe_dump(doc))
    code, out, _ = run_cli(capsys, 'check', path, '--json')
    report = json.loads(out)
    assert code == 1 and report['feasible'] is False
    assert 'band.upper' in report['conflict']
    code, out, _ = run_cli(capsys, 'check', path)
    assert code == 1 and 'INFEASIBLE' in out and 'band.upper' in out


def limited_chase(tmp_path, graph='leader_follower'):
    """A follower limited to 0.5 m/s behind a leader driving away at 1 m/s, with the band's
    upper bound active: only the limit forbids a motion."""
    lead = {'id': 'lead', 'model': 'unicycle', 'initial': [0, 0, 0]}
    fol = {'id': 'fol', 'model': 'unicycle', 'initial': [-2, 0, 0],
           'limits': {'v': [-0.5, 0.5], 'omega': [-2, 2]}}
    if graph == 'leader_follower':
        lead['reference'] = {'v': '1', 'omega': '0'}
        fol['leader'] = 'lead'
    else:
        lead['limits'] = {'v': [1.0, 1.0], 'omega': [0, 0]}
    doc = {'graph': graph, 'dt': 0.01, 'duration': 1.0, 'vehicles': [lead, fol],
           'constraints': [{'type': 'distance_band', 'name': 'band', 'between': ['lead', 'fol'],
                            'lower': 1, 'upper': 2}]}
    path = tmp_path / f'limited_{graph}.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize('graph', ['leader_follower', 'undirected'])
def test_check_decides_within_the_input_limits(capsys, tmp_path, graph):
    path = limited_chase(tmp_path, graph)
    code, out, _ = run_cli(capsys, 'check', path, '--json')
    report = json.loads(out)
    assert code == 1 and report['feasible'] is False and report['limits'] is True
    assert report['feasible_without_limits'] is True
    assert 'band.upper' in report['conflict'] and 'fol.v <= 0.5' in report['conflict']
    code, out, _ = run_cli(capsys, 'check', path)
    assert 'only because of the input limits' in out and 'fol.v <= 0.5' in out
    code, out, _ = run_cli(capsys, 'check', path, '--json', '--no-limits')
    report = json.loads(out)
    assert code == 0 and report['feasible'] is True and report['limits'] is False


def test_check_human_output_explains(capsys):
    code, out, _ = run_cli(capsys, 'check', SCEN / 'unicycle_car.yaml')
    assert code == 0
    assert 'FEASIBLE' in out and 'rank' in out and 'null space dimension' in out


def test_sim_writes_summary_and_timeseries_then_plot(capsys, tmp_path):
    out_dir = tmp_path / 'run'
    code, out, _ = run_cli(capsys, 'sim', SCEN / 'three_unicycles_leader_follower.yaml',
                           '--out', out_dir, '--duration', 2.0, '--no-progress')
    assert code == 0
    summary = json.loads((out_dir / 'summary.json').read_text())
    assert summary['steps'] == 201 and summary['feasible_steps'] == 201
    assert summary['max_violation'] <= 1e-9
    names = {c['name'] for c in summary['constraints']}
    assert {'band_1', 'band_2', 'view_1', 'view_2', 'leader_reference'} <= names
    assert all({'name', 'kind', 'max_violation'} <= set(c) for c in summary['constraints'])
    header = (out_dir / 'timeseries.csv').read_text().splitlines()[0].split(',')
    assert header[0] == 't' and 'leader.x' in header and 'value:band_1.upper' in header
    fig_dir = tmp_path / 'fig'
    code, out, _ = run_cli(capsys, 'plot', out_dir, '--out', fig_dir)
    assert code == 0
    pngs = sorted(p.name for p in fig_dir.glob('*.png'))
    assert {'trajectories.png', 'distances.png', 'visibility.png', 'references.png'} <= set(pngs)
    for p in fig_dir.glob('*.png'):
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 5000


def test_a_run_keeps_the_scenario_file_as_written_or_as_changed(capsys, tmp_path):
    """``scenario.yaml`` of a run is the file's own text (its comments too) when the run
    changed nothing; given another ``--duration`` it is the document with that duration,
    and either reads back as the scenario run."""
    from coord_ros.core.scenario import read_yaml
    path = tmp_path / 'two.yaml'
    text = ('# two unicycles, as a user wrote them\n'
            + (SCEN / 'two_unicycles.yaml').read_text())
    path.write_text(text)
    doc = read_yaml(text)
    same = dict(doc, duration=float(doc.get('duration', 1.0)))
    path.write_text(text if 'duration' in doc
                    else text + f'duration: {same["duration"]}\n')
    text = path.read_text()
    code, _, _ = run_cli(capsys, 'sim', path, '--out', tmp_path / 'a', '--no-progress',
                         '--duration', same['duration'])
    assert code in (0, 1) and (tmp_path / 'a' / 'scenario.yaml').read_text() == text
    code, _, _ = run_cli(capsys, 'sim', path, '--out', tmp_path / 'b', '--no-progress',
                         '--duration', 0.5)
    kept = (tmp_path / 'b' / 'scenario.yaml').read_text()
    assert kept != text and '# two unicycles' not in kept
    assert read_yaml(kept) == dict(read_yaml(text), duration=0.5, dt=read_yaml(kept)['dt'])


def test_the_scenario_a_bringup_keeps_is_the_one_it_runs():
    """What ``coord bringup`` writes into its bag (and ``coord sim`` into its run): the
    scenario itself when nothing changed; with ``--duration`` and ``--distributed`` the
    document with that duration and ``controller.distributed``, read back as the scenario
    run; a bad duration is one line."""
    from coord_ros.cli import _as_run
    from coord_ros.core.errors import CoordError
    from coord_ros.core.scenario import load_scenario, parse_scenario
    scenario = load_scenario(SCEN / 'swap_twenty.yaml')
    same = _as_run(scenario)
    assert same.raw is scenario.raw and same.document() == scenario.document()
    run = _as_run(scenario, None, 3.0, {'distributed': True})
    back = parse_scenario(yaml.safe_load(run.document()))
    assert back.duration == 3.0 and back.options.distributed
    assert not scenario.options.distributed and scenario.duration != 3.0
    with pytest.raises(CoordError, match=r'^--duration must be a positive number, got -1$'):
        _as_run(scenario, None, -1.0)


def test_bad_scenario_message_names_file_and_key(capsys, tmp_path):
    path = tmp_path / 'bad.yaml'
    doc = yaml.safe_load((SCEN / 'two_unicycles.yaml').read_text())
    doc['vehicles'][1]['modle'] = doc['vehicles'][1].pop('model')
    path.write_text(yaml.safe_dump(doc))
    code, out, err = run_cli(capsys, 'check', path)
    assert code == 2 and out == ''
    assert str(path) in err and 'vehicles[1].modle' in err and "did you mean 'model'" in err
    assert 'Traceback' not in err


def test_missing_file_and_bad_run_dir(capsys, tmp_path):
    code, _, err = run_cli(capsys, 'check', tmp_path / 'nope.yaml')
    assert code == 2 and 'no such file' in err
    code, _, err = run_cli(capsys, 'plot', tmp_path, '--out', tmp_path / 'f')
    assert code == 2 and 'neither a run directory' in err


def test_python_dash_m_entry_point():
    proc = subprocess.run([sys.executable, '-m', 'coord_ros', 'check',
                           str(SCEN / 'two_unicycles.yaml'), '--json'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)['feasible'] is True


def test_a_degraded_run_prints_the_residual_beside_the_status(capsys, tmp_path):
    """Summaries a user can trust: a unicycle formation without a heading
    equality starting misaligned is degraded; the summary says how large the residual was."""
    import yaml
    scen = tmp_path / 'formation.yaml'
    scen.write_text(yaml.safe_dump({
        'name': 'formation_without_heading', 'graph': 'leader_follower', 'dt': 0.01,
        'duration': 1.0, 'vehicles': [
            {'id': 'lead', 'model': 'unicycle', 'initial': [0, 0, 0],
             'reference': {'v': '1.0', 'omega': '1.0'}},
            {'id': 'wing', 'model': 'unicycle', 'leader': 'lead', 'initial': [-1, 0, 0.5]}],
        'constraints': [{'type': 'relative_position', 'name': 'formation',
                         'between': ['lead', 'wing'], 'offset': [1.0, 0.0]}]}))
    code, out, _ = run_cli(capsys, 'sim', scen, '--out', tmp_path / 'run', '--no-progress')
    assert code == 1
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    w = summary['status_residuals']['degraded']
    assert w['steps'] == summary['status_counts']['degraded'] > 0
    assert 0 < w['max_equality_residual'] <= summary['max_violation']
    assert f"degraded: {w['steps']} steps" in out and 'equality residual' in out


def test_figures_show_every_row_distinctly_with_units_and_the_scenario(tmp_path):
    """Figures that show everything: 13+ margin rows each in their own
    colour and style, an equality-residual figure, titles naming the scenario, the sweep's
    whole sampled box."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from coord_ros import plotting
    from coord_ros.core.scenario import load_scenario
    from coord_ros.core.simulation import simulate
    from coord_ros.sweep import _plot, Range
    from coord_ros.timeseries import read_run, write_run
    assert len({plotting._style(k) for k in range(40)}) == 40
    scenario = load_scenario(SCEN / 'tree_twelve.yaml')
    write_run(tmp_path / 'run', simulate(scenario, duration=0.5), scenario)
    seen = []
    real_save = plotting._save
    plotting._save = lambda fig, path: (seen.append(fig), real_save(fig, path))[1]
    try:
        paths = plotting.plot_run(read_run(tmp_path / 'run'), tmp_path / 'figs')
    finally:
        plotting._save = real_save
    assert {p.name for p in paths} >= {'margins.png', 'equalities.png', 'trajectories.png'}
    for fig in seen:
        titles = [ax.get_title() for ax in fig.axes] + [
            fig._suptitle.get_text() if fig._suptitle else '']
        assert any(t.startswith('tree_twelve:') for t in titles), titles
        for ax in fig.axes:
            if ax.get_xlabel():
                assert '[' in ax.get_xlabel(), ax.get_xlabel()
    margins = next(f for f in seen if 'inequality rows' in f.axes[0].get_title())
    lines = [ln for ln in margins.axes[0].get_lines() if ln.get_label()[0] != '_']
    assert len(lines) >= 13
    assert len({(ln.get_color(), ln.get_linestyle()) for ln in lines}) == len(lines)
    # the sweep's figure spans the sampled box even where no sample fell
    ranges = [Range('u1', 'x', -3.0, 1.0, 0), Range('u1', 'y', 0.0, 2.0, 1)]
    rows = [{'u1.x': -1.0, 'u1.y': 1.0, 'viable': True, 'start_ok': True}]
    shown = []
    real_close = plt.close
    plt.close = lambda fig=None: (shown.append(fig), real_close(fig))[1]
    try:
        _plot(tmp_path / 'viable.png', ranges, rows, 'box')
    finally:
        plt.close = real_close
    ax = shown[0].axes[0]
    assert ax.get_xlim()[0] < -3.0 and ax.get_xlim()[1] > 1.0
    assert ax.get_ylim()[0] < 0.0 and ax.get_ylim()[1] > 2.0


def test_sim_distributed_runs_every_vehicle_on_its_own_and_judges_the_run(capsys, tmp_path):
    """``coord sim --distributed``: the swap of 20 keeps every pair apart; in its own 16 s no
    vehicle is home yet (the distributed filter is slower), which is a failed run (exit 1,
    'goals: 0 of 20'); given 25 s every goal is reached (exit 0). A tree is refused with one
    line (exit 2)."""
    out_dir = tmp_path / 'short'
    code, out, _ = run_cli(capsys, 'sim', 'swap_twenty', '--out', out_dir, '--distributed',
                           '--no-progress')
    assert code == 1 and 'goals: 0 of 20 reached' in out, out
    summary = json.loads((out_dir / 'summary.json').read_text())
    assert summary['max_violation'] <= 0.0
    assert yaml.safe_load((out_dir / 'scenario.yaml').read_text())['controller']['distributed']
    code, out, _ = run_cli(capsys, 'sim', 'swap_twenty', '--out', tmp_path / 'long',
                           '--distributed', '--duration', 25, '--no-progress')
    assert code == 0 and 'goals: 20 of 20 reached' in out, out
    code, out, err = run_cli(capsys, 'sim', 'three_unicycles_leader_follower', '--out',
                             tmp_path / 'tree', '--distributed', '--no-progress')
    assert code == 2 and 'leader-follower tree' in err and 'Traceback' not in err


def test_check_of_a_large_fleet_summarises_families(capsys, tmp_path):
    """A grid of 200 vehicles with separation between all 19,900 pairs, two of them placed
    close enough to bind: the report says FEASIBLE, names the family's active rows by count
    instead of printing 500 state values, and the JSON carries the null space's dimension
    (rank + dimension = the states) without its 200,000-number basis."""
    from coord_ros.swarms import grid
    doc = grid(200, 'mixed', spacing=1.0)
    doc['vehicles'][1]['initial'][:2] = [doc['vehicles'][0]['initial'][0] + 0.3,
                                         doc['vehicles'][0]['initial'][1]]
    path = tmp_path / 'grid.yaml'
    path.write_text(yaml.safe_dump(doc))
    code, out, _ = run_cli(capsys, 'check', path, '--json')
    report = json.loads(out)
    assert code == 0 and report['feasible'] is True
    n = len(report['variables'])
    assert report['null_space'] is None and report['vehicles']['all vehicles']['null_space'] \
        is None
    assert report['rank'] + report['null_space_dimension'] == n
    assert report['active'] == ['sep_s0_u1']
    assert report['families'] == {'sep': {'rows': 200 * 199 // 2, 'active': 1}}
    code, out, _ = run_cli(capsys, 'check', path)
    assert code == 0 and 'FEASIBLE' in out and f'state P: {n} values' in out
    assert len(out.splitlines()) < 10


def test_a_progress_bar_shows_on_a_terminal_alone(tmp_path):
    """``coord sim`` draws its bar where stderr is a terminal (a pseudo-terminal here) and
    nowhere else: without one, or with ``--no-progress``, it runs without importing tqdm,
    and the run is the same."""
    import fcntl
    import os
    import pty
    import struct
    import termios
    import threading
    code = ('import sys; from coord_ros.cli import main\n'
            'try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n'
            'print("tqdm" in sys.modules, flush=True)')
    scen = str(SCEN / 'three_unicycles_leader_follower.yaml')
    summaries = []
    for k, (extra, terminal) in enumerate(((['--no-progress'], False), ([], False),
                                           ([], True))):
        argv = [sys.executable, '-c', code, 'sim', scen, '--out', str(tmp_path / f'r{k}'),
                '--duration', '1', *extra]
        if terminal:
            # the terminal is read while the run writes: Linux drops what is left unread
            # once the last writer closes it
            leader, follower = pty.openpty()
            fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack('HHHH', 24, 100, 0, 0))
            chunks = []

            def read():
                while True:
                    try:
                        chunk = os.read(leader, 65536)
                    except OSError:
                        return
                    if not chunk:
                        return
                    chunks.append(chunk)
            reader = threading.Thread(target=read, daemon=True)
            reader.start()
            proc = subprocess.run(argv, stdout=subprocess.PIPE, stderr=follower, text=True,
                                  timeout=120)
            os.close(follower)
            reader.join(10)
            os.close(leader)
            err = b''.join(chunks).decode(errors='replace')
        else:
            proc = subprocess.run(argv, capture_output=True, text=True, timeout=120)
            err = proc.stderr
        assert proc.returncode == 0, err
        imported = proc.stdout.strip().splitlines()[-1]
        assert imported == str(terminal), (extra, terminal, err)
        assert ('step/s' in err or 's/step' in err) == terminal, err
        summary = json.loads((tmp_path / f'r{k}' / 'summary.json').read_text())
        summaries.append({key: v for key, v in summary.items() if key != 'wall_time_s'})
    assert summaries[0] == summaries[1] == summaries[2]
