"""coord_ros: feasible coordination of mobile vehicles under mixed (in)equality constraints.

The mathematics lives in :mod:`coord_ros.core` (no ROS imports); :mod:`coord_ros.cli` is the
``coord`` command line.
"""

__version__ = '0.1.0'
