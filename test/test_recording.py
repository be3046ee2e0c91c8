"""Recording a run: every row, or each pair family as what users read of it, decimated or
not, as CSV or npz: the compact recording gives what the full one gives (the closest pair,
the largest violation, the active rows, each pair's closest approach), read back by the plot
and the summary."""
import json

import numpy as np
import pytest
import yaml

from coord_ros.cli import main
from coord_ros.core.recording import family_stats, RowRecorder
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate
from coord_ros.swarms import antipodal_swap, grid
from coord_ros.timeseries import read_run, write_run


def _swap(n=16, duration=9.0):
    return parse_scenario(antipodal_swap(n, 'mixed', duration=duration, dt=0.05), 'swap')


def test_the_family_reduction_is_the_largest_row_and_the_active_count():
    family = np.array([0, 0, 1, 1, 1, 0])
    rows = np.array([10, 11, 12, 13, 14, 15])
    values = np.array([-0.5, 0.2, -1e-9, np.nan, -3.0, 0.1])
    best, arg, active = family_stats(family, rows, values, 3, 1e-6)
    np.testing.assert_array_equal(best, [0.2, -1e-9, -np.inf])
    np.testing.assert_array_equal(arg, [11, 12, -1])
    np.testing.assert_array_equal(active, [2, 1, 0])


