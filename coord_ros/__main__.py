"""``python -m coord_ros`` (and the ``coord`` console script) runs the ``coord`` command line;
a SIGINT or SIGTERM while its imports run ends it quietly (:func:`coord_ros.stopping.
quiet_start`)."""
import sys

from coord_ros.stopping import quiet_start

#: Commands whose process ends at once when they return (:func:`coord_ros.stopping.exit_now`:
#: the streams flushed, no interpreter teardown): they have written and closed everything,
#: and the teardown of a fleet's scenario (half a million constraints) took 0.17-0.4 s more.
AT_ONCE = ('check', 'sim')


def run():
    quiet_start()
    from coord_ros.cli import main
    code = main()
    if sys.argv[1:2] and sys.argv[1] in AT_ONCE:
        from coord_ros.stopping import exit_now
        exit_now(0 if code is None else code)
    return code


if __name__ == '__main__':
    sys.exit(run())
