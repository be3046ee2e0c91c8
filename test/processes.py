"""Processes in tests: how much CPU a process (or it and its workers) has used (a start-up that
does not depend on how busy the machine is), which processes are below one, and whether
anything of a process group is left."""
import os
from pathlib import Path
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


def descendants(pid):
    """``pid`` and the PIDs of every process below it (read from /proc)."""
    parent = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        parent[int(entry.name)] = int(stat.rsplit(')', 1)[1].split()[1])
    out, todo = {pid}, [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p and c not in out]
        out.update(kids)
        todo.extend(kids)
    return out


def wait_group_cpu(proc, seconds, timeout=120.0):
    """Wait until ``proc`` and every process below it have used ``seconds`` of CPU between
    them (a command whose work is in its workers); False if it ended or ``timeout`` passed
    first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        used = sum(c for c in map(cpu_seconds, descendants(proc.pid)) if c is not None)
        if used >= seconds:
            return True
        time.sleep(0.05)
    return False
