"""What a control step did: which rung of the fallback chain acted, and why."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any


class Rung(str, enum.Enum):
    """Who produced a step's torque, best first (the fallback chain's order).

    Attributes:
        QP: The prioritised QP, every limit met (lower levels possibly kept
            from the levels above, see :attr:`ControlStatus.kept_levels`).
        RELAXED: One QP with the soft limits (joint position and velocity)
            relaxed by slack variables of large weight; torque limits held.
        JT: The closed-form J^T impedance law of the first Cartesian task,
            clipped to the torque limits.
        BRAKE: Gravity and Coriolis compensation with joint damping, clipped
            to the torque limits.
        CLOSED_FORM: A closed-form law, which has no QP and no fallback
            (:class:`~wbc.baselines.JTImpedance`, ...).
    """

    QP = "qp"
    RELAXED = "relaxed"
    JT = "jt"
    BRAKE = "brake"
    CLOSED_FORM = "closed-form"


#: The fallback rungs, in the order they are tried when the QP fails.
FALLBACK_CHAIN = (Rung.RELAXED, Rung.JT, Rung.BRAKE)


@dataclass(frozen=True)
class Violation:
    """A soft limit the relaxed solve had to violate.

    Attributes:
        limit: The limit's class name.
        joint: Joint name.
        amount: How far the acceleration lies beyond the limit's bound,
            positive [rad/s²].
        side: ``"upper"`` or ``"lower"``.
    """

    limit: str
    joint: str
    amount: float
    side: str

    def __str__(self) -> str:
        return f"{self.limit} on {self.joint} ({self.side} bound) by {self.amount:.3g} rad/s²"


@dataclass(frozen=True)
class TaskShortfall:
    """How far a task of the top level is from its desired value in the relaxed solution.

    Attributes:
        task: The task's ``repr`` name (class and frame).
        residual: :math:`\\|A\\ddot q - b\\|` in the task's units (m/s² for a
            Cartesian task, rad/s² for a joint task).
    """

    task: str
    residual: float

    def __str__(self) -> str:
        return f"{self.task} missed by {self.residual:.3g}"


@dataclass(frozen=True)
class ControlStatus:
    """The status of one control step.

    Attributes:
        rung: Who produced the torque.
        t: Time of the step [s].
        reason: Why the rungs above failed ('' when the QP solved).
        violations: Soft limits the relaxed solve violated (rung ``relaxed``).
        shortfalls: Top-level tasks the relaxed solve could not meet.
        kept_levels: QP levels that failed and kept the solution of the levels
            above (rung ``qp``).
    """

    rung: Rung = Rung.QP
    t: float = 0.0
    reason: str = ""
    violations: tuple[Violation, ...] = ()
    shortfalls: tuple[TaskShortfall, ...] = ()
    kept_levels: tuple[int, ...] = ()

    @property
    def level(self) -> str:
        """The rung's name: ``"qp"``, ``"relaxed"``, ``"jt"`` or ``"brake"``."""
        return self.rung.value

    def as_dict(self) -> dict[str, Any]:
        """Return the status as plain JSON-ready data."""
        return {
            "level": self.level,
            "t_s": self.t,
            "reason": self.reason,
            "violations": [
                {"limit": v.limit, "joint": v.joint, "amount_rad_s2": v.amount, "side": v.side}
                for v in self.violations
            ],
            "shortfalls": [{"task": s.task, "residual": s.residual} for s in self.shortfalls],
            "kept_levels": list(self.kept_levels),
        }

    def describe(self) -> str:
        """One line for a log message."""
        parts = [f"{self.level} at t = {self.t:.4f} s"]
        if self.reason:
            parts.append(f"because {self.reason}")
        if self.violations:
            parts.append("relaxed: " + "; ".join(str(v) for v in self.violations))
        if self.shortfalls:
            parts.append("; ".join(str(s) for s in self.shortfalls))
        return ", ".join(parts)
