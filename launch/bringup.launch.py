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
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction

from coord_ros.launching import ARGUMENTS, launch_actions


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=doc)
         for name, default, doc in ARGUMENTS]
        + [OpaqueFunction(function=lambda context: launch_actions(
            {**{name: context.launch_configurations[name] for name, _, _ in ARGUMENTS},
             'ros_namespace': context.launch_configurations.get('ros_namespace', '')}))])
