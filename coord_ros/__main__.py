"""``python -m coord_ros`` (and the ``coord`` console script) runs the ``coord`` command line;
a SIGINT or SIGTERM while its imports run ends it quietly (:func:`coord_ros.stopping.
quiet_start`)."""
import sys

from coord_ros.stopping import quiet_start


def run():
    quiet_start()
    from coord_ros.cli import main
    return main()


if __name__ == '__main__':
    sys.exit(run())
