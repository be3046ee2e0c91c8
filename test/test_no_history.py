"""The package says what a thing is and why, not which issue it came from: no issue number
in its code, help texts, docs, scenarios or benchmarks (history lives in commit messages)."""
from pathlib import Path
import re

ROOT = Path(__file__).parents[1]
PLACES = ('coord_ros', 'docs', 'config', 'launch', 'scripts', 'bench', 'README.md',
          'BENCHMARKS.md', 'package.xml', 'setup.py', 'setup.cfg')
ISSUE = re.compile(r'\b[Ii]ssues? \d+')


def _files():
    for place in PLACES:
        path = ROOT / place
        if path.is_file():
            yield path
        elif path.is_dir():
            yield from (p for p in path.rglob('*') if p.is_file() and p.suffix in
                        ('.py', '.md', '.yaml', '.yml', '.txt', '.cfg', '.xml', '.sh', '.rviz'))


def test_no_issue_number_in_the_package():
    found = [f'{p.relative_to(ROOT)}:{k}: {line.strip()[:80]}'
             for p in _files() for k, line in enumerate(p.read_text().splitlines(), 1)
             if ISSUE.search(line)]
    assert found == []


def test_the_pattern_finds_one():
    assert ISSUE.search('the core after issue 8') and not ISSUE.search('an issue of timing')


DATE = re.compile(r'\b20\d\d-[01]\d-[0-3]\d\b')


def test_no_dated_figure_in_code_or_docs():
    """Code, tests and docs say what a figure is, not the day it was measured (BENCHMARKS.md,
    a log of measurements, dates its runs)."""
    places = [p for p in _files() if p.name != 'BENCHMARKS.md']
    places += sorted((ROOT / 'test').glob('*.py'))
    found = [f'{p.relative_to(ROOT)}:{k}: {line.strip()[:80]}'
             for p in places for k, line in enumerate(p.read_text().splitlines(), 1)
             if DATE.search(line) and 'strftime' not in line]
    assert found == []
    day = '-'.join(('2026', '12', '16'))          # not written out: this file is checked too
    assert DATE.search(f'5 runs, {day}') and not DATE.search('version 2026.1')
