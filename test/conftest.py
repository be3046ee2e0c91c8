from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).parent))

from hypothesis import settings  # noqa: E402

settings.register_profile('ci', max_examples=60, deadline=None)
settings.register_profile('dev', max_examples=30, deadline=None)
settings.load_profile('ci')


def uses_ros_domains(module):
    """Whether a test module's processes or nodes meet in ROS domains of this machine: it
    imports rclpy, or it picks domains (``private_domain``, ``ros_env``) for the processes it
    starts. ``ROS_DOMAINS = False`` in a module says its domains never leave the network
    namespaces its processes run in."""
    names = vars(module)
    return 'rclpy' in names or names.get(
        'ROS_DOMAINS', 'private_domain' in names or 'ros_env' in names)


def pytest_collection_modifyitems(config, items):
    """Under ``pytest -n 2 --dist loadgroup`` (``scripts/test.sh``), every test of a module
    that uses ROS 2 domains here (:func:`uses_ros_domains`) runs on one worker, one after
    another, as their domains, ports and timing assume: a domain comes from the worker's
    pid and the test's offset, and two workers' tests could meet in one (seen: a robot of
    one worker's test in the graph of the other's); the other tests share both workers, so
    the ROS tests run beside one busy process (their tolerances hold beside two)."""
    import pytest
    for item in items:
        module = getattr(item, 'module', None)
        if module is not None and uses_ros_domains(module):
            item.add_marker(pytest.mark.xdist_group('ros'))
