"""The operator's side of a task on robots started on their own (``robot.launch.py`` or
``coord robot`` on each robot), as ``coord run`` does: the manager waits for every robot of the
scenario (saying every 5 s who is missing), sets the run's mode on them, configures and
activates them together, runs the lock-step clock, monitors, supervises and records, and at
the end takes every robot back to unconfigured, leaving it for the next task.

    ros2 launch coord_ros operator.launch.py scenario:=three_unicycles_leader_follower \\
        lockstep:=true record:=run1

The launch ends when the task does (``duration``; 0: never), failing as ``coord run`` does.
"""
from coord_ros.launching import describe, launch_actions, OPERATOR_ARGUMENTS


def generate_launch_description():
    return describe(OPERATOR_ARGUMENTS, launch_actions, operator=True)
