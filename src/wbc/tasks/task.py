"""The task interface: a weighted least-squares objective on the joint accelerations."""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING


if TYPE_CHECKING:
    import numpy as np

    from wbc.objective import Objective, Residual
    from wbc.spec import TaskSpec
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
        revision: Counts the assignments to the task's attributes (gains,
            targets, weight): the compiled step re-reads the parameters of a
            task whose revision changed (an array changed in place is not
            seen: assign a new one).
    """

    #: Attributes that change at every evaluation without being parameters (no :attr:`revision` bump).
    volatile_attributes: frozenset[str] = frozenset({"wrench", "_wrench", "revision"})

    #: Counts the assignments to the parameters of every task: a compiled step that saw the same
    #: count last step knows no task changed, without asking each one.
    edits: int = 0

    def __setattr__(self, name: str, value: object) -> None:
        """Set an attribute; a parameter (anything not volatile) bumps :attr:`revision` and :attr:`edits`."""
        object.__setattr__(self, name, value)
        if name not in self.volatile_attributes:
            object.__setattr__(self, "revision", self.__dict__.get("revision", 0) + 1)
            Task.edits += 1

    @property
    def targets_in_python(self) -> bool:
        """Whether the compiled step must call :meth:`compiled_targets` each step; the default has no targets."""
        return False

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

    def compiled_spec(self) -> TaskSpec | None:
        """What the compiled assembly needs to know of the task (:mod:`wbc.spec`), or ``None`` if it has no compiled form."""
        return None

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write the task's parameters at time ``t`` [s] into its row ``out`` (layout: :mod:`wbc.spec`).

        ``rotation`` is the task frame's orientation this step (frame to world),
        ``None`` for a joint task.

        Raises:
            TaskDefinitionError: The task has no compiled form.
        """
        from wbc.exceptions import TaskDefinitionError

        msg = f"{type(self).__name__} has no compiled form (compiled_spec() is None)"
        raise TaskDefinitionError(msg)

    def compiled_targets(self, t: float, out: np.ndarray) -> None:
        """Write what changes with time alone (a reference's target at ``t``) into ``out``; the default has none."""

    @property
    def compiled_ready(self) -> bool:
        """Whether :meth:`compiled_inputs` can write the task's numbers now.

        ``False`` while the task's ``target`` attribute is ``None`` (a target not set yet, which the general
        path's first step sets where the robot is); a task without one is always ready.
        """
        return getattr(self, "target", True) is not None

    def bind_compiled_row(self, out: np.ndarray) -> None:
        """The compiled step keeps the task's parameter row at ``out`` from now on; the default keeps nothing there.

        A task with state the kernel updates in place (the CoM task's integrator) moves that state into ``out``.
        """

    def compute_objective(self, state: RobotState, t: float) -> Objective:
        r"""Return the task's weighted cost :math:`\tfrac{w}{2} r^T W r` as ``(H, c)``."""
        return self.compute_residual(state, t).objective(self.weight)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(weight={self.weight:g}, priority={self.priority})"
