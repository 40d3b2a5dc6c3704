"""The registry of QP back-ends: each back-end module is registered when its package imports (:mod:`wbc.solvers`).

A back-end whose package is missing is simply not registered, the way
qpsolvers does it: :func:`available_solvers` lists the registered ones, the
native back-ends first (in the order they were registered), then the
back-ends of qpsolvers (the bridge, :mod:`wbc.solvers.qpsolvers_backend`),
sorted.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from wbc.exceptions import SolverNotAvailable

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable

    import numpy as np

    from wbc.solvers.level import LevelQP

#: Name of the native proxsuite backend (one problem per level, updated in
#: place and warm-started from the previous step).
NATIVE_PROXSUITE = "proxsuite"

#: Name of the native DAQP backend (called directly, without qpsolvers).
NATIVE_DAQP = "daqp-native"


#: Why a back-end reached through qpsolvers is not real-time (measured: docs/performance.md,
#: ``benchmarks/osqp_in_place.py``); :func:`realtime` is false for every bridged back-end.
NOT_REALTIME_REASON = {
    "osqp": "OSQP's ADMM at wbc's accuracy (eps 1e-7) takes milliseconds: p99 4.6 ms a QP even updated in place",
    "proxqp": "qpsolvers' proxqp sets the problem up at every call and takes no infeasibility threshold",
}


def realtime(name: str) -> bool:
    """Whether the back-end ``name`` is held to the 1 ms control period (the native ones; not those through qpsolvers)."""
    return name in _NATIVE


def not_realtime_reason(name: str) -> str:
    """Why the back-end ``name`` is not real-time ('' for a native one)."""
    if realtime(name):
        return ""
    return NOT_REALTIME_REASON.get(name, "reached through qpsolvers: set up at every call, its iterations unbounded")


class Backend(Protocol):
    """What :class:`~wbc.solvers.hierarchy.HierarchicalQP` asks of a back-end."""

    def solve(self, level: int, qp: LevelQP, x0: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        """Solve ``qp`` (the QP of ``level``, -1 the equality-first one; ``x0`` a feasible point or ``None``).

        Returns the solution (``None``: none found) and the solver's iterations.
        """

    def reset(self) -> None:
        """Drop warm-start data."""


_NATIVE: dict[str, Callable[[str, float, bool], Backend]] = {}
_BRIDGES: list[tuple[Callable[[], Iterable[str]], Callable[[str, float, bool], Backend]]] = []


def register(name: str, factory: Callable[[str, float, bool], Backend]) -> None:
    """Register a native back-end under ``name``: ``factory(name, eps_abs, warm_start)`` makes one."""
    _NATIVE[name] = factory


def register_bridge(names: Callable[[], Iterable[str]], factory: Callable[[str, float, bool], Backend]) -> None:
    """Register a bridge to another library's back-ends: ``names()`` lists them, ``factory`` makes one by name."""
    _BRIDGES.append((names, factory))


def bridged_solvers() -> list[str]:
    """The back-ends reached through a bridge (qpsolvers' available ones), sorted."""
    return sorted(name for names, _ in _BRIDGES for name in names())


def available_solvers() -> list[str]:
    """Return the solver names :class:`~wbc.solvers.hierarchy.HierarchicalQP` accepts."""
    return [*_NATIVE, *bridged_solvers()]


def check_solver(name: str) -> str:
    """Return ``name`` if it is an available solver.

    Raises:
        SolverNotAvailable: Unknown or not installed; the message lists the available ones.
    """
    if not isinstance(name, str) or name not in available_solvers():
        raise SolverNotAvailable(name if isinstance(name, str) else repr(name)[:80], available_solvers())
    return name


def create_backend(name: str, eps_abs: float, warm_start: bool) -> Backend:
    """A new back-end of the registered solver ``name`` (checked by :func:`check_solver` before)."""
    factory = _NATIVE.get(name)
    if factory is None:
        factory = next(make for names, make in _BRIDGES if name in names())
    return factory(name, eps_abs, warm_start)
