from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).parent))

from hypothesis import settings  # noqa: E402

settings.register_profile('ci', max_examples=60, deadline=None)
settings.register_profile('dev', max_examples=30, deadline=None)
settings.load_profile('ci')
