"""State estimation for a floating base: what a real robot's controller is fed instead of the simulator's truth.

:class:`LegOdometry` estimates the base's position and linear velocity from an IMU and the
stance legs' kinematics (a linear Kalman filter).
"""

from wbc.estimation.leg_odometry import LegOdometry

__all__ = ["LegOdometry"]
