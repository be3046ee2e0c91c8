"""Where scenario files are found: a path as given, else a shipped scenario by name.

``coord sim three_unicycles_leader_follower``, ``scenario_file: config/scenarios/x.yaml`` in a
params file, or a full path all work from any directory: a name or a relative path that is not
a file here is looked up in the package's scenario folders, the installed share directory
(``share/coord_ros/config/scenarios`` after ``colcon build`` or ``pip install``, found through
the ament index when it is there) and the source tree of an editable install.
"""
import difflib
from pathlib import Path

PACKAGE = 'coord_ros'


def package_dirs():
    """The folders that hold the package's ``config/`` (installed share first)."""
    out = []
    try:
        from ament_index_python.packages import get_package_share_directory
        out.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:            # no ament index (plain pip install) or not registered
        pass
    import sys
    out.append(Path(sys.prefix) / 'share' / PACKAGE)
    out.append(Path(__file__).resolve().parents[1])          # the source tree (editable)
    return [d for d in dict.fromkeys(out) if (d / 'config' / 'scenarios').is_dir()]


def shipped_scenarios():
    """``{name: path}`` of the shipped scenarios."""
    out = {}
    for d in reversed(package_dirs()):
        for path in sorted((d / 'config' / 'scenarios').glob('*.yaml')):
            out[path.stem] = path
    return out


def find_scenario(text):
    """The scenario file ``text`` names (see the module docstring); the path as given when
    nothing matches, so that the loader reports it with a hint."""
    path = Path(str(text))
    if path.exists() or path.is_absolute():
        return path
    candidates = [path] if path.suffix else [path.with_suffix('.yaml'), path]
    for d in package_dirs():
        for c in candidates:
            for where in (d / c, d / 'config' / 'scenarios' / c.name):
                if where.is_file():
                    return where
    return path


def scenario_hint(text):
    """"; shipped scenarios: ..." with the closest names, for a file that was not found."""
    names = sorted(shipped_scenarios())
    stem = Path(str(text)).stem
    close = ([n for n in names if n.startswith(stem)]
             or difflib.get_close_matches(stem, names, n=1))
    hint = f"; did you mean '{close[0]}'?" if close else ''
    return f' (shipped scenarios, usable by name: {", ".join(names)}){hint}'


def load(text):
    """:func:`~coord_ros.core.scenario.load_scenario` of :func:`find_scenario` (text): a
    missing file is reported with the shipped scenarios' names."""
    from coord_ros.core.errors import ScenarioError
    from coord_ros.core.scenario import load_scenario
    path = find_scenario(text)
    if not path.exists():
        raise ScenarioError(path, '', 'no such file' + scenario_hint(text))
    return load_scenario(path)
