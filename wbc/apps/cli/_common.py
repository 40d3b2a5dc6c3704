"""Helpers shared by the ``wbc`` subcommands: one-line errors and checked numbers."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, NoReturn

from wbc._io import json_safe

__all__ = ["Parser", "finite", "integer", "json_safe", "nonnegative", "positive"]

if TYPE_CHECKING:
    from collections.abc import Callable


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
