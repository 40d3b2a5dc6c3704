"""Shared machinery of the tasks that act on the pose of a frame."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import checked_reference_output
from wbc._validation import reference as validated_reference
from wbc._validation import rotation_matrix, vector
from wbc.exceptions import TargetNotSet
from wbc.spec import (
    CARTESIAN_ACCELERATION,
    CARTESIAN_POSITION,
    CARTESIAN_REFERENCE,
    CARTESIAN_ROTATION,
    CARTESIAN_VELOCITY,
    REFERENCE_PARAMS,
    WEIGHT,
)
from wbc.tasks.task import Task
from wbc.trajectory import compiled_form

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import FrameState, RobotState
    from wbc.trajectory import Reference


class CartesianTask(Task):
    r"""A task on the position, and optionally the orientation, of one frame.

    The position target is either fixed with :meth:`set_target` or read from a
    :class:`wbc.trajectory.Reference` at every step (``reference=``). With
    ``orientation=True`` the task has six rows, linear first, and holds the
    orientation :math:`R_d` given by :meth:`set_orientation_target` (by default
    the frame's orientation at the first evaluation). The orientation error is
    taken on SO(3), in the world frame:

    .. math:: e_R = \log(R_d R^T) \in \mathbb{R}^3 \quad [rad], \qquad \dot e_R \approx -\omega

    (the exact rate is :math:`-J_{\log}(R_d R^T)\,\omega`, and :math:`J_{\log} = I`
    at zero error), so the task Jacobian's angular rows are those of the frame.

    Args:
        robot: The robot.
        frame: Frame name; default ``robot.ee_frame``.
        reference: Time-varying target, or ``None``.

    Raises:
        FrameNotFound: Unknown frame.
        TaskDefinitionError: ``reference`` is not callable.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str | None = None,
        reference: Reference | None = None,
        orientation: bool = False,
    ) -> None:
        super().__init__()
        self.frame_name = frame or robot.ee_frame
        self.frame_id = robot.frame(self.frame_name)
        self.reference = validated_reference("reference", reference)
        self.orientation = bool(orientation)
        #: Number of task rows: 3 (position) or 6 (position and orientation).
        self.dim = 6 if self.orientation else 3
        self._target: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.orientation_target: np.ndarray | None = None
        self._wrench = np.full(self.dim, np.nan)

    @property
    def wrench(self) -> np.ndarray:
        """Spring-damper wrench of the last evaluation, world frame, shape ``(dim,)`` [N, N·m].

        The first three entries are the force. It is one buffer, updated in
        place at every evaluation (the compiled step writes it there directly,
        :meth:`keep_wrench_in`): copy it to keep a step's value.
        """
        return self._wrench

    @wrench.setter
    def wrench(self, value: np.ndarray) -> None:
        value = np.asarray(value, dtype=float)
        if value.shape == self._wrench.shape:
            self._wrench[:] = value
        else:
            self._wrench = value.copy()

    def keep_wrench_in(self, buffer: np.ndarray) -> None:
        """Hold :attr:`wrench` in ``buffer`` (shape ``(dim,)``), where the compiled step writes it each step."""
        buffer[:] = self._wrench
        self._wrench = buffer

    @property
    def force(self) -> np.ndarray:
        """Spring-damper force of the last evaluation, world frame, shape ``(3,)`` [N]."""
        return self._wrench[:3]

    @property
    def targets_in_python(self) -> bool:
        """Whether the compiled step must call :meth:`compiled_targets` each step (a reference only Python evaluates)."""
        return self.reference is not None and compiled_form(self.reference) is None

    def set_orientation_target(self, rotation: Any) -> None:
        """Hold the frame at orientation ``rotation`` (frame to world, ``(3, 3)``).

        Raises:
            TaskDefinitionError: Not a finite rotation matrix.
        """
        self.orientation_target = rotation_matrix("rotation", rotation)

    @property
    def frames(self) -> tuple[int, ...]:
        """The task's frame."""
        return (self.frame_id,)

    def set_target(self, position: Any, velocity: Any = None, acceleration: Any = None) -> None:
        """Hold a fixed target (this replaces any reference).

        Args:
            position: Target position in the world, shape ``(3,)`` [m].
            velocity: Target velocity, shape ``(3,)`` [m/s]; default zero.
            acceleration: Target acceleration, shape ``(3,)`` [m/s²]; default zero.

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        x = vector("position", position, 3)
        xd = np.zeros(3) if velocity is None else vector("velocity", velocity, 3)
        xdd = np.zeros(3) if acceleration is None else vector("acceleration", acceleration, 3)
        self._target = (x, xd, xdd)
        self.reference = None

    def set_target_from_state(self, state: RobotState) -> None:
        """Hold the frame where (and, for a 6-D task, as oriented as) it is in ``state``, at rest."""
        ee = state.frame(self.frame_id)
        self.set_target(ee.position)
        if self.orientation:
            self.set_orientation_target(ee.rotation)

    def target(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x_d, xd_d, xdd_d)`` at time ``t`` [m, m/s, m/s²].

        Raises:
            TargetNotSet: Neither a target nor a reference was given.
            TaskDefinitionError: The reference returned something other than
                three finite ``(3,)`` vectors (lists are converted).
        """
        if self.reference is not None:
            return checked_reference_output(self.reference(t), t)
        if self._target is None:
            msg = f"{type(self).__name__} on {self.frame_name!r} has no target: call set_target()"
            raise TargetNotSet(msg)
        return self._target

    def errors(self, ee: FrameState, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return pose error, velocity error and target acceleration, each ``(dim,)``.

        Units: [m, rad], [m/s, rad/s], [m/s², rad/s²]; the orientation target
        is at rest.
        """
        x_d, xd_d, xdd_d = self.target(t)
        if not self.orientation:
            return x_d - ee.position, xd_d - ee.velocity[:3], xdd_d
        if self.orientation_target is None:
            self.orientation_target = ee.rotation.copy()
        e_R = pin.log3(self.orientation_target @ ee.rotation.T)
        e = np.concatenate([x_d - ee.position, e_R])
        ed = np.concatenate([xd_d, np.zeros(3)]) - ee.velocity
        return e, ed, np.concatenate([xdd_d, np.zeros(3)])

    def pose_inputs(self, t: float, rotation: np.ndarray, out: np.ndarray) -> None:
        """Write weight, target and orientation target into a :mod:`wbc.spec` Cartesian row.

        The orientation target defaults to ``rotation`` (the frame's, this
        step), as :meth:`errors` takes it at the first evaluation.
        """
        x_d, xd_d, xdd_d = self.target(t)
        out[WEIGHT] = self.weight
        self._write_target(x_d, xd_d, xdd_d, out)
        form = None if self.reference is None else compiled_form(self.reference)
        reference = out[CARTESIAN_REFERENCE : CARTESIAN_REFERENCE + REFERENCE_PARAMS]
        if form is None:
            reference[:] = 0.0  # kind 0: the targets come from Python (compiled_targets), or are fixed
        else:
            reference[:] = form
        if self.orientation:
            if self.orientation_target is None:
                self.orientation_target = rotation.copy()
            out[CARTESIAN_ROTATION : CARTESIAN_ROTATION + 9] = self.orientation_target.ravel()

    def compiled_targets(self, t: float, out: np.ndarray) -> None:
        """Write the reference's target at ``t`` into a :mod:`wbc.spec` Cartesian row (nothing for a fixed target)."""
        if self.reference is not None:
            self._write_target(*self.reference(t), out)

    @staticmethod
    def _write_target(x_d: np.ndarray, xd_d: np.ndarray, xdd_d: np.ndarray, out: np.ndarray) -> None:
        out[CARTESIAN_POSITION : CARTESIAN_POSITION + 3] = x_d
        out[CARTESIAN_VELOCITY : CARTESIAN_VELOCITY + 3] = xd_d
        out[CARTESIAN_ACCELERATION : CARTESIAN_ACCELERATION + 3] = xdd_d

    def jacobian(self, ee: FrameState) -> np.ndarray:
        """Task Jacobian, the frame's ``(dim, n_v)`` rows."""
        return ee.jacobian[: self.dim]

    def jacobian_dot_v(self, ee: FrameState) -> np.ndarray:
        r"""Task :math:`\dot J \dot q`, shape ``(dim,)``."""
        return ee.jacobian_dot_v[: self.dim]
