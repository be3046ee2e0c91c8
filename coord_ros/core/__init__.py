"""The mathematics of coord_ros: models, constraints, feasibility, motion, simulation.

Nothing in this package imports ``rclpy``.
"""
