"""The bench's progress bar: one line on stderr, with a time estimate that follows each row's own pace."""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING, TextIO

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["ProgressBar"]


class ProgressBar:
    """A one-line progress bar on a text stream (stderr by default), with a time estimate that follows the rows.

    On a terminal the line is redrawn in place; elsewhere (a log file, a
    pipe) one line is written per finished row, so logs stay readable.

    The time left is the steps left of each row times that row's own pace: the
    median time per step of its chunks of 100 steps so far (so one slow step,
    a set-up or a page fault, moves it by a chunk's worth, not by its own
    length), for a row not yet begun the pace of the rows on its solver so far,
    else the median of every row's, plus each row's set-up as measured.

    Args:
        total: Number of steps of the whole benchmark.
        stream: Where to draw; default ``sys.stderr``.
        width: Bar width [characters].
        plan: The rows' labels in the order they run (a label repeated for a
            repeated row), each of ``total / len(plan)`` steps; ``None``: the
            estimate is the pace of the steps so far.
    """

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30,
                 plan: Sequence[str] | None = None) -> None:
        self.total = max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.done = 0
        self.label = ""
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start = time.monotonic()
        self._drawn = 0.0
        self.plan = list(plan) if plan else []
        self._row_steps = self.total / len(self.plan) if self.plan else float(self.total)
        self._rows_done = 0  # rows of the plan finished
        self._row_done_steps = 0  # steps of the current row
        self._mark = self._start  # when the last chunk ended
        self._paces: dict[str, list[float]] = {}  # seconds per step of each chunk but a row's first, by row label
        self._first: list[tuple[str, float, int]] = []  # each row's first chunk: label, seconds, steps

    def advance(self, steps: int, label: str | None = None) -> None:
        """Count ``steps`` more steps done (redraw at most 10 times a second)."""
        steps = int(steps)
        self.done = min(self.done + steps, self.total)
        if label is not None:
            self.label = label
        now = time.monotonic()
        if steps > 0:
            seconds = now - self._mark
            if self._row_done_steps == 0:  # a row's first chunk carries its set-up
                self._first.append((self.label, seconds, steps))
            else:
                self._paces.setdefault(self.label, []).append(seconds / steps)
            self._row_done_steps += steps
        self._mark = now
        if self._tty and (now - self._drawn > 0.1 or self.done == self.total):
            self._drawn = now
            self.stream.write("\r" + self._line())
            self.stream.flush()

    def row_done(self, label: str) -> None:
        """Report a finished row (one line when not on a terminal)."""
        self._rows_done += 1
        self._row_done_steps = 0
        self._mark = time.monotonic()
        if not self._tty:
            self.stream.write(self._line(label) + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self._tty:
            self.stream.write("\r" + self._line() + "\n")
            self.stream.flush()

    def seconds_left(self) -> float:
        """The estimated time to the end [s] (NaN before any step)."""
        paces = [p for row in self._paces.values() for p in row]
        if not paces:  # the first chunks only: set-up and steps together
            paces = [seconds / steps for _, seconds, steps in self._first]
        if not paces:
            return float("nan")
        every = float(np.median(paces))
        if not self.plan:
            return (self.total - self.done) * every
        # A row's set-up: its first chunk's time beyond its steps at the row's pace.
        setups = [max(seconds - steps * self._pace(label, every), 0.0) for label, seconds, steps in self._first]
        setup = float(np.median(setups)) if setups else 0.0
        left = 0.0
        for i, label in enumerate(self.plan[self._rows_done:]):
            begun = i == 0 and self._row_done_steps > 0
            left += (self._row_steps - (self._row_done_steps if begun else 0)) * self._pace(label, every)
            left += 0.0 if begun else setup
        return left

    def _pace(self, label: str, every: float) -> float:
        """Seconds per step of row ``label``: its own, else its solver's rows', else ``every``."""
        own = self._paces.get(label)
        if own:
            return float(np.median(own))
        solver = solver_of(label)
        same = [p for name, paces in self._paces.items() if solver_of(name) == solver for p in paces]
        return float(np.median(same)) if same and solver else every

    def _line(self, label: str | None = None) -> str:
        share = self.done / self.total
        filled = int(round(share * self.width))
        eta = self.seconds_left()
        eta_text = f"{eta:4.0f} s left" if math.isfinite(eta) else "   ? s left"
        text = label if label is not None else self.label
        return f"wbc bench [{'#' * filled}{'.' * (self.width - filled)}] {share * 100:5.1f} % {eta_text}  {text:<32}"


def solver_of(label: str) -> str:
    """The solver of a row's label (``osc/proxqp (cold)``: ``proxqp``), or ``""``."""
    if "/" not in label:
        return ""
    return label.split("/", 1)[1].split(" ", 1)[0]
