r"""The ``osc-custom`` row of ``wbc bench``: the ``osc`` stack plus a task a user writes in plain Python.

:class:`PointHoldTask` is what a user adds to a stack without knowing the
compiled step: a :class:`wbc.Task` subclass with ``frames`` and
``compute_residual`` only, no ``compiled_spec``. The controller then takes
the hybrid step (:mod:`wbc.compiled_stack`): the kernel assembles the OSC
task, the posture and the limits, and this task's rows are evaluated once in
Python per step and written into the kernel's workspace. The row reports the
p50 of the task's own ``compute_residual`` on the same states
(``user_task_us``), the yardstick of its target:
``osc-custom`` p50 at most ``osc``'s plus 1.5 times it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc import stacks
from wbc.limits import ROBOT_DEFAULT, default_limits
from wbc.objective import Residual
from wbc.qp_controller import QPController
from wbc.stack import Stack
from wbc.tasks import OSCTask, PostureTask
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.state import RobotState
    from wbc.trajectory import Reference

#: The frame the user task holds (the forearm, as ``osc-2task``'s second task) and its level and weight.
FRAME = "panda_link5"
PRIORITY, WEIGHT = 1, 0.5
#: Its acceleration gain [1/s²] (the damping critical, :math:`2\sqrt{k}` [1/s]).
GAIN = 100.0


class PointHoldTask(Task):
    r"""Hold a frame's origin at a point: :math:`\ddot x = k(x_d - x) - 2\sqrt{k}\,\dot x`, in plain Python.

    Residual: :math:`A = J_{1:3}`, :math:`b = \ddot x - (\dot J\dot q)_{1:3}`
    (world-aligned linear rows of the frame's Jacobian), identity metric.

    Args:
        robot: The robot.
        frame: The frame's name.
        target: The point, world frame, shape ``(3,)`` [m].
        gain: :math:`k` [1/s²].
    """

    def __init__(self, robot: Robot, frame: str, target: Any, gain: float = GAIN) -> None:
        super().__init__()
        self.frame_id = robot.frame(frame)
        self.target = np.array(target, dtype=float)
        self.gain, self.damping = float(gain), 2.0 * float(np.sqrt(gain))

    @property
    def frames(self) -> tuple[int, ...]:
        return (self.frame_id,)

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        f = state.frame(self.frame_id)
        J = f.jacobian[:3]
        acceleration = self.gain * (self.target - f.position) - self.damping * f.velocity[:3]
        return Residual(J, acceleration - f.jacobian_dot_v[:3])


def user_task(controller: Controller) -> PointHoldTask | None:
    """The :class:`PointHoldTask` of an ``osc-custom`` controller, or ``None``."""
    return next((t for t in getattr(controller, "tasks", ()) if isinstance(t, PointHoldTask)), None)


def osc_custom(robot: Robot, reference: Reference, kp: float, solver: str, warm_start: bool, **options: Any) -> Controller:
    """The ``osc`` stack (:func:`wbc.stacks.osc_controller`'s tasks and limits) with a :class:`PointHoldTask` on
    :data:`FRAME` at its home position, level :data:`PRIORITY`; raw solver failures counted."""
    frame = robot.frame(FRAME)
    home = robot.compute_state(robot.home, np.zeros(robot.nv), (frame,)).frame(frame).position
    stack = Stack(robot, default_limits(robot, ROBOT_DEFAULT))
    stack.add(OSCTask(robot, kp, damping_ratio=1.0, reference=reference), priority=0)
    stack.add(PostureTask(robot, stiffness=stacks.POSTURE_STIFFNESS), priority=1)
    stack.add(PointHoldTask(robot, FRAME, home), priority=PRIORITY, weight=WEIGHT)
    return QPController(stack, solver, **{"name": "osc-custom", "warm_start": warm_start, "second_opinion": None,
                                          **options})