def test_families_equal_every_row_on_states_with_violations_and_contacts():
    """The two recorders fed the same states, among them two vehicles inside each other's
    separation and pairs just touching: per step the same largest row, pair, active count,
    equality and inequality extremes; per row the same peak wherever the compact one looked,
    and wherever it did not the full peak is below the bind radius's value."""
    scenario = parse_scenario(grid(40, 'mixed', spacing=0.8), 'grid')
    task, options = scenario.task, scenario.options
    tol = options.active_tol + options.margin
    full = RowRecorder(task, options, tol, 'all')
    compact = RowRecorder(task, options, tol, 'families')
    assert compact.mode == 'families' and compact.families.names == ('sep',)
    rng = np.random.default_rng(3)
    P0 = task.initial_state()
    xs = [task.state_slices[v].start for v in task.ids]
    for k in range(25):
        P = P0 + rng.normal(scale=0.15, size=P0.size)
        if k % 5 == 0:                    # vehicle 1 onto vehicle 0: a violated pair
            P[xs[1]:xs[1] + 2] = P[xs[0]:xs[0] + 2] + [0.1, 0.0]
        if k % 5 == 1:                    # vehicle 3 at exactly r from vehicle 2: active
            P[xs[3]:xs[3] + 2] = P[xs[2]:xs[2] + 2] + [0.3, 0.0]
        V = rng.normal(size=P0.size)
        a, b = full.step(P, V, 0.05 * k), compact.step(P, V, 0.05 * k)
        (fb, fr, fa), (cb, cr, ca) = a[2], b[2]
        np.testing.assert_allclose(cb, fb, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(cr, fr)
        np.testing.assert_array_equal(ca, fa)
        assert b[3] == pytest.approx(a[3], abs=1e-15)
        assert b[4] == pytest.approx(a[4], abs=1e-15)
        if k % 5 == 0:
            assert a[4] > 0.039 and b[4] > 0.039         # the violation is seen
    np.testing.assert_allclose(compact.family_peak, full.family_peak, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(compact.family_peak_row, full.family_peak_row)
    seen = np.isfinite(compact.peak)
    assert 0 < seen.sum() < seen.size // 2               # far pairs never looked at
    np.testing.assert_allclose(compact.peak[seen], full.peak[seen], rtol=0, atol=1e-15)
    R = compact.layout._near[3].max_reach                # never within the bind radius
    assert np.all(full.peak[~seen] <= 0.5 * (0.3 ** 2 - R ** 2) + 1e-12)


def test_a_run_recorded_by_family_summarises_and_plots_as_the_full_one(tmp_path):
    """The swap of 16 recorded with every row and by family: the same trajectory, the same
    summary (closest pair and its distance, largest violation, margins, status residuals),
    the family's closest pair at every step equal to the largest of the recorded rows; written
    as npz, read back, plotted with an animation."""
    scenario = _swap()
    rows_all = simulate(scenario, rows='all')
    fams = simulate(scenario, rows='families')
    np.testing.assert_array_equal(fams.states, rows_all.states)
    sa = rows_all.summary(scenario.task.constraints, scenario)
    sf = fams.summary(scenario.task.constraints, scenario)
    assert sf['min_separation'] == sa['min_separation']
    assert sf['max_violation'] == sa['max_violation']
    assert sf['families'] == sa['families']
    assert sf['status_residuals'] == sa['status_residuals']
    assert len(sa['constraints']) == 120 and sf['constraints'] == []
    sep = [j for j, n in enumerate(rows_all.row_names) if n.startswith('sep_')]
    full_best = rows_all.values[:, sep].max(axis=1)
    np.testing.assert_allclose(fams.family_best[:, 0], full_best, rtol=0, atol=1e-15)
    owner = [rows_all.row_names[sep[j]] for j in rows_all.values[:, sep].argmax(axis=1)]
    assert [fams.row_names[r] for r in fams.family_row[:, 0]] == owner
    write_run(tmp_path / 'fam', fams, scenario)
    assert (tmp_path / 'fam' / 'timeseries.npz').is_file()
    assert not (tmp_path / 'fam' / 'timeseries.csv').exists()
    run = read_run(tmp_path / 'fam')
    np.testing.assert_array_equal(run['u1.x'], fams.states[:, scenario.task.variables.index(
        'u1.x')])
    assert list(run['family:sep.pair']) == owner
    d = run['family:sep.min_distance']
    assert np.nanmin(d) == pytest.approx(sa['min_separation']['distance'], abs=1e-12)
    assert run.row_peak[sa['min_separation']['constraint']] == pytest.approx(
        max(v for k, v in run.row_peak.items()), abs=0)
    from coord_ros import plotting
    paths = plotting.plot_run(run, tmp_path / 'figs')
    names = {p.name for p in paths}
    assert {'separation.png', 'margins.png', 'trajectories.png'} <= names
    gif = plotting.animate_run(run, scenario, tmp_path / 'figs', frames=12)
    from PIL import Image
    with Image.open(gif) as im:
        assert im.format in ('GIF', 'MPEG') and getattr(im, 'n_frames', 12) == 12
    # the CSV of the same recording holds the same columns
    write_run(tmp_path / 'csv', fams, scenario, fmt='csv')
    again = read_run(tmp_path / 'csv')
    assert set(again.columns) == set(run.columns)
    np.testing.assert_array_equal(again['family:sep.g'], run['family:sep.g'])


def test_recording_every_kth_step_keeps_the_summary_of_every_step(tmp_path, capsys):
    """``--record-every 4``: steps 0, 4, 8, ... and the last are written; the summary still
    counts every step and has the same largest violation and closest pair."""
    doc = antipodal_swap(8, 'mixed', duration=4.05, dt=0.05)
    path = tmp_path / 'swap.yaml'
    path.write_text(yaml.safe_dump(doc))
    for every in (1, 4):
        code = main(['sim', str(path), '--out', str(tmp_path / f'e{every}'), '--no-progress',
                     '--record-every', str(every)])
        assert code in (0, 1)
    capsys.readouterr()
    one, four = (read_run(tmp_path / f'e{k}') for k in (1, 4))
    assert len(one['t']) == 82
    np.testing.assert_allclose(four['t'], np.r_[one['t'][::4], one['t'][-1]])
    np.testing.assert_array_equal(four['u1.x'], np.r_[one['u1.x'][::4], one['u1.x'][-1]])
    for key in ('steps', 'feasible_steps', 'max_violation', 'min_separation', 'status_counts'):
        assert four.summary[key] == one.summary[key], key
    assert four.summary['recording'] == {'rows': 'all', 'every': 4, 'recorded_steps': 22}
    code = main(['sim', str(path), '--out', str(tmp_path / 'bad'), '--record-every', '0'])
    assert code == 2 and 'record-every' in capsys.readouterr().err


def test_a_fleet_is_drawn_by_model_with_the_spread_to_goal(tmp_path):
    """Thirty vehicles of two models: one legend entry per model in the paths, the distance
    to goal as a spread with the count arrived, the separation as the family's closest."""
    import matplotlib
    matplotlib.use('Agg')
    from coord_ros import plotting
    scenario = parse_scenario(grid(30, 'mixed', duration=2.0), 'grid')
    write_run(tmp_path / 'run', simulate(scenario), scenario)
    seen = []
    real_save = plotting._save
    plotting._save = lambda fig, path: (seen.append((path.name, fig)), real_save(fig, path))[1]
    try:
        plotting.plot_run(read_run(tmp_path / 'run'), tmp_path / 'figs')
    finally:
        plotting._save = real_save
    figs = dict(seen)
    labels = figs['trajectories.png'].axes[0].get_legend_handles_labels()[1]
    assert labels == ['single_integrator (15)', 'unicycle (15)']
    goal_labels = [t.get_text() for t in figs['goals.png'].axes[0].get_legend().get_texts()]
    assert 'median' in goal_labels and 'within tolerance (of 30)' in goal_labels
    sep = figs['separation.png'].axes[0].get_legend_handles_labels()[1]
    assert sep[0] == 'sep: closest of 435 pairs'
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['families'][0]['rows'] == 435


def test_obstacle_families_recorded_by_family_equal_every_row():
    """``doorway_two``'s obstacle lines (``vehicle: all`` against a wall and a pillar):
    recorded by family, each family's largest row at every step and its summary entry equal
    those of the recording of every row."""
    from coord_ros.paths import load
    scenario = load('doorway_two')
    full = simulate(scenario, duration=6.0, rows='all')
    fams = simulate(scenario, duration=6.0, rows='families')
    assert fams.families.names == full.families.names and len(fams.families.names) >= 2
    np.testing.assert_array_equal(fams.family_best, full.family_best)
    np.testing.assert_array_equal(fams.family_row, full.family_row)
    sf = fams.summary(scenario.task.constraints, scenario)
    sa = full.summary(scenario.task.constraints, scenario)
    assert sf['families'] == sa['families'] and sf['max_violation'] == sa['max_violation']


def test_texts_are_stored_as_utf8_and_read_back_as_written(tmp_path):
    """The ``.npz`` keeps texts as UTF-8 bytes (a quarter of numpy's text): ASCII and not,
    a run directory's names and statuses come back as the strings written."""
    from coord_ros.timeseries import decoded, utf8
    words = ['optimal', '', 'sep_vé_b', 'обход_u1_u2', 'failed']
    raw = utf8(words)
    assert raw.dtype.kind == 'S'
    assert decoded(raw).tolist() == words
    grid = np.array([words[:2], words[2:4]])
    assert decoded(utf8(grid.ravel().tolist()).reshape(2, 2)).tolist() == grid.tolist()
    doc = antipodal_swap(4, 'mixed', duration=0.5, dt=0.05)
    for k, v in enumerate(doc['vehicles']):
        v['id'] = f'vé{k}'
    scenario = parse_scenario(doc)
    rec = simulate(scenario, rows='families')
    write_run(tmp_path / 'run', rec, scenario)
    run = read_run(tmp_path / 'run')
    assert list(run['vé0.status']) == ['optimal'] * rec.recorded
    assert set(run.row_peak) == set(rec.row_names)
    pair = [p for p in run['family:sep.pair'] if p]
    assert pair and all(p in rec.row_names for p in pair)


def test_goal_report_and_nominal_deviation_follow_their_per_vehicle_definitions():
    from coord_ros.core.progress import goal_report, nominal_deviation
    doc = {'name': 'three', 'graph': 'undirected', 'dt': 0.1, 'duration': 0.4,
           'vehicles': [
               {'id': 'a', 'model': 'unicycle', 'initial': [0.0, 0.0, 0.0],
                'nominal': {'goal': [1.0, 0.0]}, 'limits': {'v': [-1, 1], 'omega': [-1, 1]}},
               {'id': 'c', 'model': 'constant_speed', 'speed': 1.0,
                'initial': [0.0, 3.0, 0.0], 'nominal': {'omega': '0.0'},
                'limits': {'omega': [-1, 1]}},
               {'id': 'b', 'model': 'single_integrator', 'initial': [5.0, 5.0],
                'nominal': {'goal': [5.0, 5.0]}},
               {'id': 'd', 'model': 'single_integrator', 'initial': [9.0, 0.0],
                'nominal': {'goal': [0.0, 0.0]}}],
           'constraints': [{'type': 'separation', 'between': 'all', 'distance': 0.1}]}
    task = parse_scenario(doc, 'three').task
    t = np.arange(5) * 0.1
    X = np.tile(task.initial_state(), (5, 1))
    ax, bx, dx = (task.state_slices[v].start for v in 'abd')
    X[:, ax] = [0.0, 1.0, 0.5, 1.0, 1.01]      # arrives, leaves, back from t = 0.3
    X[:, dx] = [9.0, 5.0, 0.0, 0.0, 1.0]       # arrived, then left: not reached at the end
    report = goal_report(task, t, X, tolerance=0.05)
    assert report['total'] == 3 and report['reached'] == 2
    assert report['vehicles']['a'] == {'reached': True, 'time_reached': t[3],
                                       'final_distance': pytest.approx(0.01)}
    assert report['vehicles']['b'] == {'reached': True, 'time_reached': 0.0,
                                       'final_distance': 0.0}
    assert report['vehicles']['d'] == {'reached': False, 'time_reached': None,
                                       'final_distance': 1.0}
    assert report['last_time_reached'] == t[3]
    empty = goal_report(task, t[:0], X[:0])
    assert empty['reached'] == 0 and empty['vehicles']['a']['final_distance'] is None
    # inputs of widths 2, 1, 2, 2; one vehicle's nominal not finite at one step: left out
    rng = np.random.default_rng(3)
    U = rng.normal(size=(5, task.n_inputs))
    N = rng.normal(size=(5, task.n_inputs))
    N[2, task.input_slices['b'].start] = np.nan
    dev = nominal_deviation(task, U, N)
    assert sorted(dev) == ['a', 'c', 'd']
    for vid, entry in dev.items():
        gap = np.linalg.norm(U[:, task.input_slices[vid]] - N[:, task.input_slices[vid]],
                             axis=1)
        assert entry['mean'] == pytest.approx(gap.mean(), rel=1e-12)
        assert entry['max'] == pytest.approx(gap.max(), rel=1e-12)
    assert nominal_deviation(task, U[:0], N[:0]) == {}


@pytest.mark.parametrize('k', [0, 1, 7])
def test_npz_members_streamed_in_chunks_load_as_the_joined_arrays(tmp_path, monkeypatch, k):
    import zipfile
    from coord_ros import timeseries
    monkeypatch.setattr(timeseries, 'CHUNK_BYTES', 100)     # 1-3 rows a chunk, a short last
    rng = np.random.default_rng(k)
    numbers = [rng.normal(size=(k, 3)), np.zeros((k, 0)), rng.normal(size=(k, 5))]
    texts = [np.array([[b'ab'] * 2] * k, dtype='S2').reshape(k, 2),
             np.array([[b'longer text']] * k, dtype='S11').reshape(k, 1)]
    with zipfile.ZipFile(tmp_path / 'x.npz', 'w') as zf:
        timeseries.npz_member(zf, 'numbers', timeseries.side_by_side(numbers, k, float))
        timeseries.npz_member(zf, 'texts', timeseries.side_by_side(texts, k))
        timeseries.npz_member(zf, 'names', timeseries.utf8(['a', 'b', 'c']))
    with np.load(tmp_path / 'x.npz') as data:
        np.testing.assert_array_equal(data['numbers'], np.concatenate(numbers, axis=1))
        assert data['numbers'].shape == (k, 8) and data['numbers'].dtype == float
        np.testing.assert_array_equal(data['texts'], np.concatenate(texts, axis=1))
        assert data['texts'].dtype == np.dtype('S11')
        assert data['names'].tolist() == [b'a', b'b', b'c']


def test_each_steps_status_and_the_last_reason_per_vehicle_are_recorded():
    """The recording keeps every vehicle's status code at every step and, per vehicle not
    optimal at some step, the reason of the last such step with its time."""
    from coord_ros.core.simulation import Simulator, STATUSES
    sc = _swap(16, duration=0.5)
    sim = Simulator.from_scenario(sc)
    control = sim.controller.control
    ids = sc.task.ids
    odd = {(2, 3): 'relaxed', (4, 7): 'failed', (5, 3): 'degraded'}    # (step, vehicle)

    def marked(P, t, nominal=None):
        step = control(P, t, nominal)
        k = int(round(t / sc.dt))
        status = list(step.status)
        reasons = dict(step.reasons)
        for (at, v), s in odd.items():
            if at == k:
                status[v], reasons[ids[v]] = s, f'{s} at step {k}'
        return step._replace(status=tuple(status), reasons=reasons)
    sim.controller.control = marked
    rec = sim.run(8)
    expected = np.zeros((9, len(ids)), dtype=np.int8)
    for (at, v), s in odd.items():
        expected[at, v] = STATUSES.index(s)
    np.testing.assert_array_equal(rec.status, expected)
    assert rec.reasons == {ids[3]: 't=0.250: degraded at step 5',
                           ids[7]: 't=0.200: failed at step 4'}
