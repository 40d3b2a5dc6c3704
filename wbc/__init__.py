"""wbc: QP-based whole-body control of torque-controlled robots.

One import gives what a user composes with (subpackages stay importable)::

    import wbc

    robot = wbc.panda()                                    # or wbc.robots.panda()
    stack = wbc.Stack(robot)                               # default limits: torque, joint position, velocity
    stack.add(wbc.OSCTask(robot, stiffness=1500.0, reference=wbc.Circle()), priority=0)
    stack.add(wbc.PostureTask(robot, stiffness=10.0), priority=1)
    controller = wbc.QPController(stack)
    result = controller.step(robot.home, np.zeros(robot.nv), 0.0)   # result.tau, result.rung, ...
"""

from wbc import baselines, limits, robots, stacks, tasks
from wbc.baselines import ClosedFormHybrid, ClosedFormOSC, ContactInverseDynamics, JTImpedance
from wbc.controller import Controller, StepResult
from wbc.exceptions import (
    FrameNotFound,
    NotWithinLimits,
    NoSolutionFound,
    SolverNotAvailable,
    TargetNotSet,
    TaskDefinitionError,
    UnknownRobot,
    UnknownStack,
    UrdfError,
    WbcError,
)
from wbc.gains import Gains
from wbc.ik import solve_position_ik
from wbc.limits import JointPositionLimit, JointVelocityLimit, Limit, TorqueLimit, default_limits
from wbc.qp_controller import QPController
from wbc.robot import JointLimits, Robot
from wbc.robots import FloatingBaseRobot, fr3, from_urdf, g1, go2, panda, ur5, xarm7
from wbc.solve import available_solvers
from wbc.stack import Stack, stack_of
from wbc.stacks import hybrid_controller, impedance_controller, osc_controller, osc_pose_controller
from wbc.state import FrameState, RobotState
from wbc.status import ControlStatus, Rung
from wbc.tasks import (
    CartesianTask,
    HybridForceTask,
    ImpedanceTask,
    JointDampingTask,
    OrientationTask,
    OSCTask,
    PostureTask,
    Task,
)
from wbc.trajectory import Circle, FigureEight, Fixed, Line, MinimumJerk, Reference

__version__ = "0.1.0"

__all__ = [
    "CartesianTask",
    "Circle",
    "ClosedFormHybrid",
    "ClosedFormOSC",
    "ContactInverseDynamics",
    "ControlStatus",
    "Controller",
    "FigureEight",
    "Fixed",
    "FrameNotFound",
    "FrameState",
    "Gains",
    "HybridForceTask",
    "ImpedanceTask",
    "JTImpedance",
    "JointDampingTask",
    "JointLimits",
    "JointPositionLimit",
    "JointVelocityLimit",
    "Limit",
    "Line",
    "MinimumJerk",
    "NoSolutionFound",
    "OSCTask",
    "OrientationTask",
    "PostureTask",
    "QPController",
    "Reference",
    "Robot",
    "RobotState",
    "Rung",
    "SolverNotAvailable",
    "Stack",
    "StepResult",
    "TargetNotSet",
    "Task",
    "TaskDefinitionError",
    "TorqueLimit",
    "UnknownStack",
    "NotWithinLimits",
    "UnknownRobot",
    "UrdfError",
    "WbcError",
    "__version__",
    "available_solvers",
    "baselines",
    "default_limits",
    "hybrid_controller",
    "impedance_controller",
    "limits",
    "osc_controller",
    "osc_pose_controller",
    "FloatingBaseRobot",
    "fr3",
    "g1",
    "go2",
    "from_urdf",
    "panda",
    "robots",
    "ur5",
    "xarm7",
    "solve_position_ik",
    "stack_of",
    "stacks",
    "tasks",
]
