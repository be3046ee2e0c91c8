"""``python -m coord_ros`` runs the ``coord`` command line."""
import sys

from coord_ros.cli import main

sys.exit(main())
