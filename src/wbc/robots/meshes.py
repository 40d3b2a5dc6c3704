"""Where a URDF and its meshes are: example-robot-data's files, ``package://`` folders, mesh paths.

A mesh in a format MuJoCo does not decode (:data:`MUJOCO_MESH_FORMATS`) is left out
of the plant by :func:`wbc.robots.urdf.prepare_urdf`.
"""

from __future__ import annotations

import os
from functools import cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from typing import TYPE_CHECKING

from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from collections.abc import Iterable, Sequence

#: Mesh formats MuJoCo decodes (lower-case suffixes).
MUJOCO_MESH_FORMATS = (".stl", ".obj")


@cache
def example_robot_data_dir() -> Path:
    """Return the ``share/example-robot-data/robots`` folder example-robot-data installs.

    Raises:
        WbcError: example-robot-data is not installed.
    """
    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        msg = "example-robot-data is not installed: pip install example-robot-data"
        raise WbcError(msg) from None
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def example_robot_data_urdf(relative: str) -> Path:
    """Return a URDF shipped by example-robot-data, e.g. ``"ur_description/urdf/ur5_robot.urdf"``.

    Raises:
        WbcError: example-robot-data is not installed, or has no such file.
    """
    path = example_robot_data_dir() / relative
    if not path.is_file():
        msg = f"{relative} not found under {example_robot_data_dir()}; reinstall example-robot-data"
        raise WbcError(msg)
    return path


def package_roots(urdf: Path, extra: Iterable[str | Path] = ()) -> list[Path]:
    """Folders a ``package://NAME/...`` path is looked up in, first match wins.

    The ``extra`` folders, the URDF's ancestors (a URDF inside its package),
    ``ROS_PACKAGE_PATH``, and example-robot-data's ``share`` and ``robots``
    folders (``package://example-robot-data/robots/...`` and
    ``package://ur_description/...`` both resolve there).
    """
    roots = [Path(p) for p in extra]
    roots += list(urdf.resolve().parents)
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    try:
        robots = example_robot_data_dir()
        roots += [robots.parent.parent, robots]
    except WbcError:
        pass
    return roots


def resolve_mesh(filename: str, urdf: Path, roots: Sequence[Path]) -> Path | None:
    """Return the file a URDF mesh ``filename`` names, or ``None`` if none exists.

    ``package://NAME/rest`` is ``ROOT/NAME/rest`` for the first of ``roots``
    where it exists; ``file://`` is stripped; a relative path is taken from the
    URDF's folder.
    """
    if filename.startswith("package://"):
        rest = filename[len("package://") :].lstrip("/")  # ``package:///NAME/...`` (Talos's) as ``package://NAME/...``
        for root in roots:
            candidate = root / rest
            if candidate.is_file():
                return candidate.resolve()
        return None
    path = Path(filename.removeprefix("file://"))
    path = path if path.is_absolute() else urdf.parent / path
    return path.resolve() if path.is_file() else None
