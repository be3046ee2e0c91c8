"""Stopping on a signal: SIGINT or SIGTERM sent to a long-running command's own process (as
``timeout``, systemd, a job scheduler or ``kill -INT PID`` send it) is handled the way a
terminal's Ctrl-C is: the work stops, what was done is written, marked interrupted, and the
process exits ``128 + signal`` (130 for SIGINT, 143 for SIGTERM), without a traceback.

:class:`Stopping` turns the first signal into :class:`KeyboardInterrupt` (which the simulator
and the sweep already treat as "stop here and keep what finished") and remembers which signal
it was; while :meth:`Stopping.holding` is active (the results being written) a signal is only
noted, so that a second Ctrl-C cannot cut a file short. ``Stopping(interrupt=False)`` only
notes: for a loop that polls :attr:`Stopping.signum` (``coord bringup``, the manager) or
rclpy's own handler, which chains to it (a node executable).
"""
from contextlib import contextmanager
import os
import signal
import sys
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


#: ``COORD_ROS_SIGNAL_EXIT=zero`` (our launch file sets it for every process it starts): a
#: process stopped by a signal exits 0, since ``ros2 launch`` ends a run by sending SIGINT to
#: each process and reports any code but 0 as "process has died"
SIGNAL_EXIT_ENV = 'COORD_ROS_SIGNAL_EXIT'


#: ``COORD_ROS_STOP_WITH_PARENT=PID`` (our launch files and ``coord bringup`` set it, to their
#: own process id, for every process they start): the process is sent SIGTERM when the process
#: that started it ends, however that ends, and stops as on any SIGTERM (the robot stopped,
#: what it recorded written). ``ros2 launch`` sent SIGTERM (as ``timeout`` and supervisors
#: send it) exits at once and leaves what it started running ("using SIGTERM can result in
#: orphaned processes"), and a launcher killed with SIGKILL does too: robots driving on with
#: nobody to stop them.
PARENT_ENV = 'COORD_ROS_STOP_WITH_PARENT'

#: ``prctl`` option: the signal this process gets when its parent ends (linux/prctl.h)
PR_SET_PDEATHSIG = 1


def stop_with_parent(environ=None):
    """Under :data:`PARENT_ENV`, have the kernel send this process SIGTERM when its parent
    ends (``prctl(PR_SET_PDEATHSIG)``, Linux); one whose launcher has already ended (its
    parent is no longer the process named, and that one is gone) is sent it now. Its
    standard output and error then write to ``/dev/null`` once nobody reads them
    (:class:`_Unbroken`). Returns whether it was armed (False: not asked, or not Linux)."""
    value = (os.environ if environ is None else environ).get(PARENT_ENV, '').strip()
    if not value or not sys.platform.startswith('linux'):
        return False
    try:
        launcher = int(value)
    except ValueError:
        print(f'coord: {PARENT_ENV}={value!r} is not a process id: not stopping with the '
              'parent', file=sys.stderr)
        return False
    import ctypes
    parent = os.getppid()
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return False
    # its launcher's pipes outlive the thread that started it by a moment (PR_SET_PDEATHSIG
    # comes as that thread ends): what is printed once they are gone goes nowhere
    if sys.stdout is not None:
        sys.stdout = _Unbroken(sys.stdout)
    if sys.stderr is not None:
        sys.stderr = _Unbroken(sys.stderr)
    # ended before it was armed: the parent changed meanwhile, or the launcher (a wrapper
    # such as a launch prefix may stand between) is gone and this process was taken over
    if os.getppid() != parent or (parent != launcher and not _alive(launcher)):
        print(f'coord: the process that started this one has ended ({PARENT_ENV}='
              f'{launcher}): stopping', file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGTERM)
    return True


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:            # someone else's process has that number now
        return True
    return True


class _Unbroken:
    """A text stream that goes on as ``/dev/null`` once nobody reads it (a pipe to a launcher
    that has ended): a stop prints its report before it writes its files (the manager's
    summary, then ``summary.json``), and a write to such a pipe raised ``BrokenPipeError``,
    which ended the stop before the files. Only a write that fails is redirected: a reader
    that is still there (a terminal, a file, a pipe) gets everything."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._to_null()
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._to_null()
            self._stream.flush()            # what it held, into /dev/null

    def _to_null(self):
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, self._stream.fileno())
        finally:
            os.close(null)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def exit_code(signum):
    """The exit code for a process stopped by ``signum``: 128 + its number, as the shell
    reports it (0 under ``COORD_ROS_SIGNAL_EXIT=zero``)."""
    if os.environ.get(SIGNAL_EXIT_ENV, '').strip().lower() == 'zero':
        return 0
    return 128 + int(signum)


def exit_now(code):
    """End this process now with ``code``: the output streams flushed, nothing unwound and no
    interpreter teardown (module finalisation takes about 0.5 s of CPU with numpy, sympy and
    rclpy loaded). For a process with nothing left to write."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _quit(signum, frame):
    # at once, without unwinding: a SystemExit raised inside an extension module's import
    # comes out as "ImportError: initialization failed" with a traceback; nothing has been
    # started or written yet that would need cleaning up
    exit_now(exit_code(signum))


def quiet_start():
    """Until a command installs its own handling (:class:`Stopping`), SIGINT and SIGTERM end
    the process at once, quietly (no traceback), with :func:`exit_code`: for a signal that
    comes while the imports run."""
    if threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, _quit)


class Stopping:
    """Install with ``with Stopping() as stop:`` (or :meth:`install` and :meth:`restore`);
    ``stop.signum`` is the first signal that came (None if none), ``stop.code(default)`` the exit
    code to end with. ``interrupt=False``: signals are only noted, never raised."""

    def __init__(self, label='coord', interrupt=True):
        self.label = label
        self.interrupt = interrupt
        self.signum = None
        self._held = 0
        self._previous = {}

    def install(self):
        """Handle SIGINT and SIGTERM here (from the main thread; elsewhere signals can't be)."""
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        return self

    def restore(self):
        """The handlers from before :meth:`install` (once; again is a no-op)."""
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def __enter__(self):
        return self.install()

    def __exit__(self, *exc):
        self.restore()
        return False

    def _on_signal(self, signum, frame):
        first = self.signum is None
        if first:
            self.signum = signum
        if self._held or not self.interrupt:
            return
        if first:
            raise KeyboardInterrupt
        print(f'{self.label}: already stopping (writing what was done)', file=sys.stderr,
              flush=True)

    @contextmanager
    def holding(self):
        """Signals in this block are noted, not raised: for writing results whole."""
        self._held += 1
        try:
            yield self
        finally:
            self._held -= 1

    @property
    def stopped(self):
        return self.signum is not None

    def is_set(self):
        """:attr:`stopped`, as a ``threading.Event`` says it (what a spin loop polls)."""
        return self.stopped

    def code(self, default):
        """``128 + signal`` once a signal came, else ``default``."""
        return default if self.signum is None else exit_code(self.signum)
