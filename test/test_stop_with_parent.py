"""A process started by our launch files or ``coord bringup`` (``COORD_ROS_STOP_WITH_PARENT``)
is sent SIGTERM when the process that started it ends, however that ends: ``ros2 launch`` sent
SIGTERM exits without stopping what it started, and a launcher killed with SIGKILL cannot stop
anything. Plain processes here (``coord_ros.stopping`` alone); the ROS side is in
``test_ros_supervision`` (``coord bringup`` killed) and ``test_ros_launch`` (``ros2 launch``
sent SIGTERM)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from coord_ros.stopping import PARENT_ENV
from processes import gone, until_gone

pytestmark = pytest.mark.skipif(not sys.platform.startswith('linux'),
                                reason='PR_SET_PDEATHSIG is Linux only')

#: a node executable's first lines (coord_ros.nodes.start.run), then a long wait
CHILD = ('import time; from coord_ros.stopping import quiet_start, stop_with_parent; '
         'quiet_start(); print(stop_with_parent(), flush=True); time.sleep(120)')

#: a launcher: starts CHILD with the environment it is given, says the child's pid and what
#: the child printed, and waits to be killed
MIDDLE = ('import subprocess, sys, time; '
          'p = subprocess.Popen([sys.executable, "-c", sys.argv[1]], stdout=subprocess.PIPE, '
          'text=True); '
          'print(p.pid, p.stdout.readline().strip(), flush=True); time.sleep(120)')


def launched(env, as_launcher=False):
    """A MIDDLE process under ``env`` (``as_launcher``: it names itself in the variable, as
    our launch files and coord bringup do, where ``env`` names none): ``(middle, child pid,
    what the child printed)``."""
    own = (f'import os; os.environ.setdefault({PARENT_ENV!r}, str(os.getpid())); '
           if as_launcher else '')
    middle = subprocess.Popen([sys.executable, '-c', own + MIDDLE, CHILD], env=env,
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    pid, armed = middle.stdout.readline().split()
    return middle, int(pid), armed


def env_with(value):
    env = dict(os.environ)
    env.pop(PARENT_ENV, None)
    if value is not None:
        env[PARENT_ENV] = str(value)
    return env


@pytest.mark.parametrize('launcher', ['parent', 'above'])
def test_a_child_ends_with_its_killed_launcher(launcher):
    """``parent``: the variable names the child's parent (our launch files, coord bringup);
    ``above``: a process above it, a wrapper between (a launch ``prefix``)."""
    middle, pid, armed = launched(env_with(os.getpid() if launcher == 'above' else None),
                                  as_launcher=True)
    try:
        assert armed == 'True'
        time.sleep(0.3)
        assert not gone(pid), 'the child ended while its launcher ran'
        middle.kill()                                                   # kill -9
        middle.wait(timeout=10)
        assert until_gone([pid], 10.0) == [], 'the child outlived its killed launcher'
    finally:
        _end(middle, pid)


def test_without_the_variable_a_child_outlives_its_launcher():
    """What happens to a process nobody asked to stop with its parent (a node run by hand):
    it goes on, as a process does (and as the ones above did before the variable)."""
    middle, pid, armed = launched(env_with(None))
    try:
        assert armed == 'False'
        middle.kill()
        middle.wait(timeout=10)
        assert until_gone([pid], 1.5) == [pid], 'the child ended though nothing asked it to'
    finally:
        _end(middle, pid)


def test_a_child_whose_launcher_is_already_gone_stops_at_once():
    """The launcher ended before the child could arm: the child is not the launcher's (its
    parent is another process) and the launcher is gone: SIGTERM at once, exit 143."""
    done = subprocess.Popen([sys.executable, '-c', 'pass'])
    done.wait()
    child = subprocess.run([sys.executable, '-c', CHILD], env=env_with(done.pid),
                           capture_output=True, text=True, timeout=60)
    assert child.returncode == 128 + signal.SIGTERM, child
    assert child.stderr.strip() == (f'coord: the process that started this one has ended '
                                    f'({PARENT_ENV}={done.pid}): stopping'), child.stderr


def test_a_malformed_variable_is_said_and_leaves_the_child_as_it_is():
    child = subprocess.Popen([sys.executable, '-c', CHILD], env=env_with('twelve'),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == 'False'
    finally:
        child.kill()
        _, err = child.communicate(timeout=10)
    assert f"{PARENT_ENV}='twelve' is not a process id" in err, err


def _end(middle, pid):
    if middle.poll() is None:
        middle.kill()
        middle.wait(timeout=10)
    if not gone(pid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


#: a stop that reports before it writes its file (as the manager prints its summary, then
#: writes summary.json)
REPORTS = ('import sys, time; from coord_ros.stopping import Stopping, stop_with_parent; '
           'stop_with_parent(); stop = Stopping("t", interrupt=False).install(); '
           'print("ready", flush=True); '
           'exec("while stop.signum is None: time.sleep(0.01)"); time.sleep(0.5); '
           '[print("report line", k, flush=True) for k in range(2000)]; '
           'open(sys.argv[1], "w").write("written")')


def test_a_stop_whose_reader_is_gone_still_writes_its_files(tmp_path):
    """Its launcher ended, nobody reads its output any more: the report goes nowhere, the
    file is written (a write to the pipe raised BrokenPipeError and the file was lost). The
    reader ends a moment after the signal, as a launcher's pipes outlive the thread that
    started the process."""
    out = tmp_path / 'written.txt'
    proc = subprocess.Popen([sys.executable, '-c', REPORTS, str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env_with(os.getpid()))
    assert proc.stdout.readline().strip() == 'ready'
    proc.send_signal(signal.SIGTERM)
    proc.stdout.close()                 # the reader ends after the signal, as under launch
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 0 and 'Traceback' not in err, err
    assert out.read_text() == 'written'


def test_a_stop_whose_output_is_read_keeps_it(tmp_path):
    """A terminal or a file that is still there keeps getting the report."""
    out, log = tmp_path / 'written.txt', tmp_path / 'log.txt'
    with open(log, 'w') as fh:
        proc = subprocess.Popen([sys.executable, '-c', REPORTS, str(out)], stdout=fh,
                                env=env_with(os.getpid()))
        deadline = time.monotonic() + 60
        while 'ready' not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    assert proc.returncode == 0 and out.read_text() == 'written'
    assert log.read_text().count('report line') == 2000
