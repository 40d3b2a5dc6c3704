"""The task interface: a weighted least-squares objective on the joint accelerations."""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING


if TYPE_CHECKING:
    from wbc.objective import Objective, Residual
    from wbc.state import RobotState


class Task(abc.ABC):
    r"""A control objective, one term of one priority level of the QP.

    A task returns a residual :math:`r = A\ddot q - b` with a metric
    :math:`W`; its cost is :math:`\tfrac{w}{2} r^T W r`. Tasks of the same
    ``priority`` are summed with their weights; a task of a lower level
    (larger ``priority`` number) acts only in the null space of the levels
    above (see :class:`wbc.solve.HierarchicalQP`).

    A task's level and weight belong to the stack it is added to
    (:meth:`wbc.Stack.add`), which sets the two attributes below.

    Attributes:
        weight: Weight :math:`w` within the task's level, > 0 [cost units].
        priority: Level, 0 for the highest; a non-negative integer.
    """

    def __init__(self) -> None:
        self.weight = 1.0
        self.priority = 0

    @property
    def frames(self) -> tuple[int, ...]:
        """Frame ids whose kinematics the task reads from the state."""
        return ()

    @abc.abstractmethod
    def compute_residual(self, state: RobotState, t: float) -> Residual:
        """Return the task's residual at ``state`` and time ``t`` [s].

        ``state`` carries ``M`` and ``M_inv``.
        """

    def compute_objective(self, state: RobotState, t: float) -> Objective:
        r"""Return the task's weighted cost :math:`\tfrac{w}{2} r^T W r` as ``(H, c)``."""
        return self.compute_residual(state, t).objective(self.weight)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(weight={self.weight:g}, priority={self.priority})"
