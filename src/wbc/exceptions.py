"""The whole exception hierarchy of :mod:`wbc`, in one module.

Every error the library raises on purpose derives from :class:`WbcError`, so a
user can catch the library's errors without catching programming mistakes.
Errors caused by bad input also derive from :class:`ValueError`.
"""

from __future__ import annotations

from typing import Any


class WbcError(Exception):
    """Base class of every error raised by :mod:`wbc`."""


class TaskDefinitionError(WbcError, ValueError):
    """A parameter, target, gain or state has the wrong shape, value or range."""


class FrameNotFound(WbcError, ValueError):
    """A frame name is not in the robot model.

    Attributes:
        name: The name that was asked for.
        available: The frame names the model does have.
    """

    def __init__(self, name: str, available: list[str]) -> None:
        self.name = name
        self.available = list(available)
        super().__init__(
            f"frame {name!r} not found in the robot model; available frames: "
            + ", ".join(self.available)
        )


class TargetNotSet(WbcError):
    """A task was evaluated before its target was set."""


class NotWithinLimits(WbcError, ValueError):
    """A joint value lies outside its bounds (a robot's home outside its joint ranges).

    Attributes:
        joint: Name of the joint.
        value: The offending value.
        lower: Lower bound.
        upper: Upper bound.
    """

    def __init__(self, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint = joint
        self.value = value
        self.lower = lower
        self.upper = upper
        super().__init__(
            f"joint {joint!r} value {value:.6g} is outside its limits [{lower:.6g}, {upper:.6g}]"
        )


class NoSolutionFound(WbcError):
    """The QP solver returned no usable solution.

    Attributes:
        problem: The QP that could not be solved (when available).
        solution: The solver's output (when available).
    """

    def __init__(self, message: str, problem: Any = None, solution: Any = None) -> None:
        self.problem = problem
        self.solution = solution
        super().__init__(message)


class SolverNotAvailable(WbcError, ValueError):
    """A QP solver name is unknown or the solver is not installed.

    Attributes:
        solver: The name that was asked for.
        available: The solver names that can be used.
    """

    def __init__(self, solver: str, available: list[str]) -> None:
        self.solver = solver
        self.available = list(available)
        super().__init__(
            f"QP solver {solver!r} is not available; available solvers: "
            + ", ".join(self.available)
            + " (other qpsolvers back-ends install with e.g. `pip install qpsolvers[open_source_solvers]`)"
        )


class UnknownStack(WbcError, ValueError):
    """A stack or controller name is not in the registry, :data:`wbc.stacks.REGISTRY`.

    Attributes:
        stack: The name that was asked for.
        available: The registered names.
    """

    def __init__(self, stack: str, available: list[str]) -> None:
        self.stack = stack
        self.available = list(available)
        super().__init__(f"unknown stack {stack!r}; available stacks: {', '.join(self.available)}")


class UrdfError(WbcError, ValueError):
    """A URDF cannot be turned into a robot: unreadable, or a joint or link :func:`wbc.robots.from_urdf` refuses.

    Attributes:
        path: The URDF file.
        joint: The joint the error is about, or ``None``.
    """

    def __init__(self, message: str, path: Any = None, joint: str | None = None) -> None:
        self.path = path
        self.joint = joint
        super().__init__(message)


class UnknownRobot(WbcError, ValueError):
    """A robot name is neither a shipped robot nor a URDF file.

    Attributes:
        name: The name that was asked for.
        available: The shipped robots' names.
    """

    def __init__(self, name: str, available: list[str]) -> None:
        self.name = name
        self.available = list(available)
        super().__init__(
            f"unknown robot {name!r}; available: {', '.join(self.available)}, or the path of a .urdf file"
        )
