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

from wbc import baselines, contacts, limits, robots, stacks, tasks
from wbc.baselines import ClosedFormHybrid, ClosedFormOSC, ContactInverseDynamics, JTImpedance
from wbc.contacts import PointContact, SoleContact, foot_contacts
from wbc.controller import Controller, StepResult
from wbc.exceptions import (
    FrameNotFound,
    NoSolutionFound,
    NotWithinLimits,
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
from wbc.qp_controller import ContactQPController, QPController
from wbc.robot import JointLimits, Robot
from wbc.robots import FloatingBaseRobot, fr3, from_urdf, g1, go2, panda, ur5, xarm7
from wbc.solvers.registry import available_solvers
from wbc.stack import Stack, stack_of
from wbc.stacks import hybrid_controller, impedance_controller, osc_controller, osc_pose_controller
from wbc.state import FrameState, RobotState
from wbc.status import ControlStatus, Rung
from wbc.tasks import (
    AngularMomentumTask,
    BaseOrientationTask,
    CartesianTask,
    CoMTask,
    ContactForceTask,
    FramePositionTask,
    HybridForceTask,
    ImpedanceTask,
    JointDampingTask,
    JointPostureTask,
    OrientationTask,
    OSCTask,
    PostureTask,
    SwingFootTask,
    Task,
)
from wbc.trajectory import Circle, FigureEight, Fixed, Line, MinimumJerk, Reference

__version__ = "0.1.0"

__all__ = [
    "AngularMomentumTask",
    "BaseOrientationTask",
    "CartesianTask",
    "Circle",
    "ClosedFormHybrid",
    "ClosedFormOSC",
    "CoMTask",
    "ContactForceTask",
    "ContactInverseDynamics",
    "ContactQPController",
    "ControlStatus",
    "Controller",
    "FigureEight",
    "Fixed",
    "FloatingBaseRobot",
    "FrameNotFound",
    "FramePositionTask",
    "FrameState",
    "Gains",
    "HybridForceTask",
    "ImpedanceTask",
    "JTImpedance",
    "JointDampingTask",
    "JointLimits",
    "JointPositionLimit",
    "JointPostureTask",
    "JointVelocityLimit",
    "Limit",
    "Line",
    "MinimumJerk",
    "NoSolutionFound",
    "NotWithinLimits",
    "OSCTask",
    "OrientationTask",
    "PointContact",
    "PostureTask",
    "QPController",
    "Reference",
    "Robot",
    "RobotState",
    "Rung",
    "SoleContact",
    "SolverNotAvailable",
    "Stack",
    "StepResult",
    "SwingFootTask",
    "TargetNotSet",
    "Task",
    "TaskDefinitionError",
    "TorqueLimit",
    "UnknownRobot",
    "UnknownStack",
    "UrdfError",
    "WbcError",
    "__version__",
    "available_solvers",
    "baselines",
    "contacts",
    "default_limits",
    "foot_contacts",
    "fr3",
    "from_urdf",
    "g1",
    "go2",
    "hybrid_controller",
    "impedance_controller",
    "limits",
    "osc_controller",
    "osc_pose_controller",
    "panda",
    "robots",
    "solve_position_ik",
    "stack_of",
    "stacks",
    "tasks",
    "ur5",
    "xarm7",
]
