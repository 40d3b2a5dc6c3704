"""Helpers shared by the ``wbc`` subcommands: one-line errors, checked numbers, the robot options."""

from __future__ import annotations

import sys

import argparse
import contextlib
import math
import signal
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from wbc._io import json_safe
from wbc.exceptions import WbcError

__all__ = [
    "Parser", "add_robot_options", "describe_force", "finite", "integer", "interruptible", "json_safe",
    "nonnegative", "positive", "robot_from_args",
]

#: Exit status of a run stopped by Ctrl-C (128 + SIGINT), the shell's convention.
INTERRUPTED = 130

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from wbc.robot import Robot


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, with no usage dump."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(kind: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            msg = f"not a number: {text!r}"
            raise argparse.ArgumentTypeError(msg) from None
        if not math.isfinite(value):
            msg = f"must be finite, got {text!r}"
            raise argparse.ArgumentTypeError(msg)
        if kind == "positive" and value <= 0.0:
            msg = f"must be > 0, got {text}"
            raise argparse.ArgumentTypeError(msg)
        if kind == "nonnegative" and value < 0.0:
            msg = f"must be >= 0, got {text}"
            raise argparse.ArgumentTypeError(msg)
        return value

    parse.__name__ = f"{kind} number"
    return parse


def integer(minimum: int) -> Callable[[str], int]:
    """Return an argparse type for whole numbers >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            msg = f"not an integer: {text!r}"
            raise argparse.ArgumentTypeError(msg) from None
        if value < minimum:
            msg = f"must be >= {minimum}, got {text}"
            raise argparse.ArgumentTypeError(msg)
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


finite = _number("finite")
positive = _number("positive")
nonnegative = _number("nonnegative")


def add_robot_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--robot`` and ``--ee-frame`` to a subcommand (read back with :func:`robot_from_args`)."""
    from wbc.robots import ROBOTS

    parser.add_argument(
        "--robot", default="panda", metavar="|".join([*ROBOTS, "PATH.urdf"]),
        help=f"the robot: {', '.join(ROBOTS)}, or a URDF file (with --ee-frame) (default: panda)",
    )
    parser.add_argument(
        "--ee-frame", metavar="NAME", default=None,
        help="end-effector link of a --robot PATH.urdf (the controlled frame)",
    )


def robot_from_args(args: argparse.Namespace) -> Robot:
    """Build the robot ``--robot`` and ``--ee-frame`` name (:func:`wbc.robots.by_name`).

    Raises:
        WbcError: An unknown robot or frame (the message lists the choices), or a legged robot (these
            commands drive an arm).
    """
    from wbc.robots import LEGGED_ROBOTS, ROBOTS, by_name

    if args.robot in LEGGED_ROBOTS:
        msg = (f"--robot {args.robot} is a legged robot; this command drives an arm ({', '.join(ROBOTS)} or a "
               f"URDF file): the {args.robot} stands in wbc balance and walks in wbc walk")
        raise WbcError(msg)
    return by_name(args.robot, args.ee_frame)


_AXES = ("x", "y", "z")


def describe_force(force: Any) -> str:
    """A force vector in words, signed: ``"30 N along -x"``, ``"50 N along (0.6, -0.8, 0)"``, ``"0 N"``."""
    force = np.asarray(force, dtype=float)
    magnitude = float(np.linalg.norm(force))
    if magnitude == 0.0:
        return "0 N"
    direction = force / magnitude
    axis = int(np.argmax(np.abs(direction)))
    if abs(direction[axis]) > 1.0 - 1e-12:
        return f"{magnitude:g} N along {'-' if direction[axis] < 0 else '+'}{_AXES[axis]}"
    return f"{magnitude:g} N along ({', '.join(f'{c:.3g}' for c in direction + 0.0)})"


@contextlib.contextmanager
def interruptible(request: Callable[[], None]) -> Iterator[list[bool]]:
    """Within the block, the first Ctrl-C calls ``request`` (the run stops at its next step).

    A second Ctrl-C interrupts at once (``KeyboardInterrupt``, which the
    ``wbc`` command turns into exit 130 without a traceback). The handler
    before the block is restored after it. Yields a one-element list whose
    item turns ``True`` once Ctrl-C came.
    """
    came = [False]

    def handler(signum: int, frame: Any) -> None:
        came[0] = True
        request()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: no handler, Ctrl-C stays a KeyboardInterrupt
        yield came
        return
    try:
        yield came
    finally:
        signal.signal(signal.SIGINT, previous)


def nothing_ran(command: str, aborted: Exception | None, log: Any) -> int | None:
    """The exit status of a run that took no step (an error or a Ctrl-C before the first), with its line; else ``None``."""
    if len(log.t) > 0:
        return None
    if aborted is not None:
        print(f"wbc {command}: error: {aborted}", file=sys.stderr)
        return 1
    if log.meta.get("stopped_at_s") is not None:
        print(f"wbc {command}: interrupted before the first step; nothing to report", file=sys.stderr)
        return INTERRUPTED
    return None
