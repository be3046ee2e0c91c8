"""Start a coord_ros scenario as a ROS 2 graph: one managed node per vehicle, one follower per
follower (or one coordinator for an undirected task), the monitor, and the manager that
configures and activates them together once the graph is matched (lock-step clock, bag).

    ros2 launch coord_ros bringup.launch.py scenario:=three_unicycles_leader_follower
    ros2 launch coord_ros bringup.launch.py scenario:=/path/to/mine.yaml lockstep:=true \\
        record:=run1 duration:=0
    ros2 launch coord_ros bringup.launch.py scenario:=swap_sixteen_mixed listen_radius:=1.2

A distributed scenario (``controller.distributed: true``) gets one controller per vehicle and
no coordinator.

The nodes are the ones ``coord bringup`` starts, from the same specification
(``coord_ros.launching``); the launch ends when the manager does (``duration`` over; 0: never).
"""
from coord_ros.launching import ARGUMENTS, describe, launch_actions


def generate_launch_description():
    return describe(ARGUMENTS, launch_actions)
