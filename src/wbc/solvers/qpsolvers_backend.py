"""Any back-end of qpsolvers, by its name there (``quadprog``, ``daqp``, ``osqp``, ``proxqp``, ...).

Registered as the bridge to qpsolvers' available back-ends when qpsolvers imports (:mod:`wbc.solvers`).
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from typing import TYPE_CHECKING

import numpy as np
import qpsolvers

from wbc._io import silence_native_stdout

if TYPE_CHECKING:
    from wbc.solvers.level import LevelQP

logger = logging.getLogger(__name__)

_SPARSE_SOLVERS = frozenset({"osqp", "scs", "clarabel", "piqp", "highs", "qpalm"})

#: Back-ends whose C code prints on file descriptor 1 even when not verbose.
_PRINTING_SOLVERS = frozenset({"osqp"})


#: The settings wbc passes to a qpsolvers back-end, by name (none for the others).
QPSOLVERS_SETTINGS: dict[str, dict[str, float | bool]] = {
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
    "osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 20000, "verbose": False},
    "daqp": {},
    "quadprog": {},
}


class QpsolversBackend:
    """Any qpsolvers back-end, by name (settings :data:`QPSOLVERS_SETTINGS`); warm-started from the previous step if allowed."""

    def __init__(self, name: str, warm_start: bool) -> None:
        self.name = name
        self.warm_start = warm_start
        self._last: dict[int, np.ndarray] = {}

    def solve(self, level: int, qp: LevelQP, x0: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        """Solve ``qp``, the QP of ``level`` (:meth:`wbc.solvers.registry.Backend.solve`)."""
        kwargs = dict(QPSOLVERS_SETTINGS.get(self.name, {}))
        last = self._last.get(level)
        if self.warm_start and last is not None and last.shape == qp.c.shape:  # a null space may change size
            kwargs["initvals"] = last
        problem = qp.problem(sparse=self.name in _SPARSE_SOLVERS)
        quiet = silence_native_stdout() if self.name in _PRINTING_SOLVERS else contextlib.nullcontext()
        try:
            with warnings.catch_warnings(), quiet:
                # A failure is reported by the return value; the solvers' own
                # "exited with status ..." warnings would only repeat it.
                warnings.filterwarnings("ignore", message=".*exited with status", category=UserWarning)
                solution = qpsolvers.solve_problem(problem, solver=self.name, **kwargs)
        except Exception as error:  # noqa: BLE001 - each back-end raises its own types
            logger.debug("solver %s raised %s: %s", self.name, type(error).__name__, error)
            return None, -1
        if not solution.found or solution.x is None:
            return None, -1
        self._last[level] = solution.x
        return np.asarray(solution.x), _iterations(solution.extras or {})

    def reset(self) -> None:
        """Drop warm-start data."""
        self._last.clear()


def _iterations(extras: dict[str, object]) -> int:
    """Read the iteration count from a qpsolvers solution's extras (-1 if absent)."""
    info = extras.get("info")
    for value in (getattr(info, "iter", None), extras.get("iterations"), extras.get("iter")):
        if value is not None:
            flat = np.asarray(value).ravel()
            if flat.size:
                return int(flat[0])
    return -1
