r"""A swing foot follows a trajectory: position, velocity and acceleration feed-forward on the contact QP.

The foot's point :math:`p` (a point fixed in the foot's frame, the contact
point: :func:`wbc.contacts.lowest_point_of`) tracks
:math:`(p_d, \dot p_d, \ddot p_d)` with

.. math:: \ddot p^* = \ddot p_d + k_p (p_d - p) + k_d (\dot p_d - \dot p),

as rows on the contact QP's variables :math:`x = (\ddot q, f)`:
:math:`J_p \ddot q = \ddot p^* - \dot J_p \nu`, zero on the forces (the
rows of :class:`wbc.FramePositionTask`, with the feed-forward terms). The
point's Jacobian and drift, world axes, from the frame's:
:math:`J_p = J_v - [r]_\times J_\omega`,
:math:`\dot J_p \nu = a_o + \alpha \times r + \omega \times (\omega \times r)`
with :math:`r = R\,o` the offset in world axes.

The target is set each step (:meth:`SwingFootTask.set_target`) or read
from a trajectory at the step's time (:meth:`SwingFootTask.follow`, a
:class:`wbc.locomotion.SwingTrajectory` or any ``traj(t) -> (p, v, a)``).
A foot in stance has no target to follow: :meth:`SwingFootTask.idle` makes
its rows zero, so the task moves nothing until the next swing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import vector
from wbc.exceptions import TaskDefinitionError
from wbc.objective import Residual
from wbc.spec import (
    FRAME_ACCELERATION,
    FRAME_DAMPING,
    FRAME_OFFSET,
    FRAME_ON,
    FRAME_PARAMS,
    FRAME_POSITION,
    FRAME_STIFFNESS,
    FRAME_TARGET,
    FRAME_VELOCITY,
    WEIGHT,
    TaskSpec,
)
from wbc.tasks.acceleration_gains import AccelerationGains
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["SwingFootTask"]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class SwingFootTask(AccelerationGains, Task):
    r"""A foot's point follows :math:`(p_d, \dot p_d, \ddot p_d)`: :math:`\ddot p = \ddot p_d + k_p(p_d - p) + k_d(\dot p_d - \dot p)`.

    Args:
        robot: The floating-base robot.
        frame: The foot's frame.
        kp: :math:`k_p` [1/s²], scalar or ``(3,)``; default 400.
        kd: :math:`k_d` [1/s], scalar or ``(3,)``; default :math:`2\sqrt{k_p}` (critical).
        offset: The tracked point in the frame, ``(3,)`` [m]; default its origin.
        stiffness: Deprecated name of ``kp``; damping: of ``kd`` (a :class:`DeprecationWarning`).

    Raises:
        FrameNotFound: The model has no such frame.
        TaskDefinitionError: A gain or the offset of the wrong shape or sign, or a gain given under both of
            its names.
    """

    #: The last trajectory's point (its trajectory, the time, the point): read once per step by the walker, the
    #: compiled step and the numpy path alike.
    volatile_attributes = Task.volatile_attributes | {"_last"}

    def __init__(self, robot: Robot, frame: str, kp: Any = None, kd: Any = None, offset: Any = (0.0, 0.0, 0.0), *,
                 stiffness: Any = None, damping: Any = None) -> None:
        super().__init__()
        self.frame_id = robot.frame(frame)  # FrameNotFound, listing the frames
        self.frame_name = frame
        self.init_gains(kp, kd, 400.0, size=3, stiffness=stiffness, damping=damping)
        self.offset = vector("offset", offset, 3)
        #: The target ``(p_d, v_d, a_d)`` [m, m/s, m/s²], world; ``None``: idle (zero rows).
        self.target: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.trajectory: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    def set_target(self, position: Any, velocity: Any = None, acceleration: Any = None) -> None:
        """Track ``position`` [m] with ``velocity`` [m/s] and ``acceleration`` [m/s²] (default zero), world axes."""
        self.trajectory = None
        self.target = (vector("position", position, 3),
                       np.zeros(3) if velocity is None else vector("velocity", velocity, 3),
                       np.zeros(3) if acceleration is None else vector("acceleration", acceleration, 3))

    def follow(self, trajectory: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """Read the target from ``trajectory(t)`` at each step's time (a :class:`~wbc.locomotion.SwingTrajectory`).

        Raises:
            TaskDefinitionError: ``trajectory`` is not callable.
        """
        if not callable(trajectory):
            msg = f"trajectory must be callable as traj(t) -> (p, v, a), got {trajectory!r}"
            raise TaskDefinitionError(msg)
        self.trajectory = trajectory
        self.target = None

    def idle(self) -> None:
        """No target (a foot in stance): the rows are zero."""
        self.trajectory = None
        self.target = None

    @property
    def active(self) -> bool:
        """Whether the task has a target or a trajectory to follow."""
        return self.target is not None or self.trajectory is not None

    def kinematics(self, state: FloatingState) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""The point's position [m], velocity [m/s], Jacobian :math:`J_p` ``(3, nv)`` and drift :math:`\dot J_p\nu` [m/s²], world."""
        placement = state.placement(self.frame_id)
        r = placement.rotation @ self.offset
        J6 = state.frame_jacobian(self.frame_id)
        J = J6[:3] - np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]) @ J6[3:]
        drift6 = state.frame_drift(self.frame_id)
        w = J6[3:] @ state.v
        drift = drift6[:3] + _cross(drift6[3:], r) + _cross(w, _cross(w, r))
        return placement.translation + r, J @ state.v, J, drift

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(p_d, v_d, a_d)`` at ``t`` [s], or ``None`` when idle."""
        trajectory = self.trajectory
        if trajectory is not None:
            last = self.__dict__.get("_last")
            if last is not None and last[0] is trajectory and last[1] == t:
                return last[2]
            p, v, a = trajectory(t)
            point = (np.asarray(p, dtype=float), np.asarray(v, dtype=float), np.asarray(a, dtype=float))
            self._last = (trajectory, t, point)
            return point
        return self.target

    def compiled_spec(self) -> TaskSpec:
        """A frame's point with feed-forward terms (:mod:`wbc.spec`, ``FRAME_*``)."""
        return TaskSpec(FRAME_POSITION, self.frame_id, 0, 3, FRAME_PARAMS)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, gains, offset, whether it is on and a set target into ``out`` (``FRAME_*``).

        A trajectory's target is written at each step's time (:meth:`compiled_targets`).
        """
        out[WEIGHT] = self.weight
        out[FRAME_STIFFNESS : FRAME_STIFFNESS + 3] = self.kp
        out[FRAME_DAMPING : FRAME_DAMPING + 3] = self.kd
        out[FRAME_OFFSET : FRAME_OFFSET + 3] = self.offset
        out[FRAME_ON] = 1.0 if self.active else 0.0
        if self.target is not None:
            self._write_target(self.target, out)

    @property
    def compiled_ready(self) -> bool:
        """Always: an idle swing foot (no target) has zero rows, a trajectory's target is written each step."""
        return True

    @property
    def targets_in_python(self) -> bool:
        """Whether the target is read from a trajectory at each step's time (:meth:`compiled_targets`)."""
        return self.trajectory is not None

    def compiled_targets(self, t: float, out: np.ndarray) -> None:
        """Write the trajectory's target at ``t`` [s] into ``out`` (``FRAME_TARGET`` ...)."""
        if self.trajectory is not None:
            self._write_target(self.desired(t), out)  # type: ignore[arg-type]

    @staticmethod
    def _write_target(target: tuple[np.ndarray, np.ndarray, np.ndarray], out: np.ndarray) -> None:
        position, velocity, acceleration = target
        out[FRAME_TARGET : FRAME_TARGET + 3] = position
        out[FRAME_VELOCITY : FRAME_VELOCITY + 3] = velocity
        out[FRAME_ACCELERATION : FRAME_ACCELERATION + 3] = acceleration

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state`` and ``t`` [s] (zero when idle)."""
        target = self.desired(t)
        if target is None:
            return Residual(np.zeros((3, state.nx)), np.zeros(3))
        p_d, v_d, a_d = target
        p, v, J, drift = self.kinematics(state)
        b = a_d + self.kp * (p_d - p) + self.kd * (v_d - v) - drift
        return Residual(state.pad(J), b)

    def __repr__(self) -> str:
        return f"SwingFootTask({self.frame_name!r}, weight={self.weight:g}, priority={self.priority})"
