"""Robot descriptions shipped with :mod:`wbc`, and any other from its URDF (:func:`from_urdf`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from wbc.exceptions import TaskDefinitionError, UnknownRobot, UrdfError
from wbc.robots.fr3 import fr3
from wbc.robots.legged import FloatingBaseRobot, g1, go2, legged_from_urdf
from wbc.robots.panda import (
    EE_FRAME,
    PANDA_ACCELERATION_LIMITS,
    PANDA_HOME,
    PANDA_JOINT_DAMPING,
    PANDA_JOINTS,
    PANDA_TORQUE_RATE,
    panda,
    panda_spec,
)
from wbc.robots.ur5 import ur5
from wbc.robots.urdf import UrdfReport, from_urdf, link_names, prepare_urdf
from wbc.robots.xarm7 import xarm7

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.robot import Robot

__all__ = [
    "EE_FRAME",
    "FloatingBaseRobot",
    "LEGGED_ROBOTS",
    "PANDA_ACCELERATION_LIMITS",
    "PANDA_HOME",
    "PANDA_JOINTS",
    "PANDA_JOINT_DAMPING",
    "PANDA_TORQUE_RATE",
    "ROBOTS",
    "UrdfReport",
    "by_name",
    "fr3",
    "g1",
    "go2",
    "legged_from_urdf",
    "from_urdf",
    "link_names",
    "panda",
    "panda_spec",
    "prepare_urdf",
    "ur5",
    "xarm7",
]

#: The shipped robots by name, each a function returning a :class:`~wbc.Robot`.
ROBOTS: dict[str, Callable[[], Robot]] = {"panda": panda, "ur5": ur5, "xarm7": xarm7}
#: The shipped floating-base robots by name (:func:`by_name` takes them too).
LEGGED_ROBOTS: dict[str, Callable[[], Robot]] = {"go2": go2, "g1": g1}


def by_name(name_or_path: str, ee_frame: str | None = None) -> Robot:
    """Return a shipped robot by name, or the robot of a URDF file.

    Args:
        name_or_path: ``panda``, ``ur5``, ``xarm7``, ``go2``, ``g1``, or the
            path of a ``.urdf`` file (an arm's).
        ee_frame: The end-effector link of a URDF file (required for one);
            for a shipped robot, ``None`` or its own end-effector frame.

    Raises:
        UnknownRobot: Neither a shipped robot nor a ``.urdf`` path (the
            message lists the choices).
        UrdfError: No such file, no ``ee_frame`` for a URDF file (the
            message lists its links), or the URDF is refused (:func:`from_urdf`).
        FrameNotFound: ``ee_frame`` is not a link of the URDF (listed).
        TaskDefinitionError: An ``ee_frame`` for a shipped robot other than its own.
    """
    if name_or_path in LEGGED_ROBOTS and ee_frame is None:
        return LEGGED_ROBOTS[name_or_path]()
    if name_or_path in ROBOTS:
        robot = ROBOTS[name_or_path]()
        if ee_frame is not None and ee_frame != robot.ee_frame:
            msg = (f"the end-effector frame is for a URDF file; the {name_or_path} is controlled at "
                   f"{robot.ee_frame!r}, got {ee_frame!r}")
            raise TaskDefinitionError(msg)
        return robot
    path = Path(name_or_path)
    if path.suffix.lower() != ".urdf":
        raise UnknownRobot(str(name_or_path), list(ROBOTS))
    if not path.is_file():
        msg = f"no URDF file {str(path)!r}; the shipped robots: {', '.join(ROBOTS)}"
        raise UrdfError(msg, path=path)
    if ee_frame is None:
        msg = f"{path.name}: give the end-effector link; its links: {', '.join(link_names(path))}"
        raise UrdfError(msg, path=path)
    return from_urdf(path, ee_frame)
