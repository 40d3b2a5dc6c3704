"""Tasks: weighted objectives of the per-step QP, one concept per module."""

from wbc.tasks.cartesian_task import CartesianTask
from wbc.tasks.floating_base import (
    AngularMomentumTask,
    BaseOrientationTask,
    CoMTask,
    ContactForceTask,
    FramePositionTask,
    JointPostureTask,
)
from wbc.tasks.hybrid_force_task import HybridForceTask
from wbc.tasks.impedance_task import ImpedanceTask
from wbc.tasks.joint_damping_task import JointDampingTask
from wbc.tasks.orientation_task import OrientationTask
from wbc.tasks.osc_task import OSCTask, critical_damping
from wbc.tasks.posture_task import PostureTask
from wbc.tasks.swing_foot_task import SwingFootTask
from wbc.tasks.task import Task

__all__ = [
    "AngularMomentumTask",
    "BaseOrientationTask",
    "CartesianTask",
    "CoMTask",
    "ContactForceTask",
    "FramePositionTask",
    "HybridForceTask",
    "ImpedanceTask",
    "JointDampingTask",
    "JointPostureTask",
    "OSCTask",
    "OrientationTask",
    "PostureTask",
    "SwingFootTask",
    "Task",
    "critical_damping",
]
