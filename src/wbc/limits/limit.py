"""The limit interface: hard inequality constraints of every level's QP."""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING

import numpy as np

from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from wbc.objective import Inequality
    from wbc.robot import Robot
    from wbc.spec import LimitSpec
    from wbc.state import RobotState


def require_fixed_base(robot: Robot, limit: str) -> None:
    r"""Refuse a floating-base robot for ``limit``, a limit on :math:`\tau = M\ddot q + h` of a fixed base.

    Raises:
        TaskDefinitionError: ``robot`` is floating (the message says what holds its limits instead).
    """
    if robot.floating:
        msg = (f"{limit} is a fixed-base limit; the {robot.name} floats: its contact QP holds the torque limits "
               f"and joint-position rows itself (wbc.Stack({robot.name}) takes no limits)")
        raise TaskDefinitionError(msg)


class Limit(abc.ABC):
    """A hard constraint on the joint accelerations, shared by every priority level.

    Attributes:
        previous: The torque commanded at the previous step [N·m] (a copy), or
            ``None`` (none yet, or a limit that does not keep it).
    """

    #: Whether the fallback's relaxed solve may violate this limit (with a
    #: slack of large weight) to find a torque; hard limits (torques) it keeps.
    soft = True

    #: The previous command and, last, 1.0 when there is one (``n_v + 1`` floats), or ``None``.
    _memory: np.ndarray | None = None

    @property
    def previous(self) -> np.ndarray | None:
        """The torque commanded at the previous step [N·m] (a copy), or ``None``."""
        memory = self._memory
        if memory is None or memory[-1] != 1.0:
            return None
        return memory[:-1].copy()

    @previous.setter
    def previous(self, tau: np.ndarray | None) -> None:
        memory = self._memory
        if tau is None:
            if memory is not None:
                memory[-1] = 0.0
            return
        if memory is None or memory.shape[0] != tau.shape[0] + 1:
            memory = self._memory = np.zeros(tau.shape[0] + 1)
        memory[:-1] = tau
        memory[-1] = 1.0

    def keep_previous_in(self, buffer: np.ndarray) -> None:
        """Hold :attr:`previous` in ``buffer`` (``n_v`` floats, then 1.0 when there is one).

        The compiled step (:mod:`wbc.compiled_stack`) passes a slice of its
        parameters, where its kernel writes each step's command, so no Python
        runs per limit and per step.
        """
        previous = self.previous
        self._memory = buffer
        self.previous = previous

    @abc.abstractmethod
    def compute_qp_inequalities(self, state: RobotState, dt: float) -> Inequality:
        """Return the constraint at ``state`` for a control period ``dt`` [s]."""

    def compiled_spec(self) -> LimitSpec | None:
        """What the compiled assembly needs to know of the limit (:mod:`wbc.spec`), or ``None`` if it has no compiled form."""
        return None

    def compiled_inputs(self, out: np.ndarray) -> None:
        """Write the limit's parameters into its row ``out`` (:mod:`wbc.spec`; the previous command is the caller's).

        Raises:
            TaskDefinitionError: The limit has no compiled form.
        """
        from wbc.exceptions import TaskDefinitionError

        msg = f"{type(self).__name__} has no compiled form (compiled_spec() is None)"
        raise TaskDefinitionError(msg)

    def reset(self) -> None:
        """Forget what previous steps left (the default holds nothing)."""

    def commanded(self, tau: np.ndarray) -> None:
        """Hear the torque sent to the robot this step [N·m] (the default ignores it)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class RateAwareLimit(Limit):
    """A joint limit that plans for a torque-rate band: it remembers the last command.

    Attributes:
        torque_rate: The band's rate [N·m/s], shape ``(n_v,)``, or ``None``.
        previous: The torque commanded at the previous step [N·m], or ``None``.
    """

    torque_rate: np.ndarray | None = None

    def commanded(self, tau: np.ndarray) -> None:
        """Record the torque sent to the robot [N·m] (for the reachable accelerations)."""
        if self.torque_rate is not None:
            self.previous = tau

    def reset(self) -> None:
        """Forget the previous command."""
        self.previous = None


#: Share :math:`\kappa` of a joint's own torque-rate capacity that the joint
#: limits count on (the rest is left to the coupling through :math:`M^{-1}`).
JERK_SHARE = 0.5


def reachable_accelerations(
    M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    r"""The joint accelerations the torque-rate band surely reaches this step [rad/s²].

    The previous torque gives :math:`\ddot q_0 = M^{-1}(\tau_{prev} - h)` at the
    current state; joint :math:`i`'s own torque moves it by up to
    :math:`\kappa\, r_i \Delta t\,(M^{-1})_{ii}` either way. A joint limit
    never asks for more than that, so the band and the limits stay compatible
    (up to the coupling :math:`\kappa` leaves room for).
    """
    import numpy as np

    a0 = M_inv @ (previous - h)
    reach = JERK_SHARE * rate * dt * np.diag(M_inv)
    return a0 - reach, a0 + reach

