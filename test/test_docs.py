"""The README's Python example and the scenario-format document's example run as written."""
from pathlib import Path
import re

import yaml

from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate

ROOT = Path(__file__).parents[1]


def test_readme_python_example_runs(monkeypatch, capsys, tmp_path):
    text = (ROOT / 'README.md').read_text()
    code = re.search(r'```python\n(.*?)```', text, re.S).group(1)
    monkeypatch.chdir(tmp_path)                    # the snippet works from any directory
    exec(compile(code, 'README.md', 'exec'), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "{'leader': True, 'follower1': True, 'follower2': True}"
    assert out[1].startswith('optimal')
    assert float(out[2]) <= 1e-9


def test_generic_model_example_of_the_format_doc():
    text = (ROOT / 'docs' / 'scenarios.md').read_text()
    block = re.search(r'```yaml\n(- id: boat.*?)```', text, re.S).group(1)
    vehicle = yaml.safe_load(block)[0]
    doc = {'dt': 0.05, 'duration': 2.0, 'vehicles': [
        {**vehicle, 'nominal': {'surge': '1', 'yaw_rate': '0.3'}}]}
    scenario = parse_scenario(doc, 'doc-example')
    rec = simulate(scenario)
    # the current of 0.2 m/s adds to the surge of 1 m/s: the boat covers more than 2 m in x
    assert rec.states[-1, 0] > 2.0


def test_readme_safety_filter_example_keeps_the_pair_apart(capsys):
    text = (ROOT / 'README.md').read_text()
    code = re.findall(r'```python\n(.*?)```', text, re.S)[1]
    assert 'nominal=u_nominal' in code
    scope = {}
    exec(compile(code, 'README.md', 'exec'), scope)
    P, closest, safety = scope['P'], scope['closest'], scope['safety']
    assert closest >= 0.5 - 1e-6                   # the pair never came closer than 0.5 m
    assert P[0] > 1.5 and P[1] < 0.0               # a went round b on its right (y < 0)
    assert safety.deadlocks == ()


def test_readme_safety_filter_example_reports_the_held_pair_without_resolution():
    from coord_ros.core.deadlock import DeadlockOptions
    from coord_ros.core.motion import MotionOptions
    text = (ROOT / 'README.md').read_text()
    code = re.findall(r'```python\n(.*?)```', text, re.S)[1]
    code = code.replace('CentralizedController(task)', 'CentralizedController(task, '
                        "MotionOptions(deadlock=DeadlockOptions(mode='report')))")
    scope = {'MotionOptions': MotionOptions, 'DeadlockOptions': DeadlockOptions}
    exec(compile(code, 'README.md', 'exec'), scope)
    P, motion, safety = scope['P'], scope['motion'], scope['safety']
    distance = float(((P[:2] - P[2:]) ** 2).sum() ** 0.5)
    assert 0.5 - 1e-6 <= distance < 0.52          # driven onto b, held at the separation
    assert motion.status == 'optimal'
    assert abs(motion.inputs[0] - 1.0) > 0.3       # the nominal 1 m/s was filtered
    assert P[2] > 2.0 and safety.deadlocks == ()    # b gave way and moved: no deadlock
    # head-on, as the README says: the pair freezes and is reported with its row
    head_on = code.replace('[1.0, 0.0, 0.0, 0.0]', '[1.0, 0.0, -1.0, 0.0]')
    assert head_on != code
    scope = {'MotionOptions': MotionOptions, 'DeadlockOptions': DeadlockOptions}
    exec(compile(head_on, 'README.md', 'exec'), scope)
    (deadlock,) = scope['safety'].deadlocks
    assert deadlock.vehicles == ('a', 'b') and deadlock.rows == ('sep',)
    assert deadlock.end is None and deadlock.kkt_residual < 0.2
    assert 0.25 < deadlock.start < 1.0             # held once they met (0.25 s at the earliest)


def test_scenario_doc_tables_are_the_declarations():
    """docs/scenarios.md's model and constraint tables are generated from the declarations
    (``python scripts/docs_tables.py``): the document holds exactly what they say."""
    import importlib.util
    spec = importlib.util.spec_from_file_location('docs_tables',
                                                  ROOT / 'scripts' / 'docs_tables.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = (ROOT / 'docs' / 'scenarios.md').read_text()
    assert module.rendered(text) == text, 'run: python scripts/docs_tables.py'
    from coord_ros.core.constraints import REGISTRY
    for name in REGISTRY:
        assert f'| `{name}` |' in text


def test_no_reference_leads_outside_the_repository():
    """The paper's corrections are in docs/corrections.md; nothing cites a file users lack,
    and every relative link of the documents exists."""
    docs = [ROOT / 'README.md', ROOT / 'BENCHMARKS.md', *sorted((ROOT / 'docs').glob('*.md'))]
    sources = [*ROOT.glob('coord_ros/**/*.py'), *ROOT.glob('test/*.py'),
               *ROOT.glob('config/scenarios/*.yaml')]
    for path in docs + sources:
        text = path.read_text()
        if path.name == 'test_docs.py':
            continue
        assert 'ERRATA' not in text and '../shared' not in text, path
    for path in docs:
        for target in re.findall(r'\]\(([^)#:]+)\)', path.read_text()):
            assert (path.parent / target).exists(), (path, target)
    assert 'corrections 1-3' in (ROOT / 'README.md').read_text()


def test_every_cited_readme_section_exists():
    """A file that says 'see README "X"' (or README: "X") names a section the README has."""
    root = Path(__file__).parents[1]
    headings = {line.lstrip('#').strip() for line in (root / 'README.md').read_text()
                .splitlines() if line.startswith('#')}
    cited = []
    for path in list(root.glob('config/**/*.yaml')) + list(root.glob('docs/*.md')) + [
            *root.glob('coord_ros/**/*.py'), root / 'README.md']:
        for name in re.findall(r'README:? "([^"]+)"', path.read_text()):
            cited.append((path.name, name))
    assert cited                                    # the check sees the citations
    missing = [(f, n) for f, n in cited if n not in headings]
    assert not missing, missing


def test_every_repository_path_the_docs_cite_exists():
    """`config/...`, `docs/...`, `launch/...`, `scripts/...`, `bench/...` paths in the README
    and docs/ name files or folders of the repository."""
    root = Path(__file__).parents[1]
    cited = set()
    for path in [root / 'README.md', root / 'BENCHMARKS.md', *root.glob('docs/*.md')]:
        for ref in re.findall(r'`((?:config|docs|launch|scripts|bench|test)/[^`\s*]+)`',
                              path.read_text()):
            cited.add(ref.rstrip('/.,'))
    assert len(cited) > 5
    missing = sorted(c for c in cited if not (root / c).exists() and '<' not in c)
    assert not missing, missing
