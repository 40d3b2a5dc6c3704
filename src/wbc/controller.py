"""The controller interface: ``tau = controller(q, v, t)`` once per control step."""

from __future__ import annotations

import abc
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import scalar
from wbc.status import Rung, TaskShortfall, Violation

if TYPE_CHECKING:
    from wbc.gains import Gains
    from wbc.robot import Robot
    from wbc.trajectory import Reference


def check_step(robot: Robot, q: Any, v: Any, t: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """``(q, v, t)`` of one step as float arrays and a float, checked: shapes and finite values.

    The common case (float arrays of the right shapes, finite) costs one dot
    product each; anything else goes through :meth:`wbc.Robot.check_state`.

    Raises:
        TaskDefinitionError: ``q`` or ``v`` has the wrong shape or is not
            finite, or ``t`` is not a finite number.
    """
    nq, nv = robot.nq, robot.nv
    if (
        getattr(q, "shape", None) != (nq,)
        or getattr(v, "shape", None) != (nv,)
        or q.dtype != np.float64
        or v.dtype != np.float64
    ) or not math.isfinite(float(q @ q + v @ v)):
        q, v = robot.check_state(q, v)
    if type(t) is not float or not math.isfinite(t):
        t = scalar("t", t)
    return q, v, t


def _uniform(values: np.ndarray) -> float | list[float]:
    """One number if every entry is the same, else the list (a log's gains)."""
    return float(values[0]) if np.all(values == values[0]) else values.tolist()


def parameters(
    name: str,
    gains: Gains | None = None,
    damping_ratio: float | None = None,
    solver: str | None = None,
    posture_stiffness: np.ndarray | None = None,
) -> dict[str, Any]:
    """A controller's parameters as a log records them (:meth:`Controller.describe`).

    Args:
        name: The controller's name (``controller``).
        gains: Its Cartesian gains: ``kp`` [N/m] (one number if uniform) and ``kd`` [N·s/m].
        damping_ratio: A damping set by its ratio (``D = 2 zeta sqrt(K Lambda(q))``, which no fixed
            ``kd`` states): ``kd`` is then ``None``.
        solver: The QP solver's name.
        posture_stiffness: The posture's stiffness [N·m/rad] (one number if uniform).
    """
    meta: dict[str, Any] = {"controller": name}
    if gains is not None:
        meta["kp"] = _uniform(gains.stiffness)
        meta["kd"] = gains.damping.tolist()
    if damping_ratio is not None:
        meta["kd"] = None
        meta["damping_ratio"] = float(damping_ratio)
    if solver is not None:
        meta["solver"] = solver
    if posture_stiffness is not None:
        meta["posture_stiffness"] = _uniform(posture_stiffness)
    return meta


@dataclass(frozen=True)
class StepResult:
    """What one control step produced and how (:meth:`Controller.step`).

    Attributes:
        tau: Joint torques, shape ``(n_v,)`` [N·m].
        ddq: The joint accelerations the step planned, shape ``(n_v,)``
            [rad/s²], or ``None`` for a law that plans none (the closed forms).
        rung: Who produced the torque: the QP, a fallback rung, or
            :attr:`~wbc.Rung.CLOSED_FORM`.
        path: How: ``"closed-form"`` (a closed-form law), ``"compiled"``
            (the compiled step), ``"kkt"`` (the equality-first QP solved by
            its KKT system, no solver call), ``"equality-first"`` (that QP by
            the solver), ``"levels"`` (level by level), or the fallback rung's
            name.
        reason: Why the rungs above failed ('' when the QP solved).
        violations: Soft limits the relaxed solve violated.
        shortfalls: Top-level tasks the relaxed solve could not meet.
        kept_levels: QP levels that failed and kept the solution of the levels above.
        phase_us: Time of the step's phases [µs]: ``dynamics``, ``assembly``,
            ``solve``, ``total``.
        forces: A floating base's contact forces of the step by contact name
            (world axes; a sole's 6-D wrench about its centre) [N, N·m]; empty
            on a fixed base.
    """

    tau: np.ndarray
    ddq: np.ndarray | None
    rung: Rung
    path: str
    reason: str = ""
    violations: tuple[Violation, ...] = ()
    shortfalls: tuple[TaskShortfall, ...] = ()
    kept_levels: tuple[int, ...] = ()
    phase_us: dict[str, float] = field(default_factory=dict)
    forces: dict[str, np.ndarray] = field(default_factory=dict)


class Controller(abc.ABC):
    """A torque controller for one robot.

    Subclasses implement :meth:`compute`. Calling the controller checks the
    state (shape and finiteness, with one dot product each, cheap enough for
    every step) and returns the joint torques.

    Attributes:
        robot: The robot controlled.
        name: Short name used in logs and reports.
        task_force: The Cartesian force the last step commanded at the end
            effector, shape ``(3,)``, world frame [N]; NaN when the law has no
            such force.
        qp_failures: Number of steps on which the QP failed and the fallback
            acted (0 for closed-form laws).
    """

    name = "controller"

    #: The Cartesian reference the controller tracks (``reference(t) -> (x, xd, xdd)``), or ``None``.
    reference: Reference | None = None

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.task_force = np.full(3, np.nan)
        self.qp_failures = 0

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return joint torques for state ``(q, v)`` at time ``t``.

        Args:
            q: Joint positions, shape ``(n_q,)`` [rad].
            v: Joint velocities, shape ``(n_v,)`` [rad/s].
            t: Time [s].

        Returns:
            Joint torques, shape ``(n_v,)`` [N·m].

        Raises:
            TaskDefinitionError: ``q`` or ``v`` has the wrong shape or is not
                finite, or ``t`` is not a finite number.
        """
        q, v, t = check_step(self.robot, q, v, t)
        return self.compute(q, v, t)

    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        """Run one control step and return its torque with what produced it.

        ``controller(q, v, t)`` is the same step returning the torque alone.

        Raises:
            TaskDefinitionError: As :meth:`__call__`.
        """
        start = time.perf_counter_ns()
        tau = self(q, v, t)
        total = (time.perf_counter_ns() - start) * 1e-3
        return StepResult(tau, None, Rung.CLOSED_FORM, "closed-form", phase_us={"total": total})

    def start(self, q: np.ndarray, v: np.ndarray) -> None:  # noqa: B027 - most laws hold no state
        """Begin a run from state ``(q, v)``: called once by the runners after :meth:`reset`.

        A controller with a torque-rate limit takes the torque that holds the
        arm there (gravity and bias compensation, what the robot was sent
        before the controller took over) as its previous command, so the first
        command does not jump either. The default does nothing.
        """

    def describe(self) -> dict[str, Any]:
        """The parameters worth recording in a run's log (:func:`parameters`); the base names the law only."""
        return parameters(self.name)

    def reset(self) -> None:
        """Forget the state of previous runs (counters, warm starts)."""
        self.task_force = np.full(3, np.nan)
        self.qp_failures = 0

    @abc.abstractmethod
    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return joint torques for a validated state [N·m]."""
