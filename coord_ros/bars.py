"""Progress bars on stderr (tqdm), made only where one is shown.

Importing tqdm reads its installed version through ``importlib.metadata`` (about 50 ms
here): a command run with ``--no-progress`` or without a terminal (a script, a supervisor,
CI) gets a silent bar instead and does not pay it. A bar shows when tqdm's own rule for
``disable=None`` would show it: its file is a terminal.
"""
import sys


class Silent:
    """A bar that shows nothing and counts what it is told, as a disabled tqdm bar does."""

    def __init__(self, total=None, **_):
        self.n, self.total = 0, total

    def update(self, n=1):
        self.n += n

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _terminal(file):
    try:
        return bool(file.isatty())
    except (AttributeError, ValueError):      # no isatty, or a closed file
        return False


def bar(off=False, file=None, **kwargs):
    """A tqdm bar on ``file`` (default stderr) with ``kwargs``, or a :class:`Silent` one when
    ``off`` or when ``file`` is not a terminal."""
    file = sys.stderr if file is None else file
    if off or not _terminal(file):
        return Silent(**kwargs)
    from tqdm import tqdm
    return tqdm(file=file, **kwargs)
