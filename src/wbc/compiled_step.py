r"""What the two compiled steps share: the fixed base's (:mod:`wbc.compiled_stack`) and the floating base's
(:mod:`wbc.compiled_contact`).

Both ask every task for its compiled form (:mod:`wbc.spec`), write the
tasks' numbers into rows of one parameter array with the tasks' own
``compiled_inputs`` (and their time-dependent targets with
``compiled_targets``), lay the frames they read out in slots (each slot's
parent joint, its placement on it and the joints that move it, for
:mod:`wbc.kernels.frames`), hand the kernel the caller's state
(:func:`wbc.kernels.kernel_state`) and count the steps the closed form
decided. :class:`CompiledStep` holds that; each subclass lays its own
kernel's arrays out and makes its own Pinocchio calls.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wbc.kernels import kernel_state, memory
from wbc.kernels.frames import frame_placements, frame_poses, frame_supports, joint_pose_table

if TYPE_CHECKING:
    import pinocchio as pin

    from wbc.robot import Robot
    from wbc.tasks.task import Task

__all__ = ["CompiledStep"]


class CompiledStep(memory.Pinned):
    """The part of a compiled step that does not depend on the robot's base (see the module docstring).

    Attributes:
        robot, model, data: The robot, its Pinocchio model and the ``pin.Data`` the kernel reads in place.
        steps: Steps on which the closed form gave the torque.
        declined: Steps handed to the solver.
        q_in, v_in: The last step's state as the kernel had it (the caller's arrays, or copies of read-only or
            strided ones).
        python_targets: The tasks whose targets Python writes at each step's time, with their parameter rows.
    """

    def __init__(self, robot: Robot, data: pin.Data) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = data
        self.steps = 0
        self.declined = 0
        self.q_in = np.zeros(robot.nq)
        self.v_in = np.zeros(robot.nv)
        self.python_targets: list[tuple[Task, np.ndarray]] = []

    def frame_tables(self, frame_ids: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For the frame slots ``frame_ids``: the view of the joints' poses, each slot's parent joint, its placement
        on it (:func:`wbc.kernels.frames.frame_placements`) and the joints that move it (``supports``)."""
        joints, placements = frame_placements(self.model, frame_ids)
        return (joint_pose_table(self.model, self.data), joints, placements,  # type: ignore[return-value]
                frame_supports(self.model, frame_ids, self.robot.nv))

    def make_frame_poses(self, joint_poses: np.ndarray, joints: np.ndarray, placements: np.ndarray,
                         frames: np.ndarray) -> None:
        """The frame slots' poses from the joints' of this step (:func:`wbc.kernels.frames.frame_poses`)."""
        frame_poses(joint_poses, joints, placements, frames, self.robot.nv)

    def take_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Keep ``(q, v)`` as the kernel will read them (:func:`wbc.kernels.kernel_state`)."""
        self.q_in, self.v_in = kernel_state(q, v)

    def write_python_targets(self, t: float) -> None:
        """Write the targets Python computes at ``t`` [s] (a reference or a trajectory without a compiled form)."""
        for task, out in self.python_targets:
            task.compiled_targets(t, out)

    def count(self, closed: bool) -> None:
        """Count a step the closed form decided (``closed``) or one handed to the solver."""
        if closed:
            self.steps += 1
        else:
            self.declined += 1

    @property
    def state_arguments(self) -> tuple[np.ndarray, np.ndarray]:
        """The last step's ``(q, v)`` (the controller's own copies, not overwritten)."""
        return self.q_in, self.v_in
