"""Processes in tests: how much CPU a process has used (a start-up that does not depend on how
busy the machine is), and whether anything of a process group is left."""
import os
import time


def cpu_seconds(pid):
    """User + system CPU seconds of ``pid`` so far (from /proc), or None once it is gone."""
    try:
        fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def wait_cpu(proc, seconds, timeout=120.0):
    """Wait until ``proc`` has used ``seconds`` of CPU (past its imports, into its work,
    however busy the machine); False if it ended or ``timeout`` passed first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        used = cpu_seconds(proc.pid)
        if used is not None and used >= seconds:
            return True
        time.sleep(0.05)
    return False


def group_left(pgid, wait=5.0):
    """True if a process of group ``pgid`` is still there after ``wait`` seconds."""
    deadline = time.monotonic() + wait
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        if time.monotonic() > deadline:
            return True
        time.sleep(0.1)


def gone(pid):
    """Whether ``pid`` has ended: no such process, or a zombie nobody has reaped yet (a
    process whose parent ended is another's child, not ours to wait for)."""
    try:
        state = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ('Z', 'X')


def until_gone(pids, timeout):
    """The ones of ``pids`` still running after at most ``timeout`` seconds (``[]``: every
    one ended)."""
    deadline = time.monotonic() + timeout
    while True:
        left = [p for p in pids if not gone(p)]
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)
