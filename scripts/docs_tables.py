"""Regenerate the tables of docs/scenarios.md from the models' and constraint families'
declarations (``coord_ros.core.declarations``): ``python scripts/docs_tables.py``.
``test/test_docs.py`` fails when the document and the declarations disagree."""
from pathlib import Path
import re
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coord_ros.core.constraints import REGISTRY as CONSTRAINTS  # noqa: E402
from coord_ros.core.declarations import constraint_table, model_table  # noqa: E402
from coord_ros.core.models import REGISTRY as MODELS  # noqa: E402

TABLES = {'models': lambda: model_table(MODELS),
          'constraints': lambda: constraint_table(CONSTRAINTS)}


def rendered(text):
    """``text`` with every generated block replaced by the declarations' table."""
    for name, make in TABLES.items():
        begin, end = f'<!-- generated: {name} -->', f'<!-- end generated: {name} -->'
        pattern = re.compile(re.escape(begin) + '.*?' + re.escape(end), re.S)
        if not pattern.search(text):
            raise SystemExit(f'docs/scenarios.md has no {begin} ... {end} block')
        text = pattern.sub(lambda m: f'{begin}\n{make()}\n{end}', text)
    return text


if __name__ == '__main__':
    path = ROOT / 'docs' / 'scenarios.md'
    path.write_text(rendered(path.read_text()))
    print(f'wrote {path}')
