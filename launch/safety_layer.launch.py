"""coord_ros as the safety layer of robots whose bases and planners already run: one
controller per vehicle (``distributed_node``), between each robot's planner and its base.

    ros2 launch coord_ros safety_layer.launch.py scenario:=/path/to/fleet.yaml
    ros2 launch coord_ros safety_layer.launch.py scenario:=fleet.yaml vehicles:=r0 \\
        state_source:=odometry

Each controller reads its robot's ``<id>/odom`` (nav_msgs/Odometry) and its partners', its
planner's ``<id>/nominal_cmd_vel`` (for vehicles with ``nominal: topic``) and goals on
``<id>/goal_pose``, and publishes the filtered ``<id>/cmd_vel``. The scenario names the
vehicles, their models and limits, and the rows to keep (``controller: {distributed:
true}``). No simulated vehicle, monitor or manager is started (``bringup.launch.py`` does
that). The actions come from ``coord_ros.launching.safety_layer_actions``.
"""
from coord_ros.launching import describe, SAFETY_ARGUMENTS, safety_layer_actions


def generate_launch_description():
    return describe(SAFETY_ARGUMENTS, safety_layer_actions)
