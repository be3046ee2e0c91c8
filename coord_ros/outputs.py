"""Output paths checked before any work starts: a directory option naming a file, a file option
naming a directory, a place that cannot be created or written (``/proc/x``, a read-only mount),
a bag folder that exists. One line each, as a :class:`~coord_ros.core.errors.CoordError`, so
that ``coord`` and the launch file refuse them before a node starts instead of failing after
the run (nothing is overwritten without being asked)."""
import os
from pathlib import Path
import tempfile

from coord_ros.core.errors import CoordError


def _named(option, out):
    """How the path was given: ``--record run1``, ``record:=run1``."""
    return f'{option}{out}' if option.endswith('=') else f'{option} {out}'


def check_output(kind, option, out):
    """``out`` (given as ``option``) can be written as a ``'dir'`` (created if needed) or a
    ``'file'`` (its folder created if needed); raises :class:`CoordError` saying why not."""
    out = Path(out)
    if kind == 'dir' and out.exists() and not out.is_dir():
        raise CoordError(f'{_named(option, out)}: is a file; give a directory (it is created '
                         'if needed)')
    parent = out if kind == 'dir' else out.parent
    existing = parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise CoordError(f'{_named(option, out)}: {existing} is a file, so {out} cannot be '
                         'created')
    _writable(parent, option, out)


def check_fresh_dir(option, out, overwrite=False):
    """A directory a command writes its outputs into: refused when it already holds files
    (an earlier run, figures, a bag) unless ``overwrite`` (``--overwrite``) says to replace
    them; a bag folder is never written into. Then as :func:`check_output`."""
    out = Path(out)
    if out.is_dir():
        if (out / 'metadata.yaml').is_file():
            raise CoordError(f'{_named(option, out)}: is a rosbag2 bag; write into another '
                             'folder (nothing in a bag is overwritten)')
        held = sorted(p.name for p in out.iterdir() if not p.name.startswith('.'))
        if held and not overwrite:
            shown = ', '.join(held[:3]) + (' ...' if len(held) > 3 else '')
            raise CoordError(f'{_named(option, out)}: holds {len(held)} file'
                             f'{"s" if len(held) > 1 else ""} already ({shown}); give a new '
                             'folder, or --overwrite to replace them')
    check_output('dir', option, out)


def check_file(option, out, overwrite=True):
    """A file to write: not a directory, and its folder writable; an existing file only with
    ``overwrite``."""
    if Path(out).is_dir():
        raise CoordError(f'{_named(option, out)}: is a directory; give the file to write')
    if not overwrite and Path(out).exists():
        raise CoordError(f'{_named(option, out)}: exists; give a new file, or --overwrite to '
                         'replace it')
    check_output('file', option, out)


def check_new_bag(option, out):
    """A rosbag2 bag is written into a new folder: ``out`` must not exist, and its parent
    must be writable."""
    if Path(out).exists():
        raise CoordError(f'{_named(option, out)}: exists; give a new folder for the bag '
                         '(nothing is overwritten)')
    check_output('file', option, out)


def _writable(directory, option, out):
    """Create ``directory`` (and its parents) and write and remove a probe file in it, or
    raise :class:`CoordError` saying why ``out`` cannot be written."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=directory, prefix='.coord-probe-')
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise CoordError(f'{_named(option, out)}: cannot be created or written there '
                         f'({reason})') from None
