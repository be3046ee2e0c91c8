"""ROS 2 nodes: thin adapters between messages and :mod:`coord_ros.core` calls.

Everything here may import ``rclpy``; nothing in :mod:`coord_ros.core` does.
"""
