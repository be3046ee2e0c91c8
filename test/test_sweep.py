"""coord sweep: sampled initial states, in a process pool and on a Dask cluster."""
import csv
import json
from pathlib import Path

import pytest

from coord_ros.cli import main
from coord_ros.core.errors import CoordError, ScenarioError
from coord_ros.core.scenario import load_scenario
from coord_ros.sweep import parse_range, sweep

SCEN = Path(__file__).parents[1] / 'config' / 'scenarios'
THREE = SCEN / 'three_unicycles_leader_follower.yaml'
VARY = ['follower1.x=-2.2:-0.8', 'follower1.y=-0.6:0.6', 'follower1.theta=-0.8:0.8']


def same(a, b):
    """Row lists equal, NaN equal to NaN (JSON writes both as NaN)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_sweep_writes_a_table_and_the_viable_set_plot(tmp_path, capsys):
    out = tmp_path / 'sweep'
    args = ['sweep', str(THREE), '--samples', '12', '--jobs', '2', '--duration', '2',
            '--out', str(out), '--no-progress']
    for v in VARY:
        args += ['--vary', v]
    assert main(args) == 0
    rows = list(csv.DictReader(open(out / 'sweep.csv')))
    assert len(rows) == 12
    summary = json.loads((out / 'sweep.json').read_text())
    assert summary['samples'] == 12
    assert summary['viable'] == sum(r['viable'] == 'True' for r in rows)
    assert 0 < summary['start_ok'] <= 12
    for r in rows:
        if r['start_ok'] == 'False':
            assert 'initial state violates' in r['reason']
        assert -2.2 <= float(r['follower1.x']) <= -0.8
    assert (out / 'viable_set.png').stat().st_size > 5000


def test_pool_and_serial_runs_agree():
    raw = load_scenario(THREE).raw
    ranges = [parse_range(v) for v in VARY]
    serial = sweep(raw, ranges, 6, jobs=1, seed=3, duration=1.0)
    pooled = sweep(raw, ranges, 6, jobs=2, seed=3, duration=1.0)
    assert same(serial, pooled)


def test_sweep_on_a_dask_local_cluster_gives_the_same_rows():
    distributed = pytest.importorskip('dask.distributed')
    raw = load_scenario(THREE).raw
    ranges = [parse_range(v) for v in VARY]
    local = sweep(raw, ranges, 4, jobs=1, seed=5, duration=1.0)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = sweep(raw, ranges, 4, seed=5, duration=1.0,
                       dask_address=cluster.scheduler_address)
    assert same(remote, local)


def test_bad_ranges_are_refused():
    with pytest.raises(CoordError, match='VEHICLE.STATE=LOW:HIGH'):
        parse_range('follower1.x')
    with pytest.raises(CoordError, match='LOW < HIGH'):
        parse_range('follower1.x=2:1')
    raw = load_scenario(THREE).raw
    with pytest.raises(CoordError, match="no vehicle 'ghost'"):
        sweep(raw, [parse_range('ghost.x=0:1')], 1)


def test_scenario_errors_survive_pickling():
    import pickle
    err = pickle.loads(pickle.dumps(ScenarioError('f.yaml', 'vehicles', 'bad')))
    assert str(err) == 'f.yaml: vehicles: bad' and err.key == 'vehicles'


@pytest.mark.parametrize('jobs, how', [(1, 'group INT'), (2, 'group INT'), (1, 'TERM'),
                                       (2, 'TERM'), (1, 'INT'), (2, 'INT')])
def test_ctrl_c_stops_the_whole_sweep_and_writes_what_finished(tmp_path, jobs, how):
    """A terminal's Ctrl-C (SIGINT to the whole process group) stops the
    sweep, not a sample; the finished samples are written, marked interrupted; exit 130.
    SIGTERM or SIGINT to the one process (as timeout or a supervisor sends) does the same
    (exit 143 for SIGTERM), with no worker left and no traceback."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from processes import wait_group_cpu
    out = tmp_path / 'sw'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'coord_ros', 'sweep', str(THREE), '--samples', '2000',
         '--duration', '2', '--vary', 'follower1.x=-2:-1', '--out', str(out), '--jobs',
         str(jobs), '--no-progress'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True)
    try:
        # past the imports (~1.3 s of CPU in each process) into the samples (~0.05 s of CPU
        # each; quiet, 1.7 s more made about 30): by the CPU used, not a wait a busy
        # machine can spend in the imports (5 s once ended a run before its first sample)
        assert wait_group_cpu(proc, 3.0 * jobs), proc.communicate()
        if how == 'group INT':
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM if how == 'TERM' else signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == (143 if how == 'TERM' else 130), stderr
    assert 'Traceback' not in stderr + stdout, stderr
    summary = json.loads((out / 'sweep.json').read_text())
    rows = list(csv.DictReader(open(out / 'sweep.csv')))
    assert summary['interrupted'] is True
    assert 0 < summary['samples'] == len(rows) < 2000
    assert 'interrupted after' in stdout
    time.sleep(0.5)
    try:                                         # nothing of the process group is left
        os.killpg(proc.pid, 0)
        alive = True
    except ProcessLookupError:
        alive = False
    assert not alive


def test_a_dask_close_that_times_out_is_given_up_without_a_traceback():
    """A scheduler that does not take the client's messages (here stopped with SIGSTOP while
    30 MB of submissions wait to be sent; in CI, one busy with the cancelled samples): the
    close waits for the send to flush, ``_close`` returns after its timeout, nothing is logged, and
    the interpreter's exit prints no second attempt from ``Client.__del__``."""
    pytest.importorskip('dask.distributed')
    import signal
    import subprocess
    import sys
    scheduler = subprocess.Popen(
        [sys.executable, '-c', 'import time\n'
         'from dask.distributed import LocalCluster\n'
         'c = LocalCluster(n_workers=0, processes=False, protocol="tcp://",'
         ' dashboard_address=None)\n'
         'print(c.scheduler_address, flush=True)\n'
         'time.sleep(600)\n'], stdout=subprocess.PIPE, text=True)
    try:
        address = scheduler.stdout.readline().strip()
        assert address.startswith('tcp://'), address
        client = subprocess.Popen(
            [sys.executable, '-c', 'import sys, time\n'
             'from dask.distributed import Client\n'
             'from coord_ros.sweep import _close, DASK_CONNECT_TIMEOUT\n'
             f'c = Client({address!r}, timeout=10)\n'
             'print("connected", flush=True)\n'
             'sys.stdin.readline()\n'
             'futures = [c.submit(len, "x" * 100000, pure=False) for _ in range(300)]\n'
             'c.cancel(futures)\n'
             't = time.monotonic()\n'
             '_close(c)\n'
             'print("closed", c.status, round(time.monotonic() - t), flush=True)\n'],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert client.stdout.readline().strip() == 'connected'
        scheduler.send_signal(signal.SIGSTOP)
        client.stdin.write('\n')
        client.stdin.flush()
        out, err = client.communicate(timeout=60)
        assert client.returncode == 0, err
        words = out.split()
        assert words[:2] == ['closed', 'closed'], out
        assert 4 <= int(words[2]) <= 20, out          # it waited its timeout, then gave up
        assert 'Traceback' not in err and 'ERROR' not in err, err
    finally:
        scheduler.send_signal(signal.SIGCONT)
        scheduler.kill()
        scheduler.wait()
