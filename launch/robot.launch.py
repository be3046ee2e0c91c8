"""Start one robot's nodes on its own computer, as ``coord robot`` does: its vehicle node (or
the adapter to the real robot) and its controller in one ``robot_node``, unconfigured and
without a mode, until the operator (``operator.launch.py`` or ``coord run``) starts a task.

    ros2 launch coord_ros robot.launch.py scenario:=three_unicycles_leader_follower \\
        robot:=follower1
    ros2 launch coord_ros robot.launch.py scenario:=/path/to/fleet.yaml robot:=r3 \\
        discovery_range:=SUBNET
    ros2 launch coord_ros robot.launch.py scenario:=/path/to/fleet.yaml robot:=r3 \\
        base:=true base_odom:=/odom base_cmd_vel:=/cmd_vel base_stamped:=false

The nodes stay up between tasks: at a task's end the operator takes them back to
unconfigured. Ctrl-C ends them.
"""
from coord_ros.launching import describe, robot_actions, ROBOT_ARGUMENTS


def generate_launch_description():
    return describe(ROBOT_ARGUMENTS, robot_actions)
