"""Footsteps from a CSV file, validated up front: one clear line per problem, naming the line.

The file has the header ``side,x,y,yaw`` and one row per step, in the
order taken: ``side`` is ``left`` or ``right``, ``x, y`` [m] and ``yaw``
[rad] the sole's pose in the frame of the starting stance (origin midway
between the starting soles, x forward, y to the left; the starting soles at
``(0, ±w/2, 0)``). Steps alternate feet (two steps of the same foot in a
row are refused: the double-support timing assumes alternation), and each
must pass :meth:`StepLimits.violation <wbc.locomotion.footsteps.StepLimits.violation>`
against the other foot's latest sole: no crossing, nothing beyond reach.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.footsteps import Footstep, Side, StepLimits, compose

__all__ = ["HEADER", "footsteps_from_csv"]

#: The required header.
HEADER = ("side", "x", "y", "yaw")


def footsteps_from_csv(
    path: str | Path,
    *,
    step_duration: float,
    double_support: float = 0.0,
    limits: StepLimits | None = None,
    origin: np.ndarray | None = None,
    t0: float = 0.0,
) -> tuple[Footstep, ...]:
    """Read and check a footstep file; the steps are returned in the world, timed like :func:`plan_footsteps`.

    Args:
        path: The CSV file.
        step_duration: Touchdown to touchdown [s], > ``double_support``.
        double_support: Both feet down after each touchdown [s], >= 0.
        limits: The reach limits (and the starting separation); default :class:`StepLimits()`.
        origin: The starting stance frame's pose in the world (x, y, yaw) [m, m, rad]; default the world's.
        t0: When the first step's double support begins [s].

    Raises:
        TaskDefinitionError: Unreadable file, bad header, or a bad row (the message gives its line).
    """
    limits = StepLimits() if limits is None else limits
    T = scalar("step_duration", step_duration, minimum=0.0, strict_minimum=True)
    t_ds = scalar("double_support", double_support, minimum=0.0)
    if t_ds >= T:
        msg = f"double_support must be < step_duration {T:g} s, got {t_ds:g}"
        raise TaskDefinitionError(msg)
    frame = np.zeros(3) if origin is None else vector("origin", origin, 3)
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as error:
        msg = f"{path}: cannot read the footstep file ({error.strerror})"
        raise TaskDefinitionError(msg) from None
    header = tuple(cell.strip().lower() for cell in rows[0]) if rows else ()
    if header != HEADER:
        msg = f"{path} line 1: the header must be {','.join(HEADER)}, got {','.join(rows[0]) if rows else 'an empty file'}"
        raise TaskDefinitionError(msg)
    w = limits.foot_separation
    soles = {Side.LEFT: np.array([0.0, w / 2, 0.0]), Side.RIGHT: np.array([0.0, -w / 2, 0.0])}
    previous: Side | None = None
    steps: list[Footstep] = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        where = f"{path} line {line}"
        if len(row) != len(HEADER):
            msg = f"{where}: expected 4 fields side,x,y,yaw, got {len(row)}: {','.join(row)}"
            raise TaskDefinitionError(msg)
        try:
            side = Side(row[0].strip().lower())
        except ValueError:
            msg = f"{where}: unknown side {row[0].strip()!r}, expected 'left' or 'right'"
            raise TaskDefinitionError(msg) from None
        try:
            pose = np.array([float(cell) for cell in row[1:]])
        except ValueError:
            msg = f"{where}: x, y, yaw must be numbers [m, m, rad], got {','.join(row[1:])}"
            raise TaskDefinitionError(msg) from None
        if not np.all(np.isfinite(pose)):
            msg = f"{where}: x, y, yaw must be finite, got {','.join(row[1:])}"
            raise TaskDefinitionError(msg)
        if side is previous:
            msg = f"{where}: two {side.value} steps in a row, expected the feet to alternate"
            raise TaskDefinitionError(msg)
        problem = limits.violation(side, soles[side.other], pose)
        if problem is not None:
            msg = f"{where}: {problem}"
            raise TaskDefinitionError(msg)
        soles[side], previous = pose, side
        k = len(steps)
        world = compose(frame, pose)
        steps.append(Footstep(side, *map(float, world), t0 + k * T + t_ds, t0 + (k + 1) * T))
    if not steps:
        msg = f"{path}: no steps after the header"
        raise TaskDefinitionError(msg)
    return tuple(steps)
