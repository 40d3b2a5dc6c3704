"""The task stack: which task sits at which priority level, with which weight, under which limits."""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any, TypeVar

from wbc._validation import scalar
from wbc.exceptions import TaskDefinitionError
from wbc.limits import Limit, default_limits
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.contacts import Contact
    from wbc.robot import Robot

T = TypeVar("T", bound=Task)

# Which stack each task and limit belongs to: they hold per-run state (a
# wrench, an integral, the previous torque), so each serves one stack.
_OWNER: weakref.WeakKeyDictionary[Task | Limit | Contact, Stack] = weakref.WeakKeyDictionary()


class Stack:
    r"""The tasks of one controller, each with a priority level and a weight, and the limits they share.

    Level 0 is served first; a task of level :math:`k` acts only in the null
    space of levels :math:`0..k-1` (a strict, lexicographic hierarchy). Tasks
    of one level are summed with their weights. Limits hold at every level.

    Contacts are declared on the stack too (:meth:`add_contact`), the way
    TSID's formulation and PlaCo's solver take them: a floating-base robot's
    stack holds its feet, and the controller's decision variables (the joint
    accelerations, plus the active contacts' forces) follow from what the
    stack holds. :meth:`set_contact_active` switches one at run time.

    Example:
        >>> stack = Stack(robot)                          # default limits
        >>> ee = stack.add(OSCTask(robot, stiffness=1500.0), priority=0)
        >>> stack.add(PostureTask(robot, stiffness=10.0), priority=1)
        >>> legs = Stack(wbc.go2())                       # a floating base: no limits, its contact QP holds them
        >>> for foot in wbc.foot_contacts(legs.robot):
        ...     legs.add_contact(foot)

    Args:
        robot: The robot every task, limit and contact is built for.
        limits: Hard constraints; default :func:`wbc.limits.default_limits`
            (torque with the robot's torque-rate band, viable joint position,
            joint velocity; none on a floating base, whose contact QP holds its
            torque and joint-position rows itself). ``[]`` for none.

    Raises:
        TaskDefinitionError: ``limits`` is not a sequence of limits.
    """

    def __init__(self, robot: Robot, limits: Sequence[Limit] | None = None) -> None:
        self.robot = robot
        self._tasks: list[Task] = []
        self._contacts: list[Contact] = []
        self.limits: list[Limit] = default_limits(robot) if limits is None else _checked_limits(limits)
        for limit in self.limits:
            if limit in _OWNER:
                msg = f"limit {limit!r} is already in another stack: build one limit object per stack"
                raise TaskDefinitionError(msg)
        for limit in self.limits:
            _OWNER[limit] = self

    def add(self, task: T, priority: int = 0, weight: float = 1.0) -> T:
        """Add ``task`` at level ``priority`` with ``weight`` and return it.

        Args:
            task: The task; it must not belong to another stack.
            priority: Level, a non-negative integer, 0 for the highest.
            weight: Weight within the level, > 0 [cost units].

        Raises:
            TaskDefinitionError: Not a task, a task already in a stack, a bad
                priority or weight.
        """
        if not isinstance(task, Task):
            msg = f"task must be a Task, got {type(task).__name__} ({task!r})"
            raise TaskDefinitionError(msg)
        owner = _OWNER.get(task)
        if owner is not None:
            where = "this stack" if owner is self else "another stack"
            msg = f"task {task!r} is already in {where}: build one task object per stack"
            raise TaskDefinitionError(msg)
        if isinstance(priority, bool) or not isinstance(priority, int) or priority < 0:
            msg = f"priority must be a non-negative integer, got {priority!r}"
            raise TaskDefinitionError(msg)
        task.weight = scalar("weight", weight, minimum=0.0, strict_minimum=True)
        task.priority = priority
        _OWNER[task] = self
        self._tasks.append(task)
        return task

    def set_weight(self, task: Task, weight: float) -> None:
        """Change the weight of a task of this stack.

        Raises:
            TaskDefinitionError: ``task`` is not in this stack, or a bad weight.
        """
        if _OWNER.get(task) is not self:
            msg = f"task {task!r} is not in this stack"
            raise TaskDefinitionError(msg)
        task.weight = scalar("weight", weight, minimum=0.0, strict_minimum=True)

    def add_contact(self, contact: Contact) -> Contact:
        """Add ``contact`` (a :class:`wbc.PointContact` or :class:`wbc.SoleContact`) and return it.

        Raises:
            TaskDefinitionError: Not a contact, one already in a stack, a name
                another contact of the stack has, a fixed-base robot (its
                contacts are not modelled yet), or a frame the robot lacks.
        """
        from wbc.contacts import Contact

        if not isinstance(contact, Contact):
            msg = f"contact must be a wbc.PointContact or wbc.SoleContact, got {type(contact).__name__} ({contact!r})"
            raise TaskDefinitionError(msg)
        if not self.robot.floating:
            msg = f"contacts need a floating base; the {self.robot.name} is fixed (use a HybridForceTask for a surface)"
            raise TaskDefinitionError(msg)
        owner = _OWNER.get(contact)
        if owner is not None:
            where = "this stack" if owner is self else "another stack"
            msg = f"contact {contact.name!r} is already in {where}: build one contact object per stack"
            raise TaskDefinitionError(msg)
        if any(c.name == contact.name for c in self._contacts):
            msg = f"contacts must have distinct names, {contact.name!r} repeats"
            raise TaskDefinitionError(msg)
        contact.bind(self.robot.pin_model)
        _OWNER[contact] = self
        self._contacts.append(contact)
        return contact

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """The contacts, in the order added (active or not)."""
        return tuple(self._contacts)

    def contact(self, name: str) -> Contact:
        """The contact named ``name``.

        Raises:
            TaskDefinitionError: No such contact (the message lists them).
        """
        for contact in self._contacts:
            if contact.name == name:
                return contact
        msg = f"no contact {name!r}; the contacts are {[c.name for c in self._contacts]}"
        raise TaskDefinitionError(msg)

    def set_contact_active(self, name: str, active: bool) -> None:
        """Switch a contact on (anchored where it is at the next step) or off (its force leaves the QP).

        Raises:
            TaskDefinitionError: No such contact.
        """
        contact = self.contact(name)
        if active:
            contact.activate()
        else:
            contact.deactivate()

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The tasks, by level then in the order added."""
        return tuple(sorted(self._tasks, key=lambda task: task.priority))

    @property
    def levels(self) -> list[list[Task]]:
        """The tasks grouped by level, level 0 first.

        Raises:
            TaskDefinitionError: The stack is empty, or a level between two
                used ones is empty (priorities 0 and 2 without 1).
        """
        if not self._tasks:
            msg = "the stack has no task: add one with stack.add(task, priority=0)"
            raise TaskDefinitionError(msg)
        used = sorted({task.priority for task in self._tasks})
        if used != list(range(len(used))):
            missing = sorted(set(range(used[-1] + 1)) - set(used))
            msg = f"priorities must be consecutive from 0, got {used} (level {missing[0]} is empty: no task at priority {missing[0]})"
            raise TaskDefinitionError(msg)
        return [[task for task in self._tasks if task.priority == p] for p in used]

    def __len__(self) -> int:
        return len(self._tasks)

    def __repr__(self) -> str:
        entries = ", ".join(f"{task!r}@{task.priority}" for task in self.tasks)
        contacts = f", contacts={list(self._contacts)!r}" if self._contacts else ""
        return f"Stack([{entries}], limits={self.limits!r}{contacts})"


def stack_of(robot: Robot, levels: Sequence[Sequence[Task] | Task], limits: Sequence[Limit] | None = None) -> Stack:
    """Return a :class:`Stack` with ``levels[k]`` (a task or a list of tasks) at priority ``k``, weight 1.

    Shorthand for a stack whose weights are all 1: ``stack_of(robot, [osc,
    posture])`` is ``Stack(robot)`` then ``add(osc, 0)`` and ``add(posture, 1)``.
    """
    stack = Stack(robot, limits)
    for priority, level in enumerate(levels):
        for task in (level,) if isinstance(level, Task) else level:
            stack.add(task, priority=priority)
    return stack


def _checked_limits(limits: Any) -> list[Limit]:
    if isinstance(limits, (str, bytes)) or not hasattr(limits, "__iter__"):
        msg = f"limits must be a sequence of Limit objects, got {limits!r}"
        raise TaskDefinitionError(msg)
    out = list(limits)
    for i, limit in enumerate(out):
        if not isinstance(limit, Limit):
            msg = f"limits[{i}] must be a Limit, got {type(limit).__name__} ({limit!r})"
            raise TaskDefinitionError(msg)
    return out
