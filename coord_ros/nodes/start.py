"""The first code of every node executable and of ``bringup_manager``: from the first instant
a SIGINT or SIGTERM ends the process quietly with 130 or 143 (:func:`coord_ros.stopping.
quiet_start`; importing rclpy and numpy takes about a second, and a Ctrl-C there gave a
``KeyboardInterrupt`` traceback); started by our launch files or ``coord bringup``, it is
sent SIGTERM when the process that started it ends (:func:`coord_ros.stopping.
stop_with_parent`); then the node's own ``main`` takes over.

``python -m coord_ros.nodes.start vehicle_node --ros-args ...`` is how ``coord bringup`` starts
a node process; the console scripts (``ros2 run coord_ros vehicle_node``) call the functions
below.
"""
import importlib
import sys

from coord_ros.nodes.kinds import MODULES
from coord_ros.stopping import quiet_start, stop_with_parent


def run(name):
    quiet_start()
    stop_with_parent()
    return importlib.import_module(MODULES[name]).main()


def __getattr__(name):
    """``vehicle_node``, ``bringup_manager``...: the console scripts' functions (setup.py
    names one per :data:`~coord_ros.nodes.kinds.MODULES` entry)."""
    if name in MODULES:
        return lambda: run(name)
    raise AttributeError(name)


if __name__ == '__main__':
    if len(sys.argv) < 2 or sys.argv[1] not in MODULES:
        print(f'usage: python -m coord_ros.nodes.start {{{",".join(MODULES)}}} [--ros-args ...]',
              file=sys.stderr)
        sys.exit(2)
    sys.exit(run(sys.argv.pop(1)))
