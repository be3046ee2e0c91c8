from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).parent))

from hypothesis import settings  # noqa: E402

settings.register_profile('ci', max_examples=60, deadline=None)
settings.register_profile('dev', max_examples=30, deadline=None)
settings.load_profile('ci')


def pytest_collection_modifyitems(config, items):
    """Under ``pytest -n 2 --dist loadgroup`` (``scripts/test.sh``), every test of a module
    that uses ROS 2 (it imports rclpy) runs on one worker, one after another, as their
    domains, ports and timing assume; the other tests share both workers, so the ROS tests
    run beside one busy process (their tolerances hold beside two)."""
    import pytest
    for item in items:
        module = getattr(item, 'module', None)
        if module is not None and 'rclpy' in vars(module):
            item.add_marker(pytest.mark.xdist_group('ros'))
