"""Every kernel of :mod:`wbc.kernels` run as plain Python until numba's cache is ready (the first run).

numba compiles a kernel at its first call, holding the interpreter: the
first process after an install waits a minute before its first step.
:func:`use_python` puts each ``@njit`` kernel's *Python twin* in its place:
the kernel's own source (its dispatcher's ``py_func``) on a copy of its
module's globals in which the kernels it calls are twins too, so nothing
compiles: the same code on the same arrays, numpy's arithmetic in place of
LLVM's (both IEEE double, in the same order). The views of an address
(:mod:`wbc.kernels.memory`) are made with :mod:`ctypes`. :func:`use_compiled`
puts the dispatchers back: the next call of each kernel compiles it, or loads
it from numba's on-disk cache once another process
(:mod:`wbc.kernels.background`) has filled it.

The switch is the kernel table itself, with numba's public API only
(:func:`numba.extending.is_jitted`, a dispatcher's ``py_func`` and
``signatures``): each name bound to a kernel in a module of ``wbc`` (the
kernel modules' own names, which ``module.kernel(...)`` reads, and the names
other modules imported with ``from wbc.kernels.x import kernel``) is bound
to the twin while Python serves, and to the dispatcher again after. Modules
imported later are covered by :func:`cover_new_modules` (which
:class:`wbc.QPController` calls when it is built). numba reads a kernel's
globals only when it compiles one, which nothing in this process does while
the twins serve. While they do, each step's kernel twin first calls the
pacer (:func:`pace_with`) that the background compile sets.
"""

from __future__ import annotations

import ctypes
import importlib
import pkgutil
import sys
import threading
import types
from math import prod
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Callable

_PACER: list[Callable[[], None]] = []
_TWINS: dict[int, Any] = {}  # id(dispatcher) -> its Python twin
_KERNELS: dict[int, Any] = {}  # id(dispatcher) -> the dispatcher
_SWAPPED: list[tuple[dict[str, Any], str, Any, Any]] = []  # (module dict, name, dispatcher, twin)
_LOCK = threading.Lock()
_ACTIVE = False


def _view(address: int, shape: tuple[int, ...], kind: type, order: str) -> np.ndarray:
    """The array of ``shape`` at ``address``, of ctypes ``kind``, in ``order`` (what :mod:`wbc.kernels.memory` makes)."""
    dims = tuple(int(s) for s in shape)
    buffer = (kind * prod(dims)).from_address(int(address))
    return np.ctypeslib.as_array(buffer).reshape(dims, order=order)  # type: ignore[call-overload]


def _floats(address: int, shape: tuple[int, ...]) -> np.ndarray:
    return _view(address, shape, ctypes.c_double, "C")


def _floats_f(address: int, shape: tuple[int, ...]) -> np.ndarray:
    return _view(address, shape, ctypes.c_double, "F")


def _ints(address: int, shape: tuple[int, ...]) -> np.ndarray:
    return _view(address, shape, ctypes.c_int64, "C")


def _kernel_modules() -> list[types.ModuleType]:
    import wbc.kernels as package

    return [importlib.import_module(f"{package.__name__}.{m.name}") for m in pkgutil.iter_modules(package.__path__)
            if m.name not in ("interpreted", "background")]


#: The kernels a control step calls once (the compiled steps' own): their twins call the pacer (:func:`pace_with`).
STEP_KERNELS = ("wbc.kernels.assembly.assemble_step", "wbc.kernels.contact.contact_step")


def pace_with(pacer: Callable[[], None] | None) -> None:
    """Call ``pacer`` before each call of a :data:`STEP_KERNELS` twin, once a step, while the twins serve (``None``: no more).

    :class:`wbc.kernels.background.BackgroundCompile` paces the Python steps
    so that they do not take the cores its compile needs.
    """
    _PACER[:] = [] if pacer is None else [pacer]


def _quiet(twin: Any, source: Any) -> Any:
    """``twin`` with numpy's warnings off (numba's kernels do not warn: a float division by zero is inf or NaN).

    It carries the kernel's ``py_func`` (its source function), which
    :func:`wbc.kernels.cached_on_disk` reads, as the dispatcher does, and
    calls the pacer (:func:`pace_with`) first if it is a step's kernel.
    """
    step = f"{source.__module__}.{source.__name__}" in STEP_KERNELS

    def call(*args: Any) -> Any:
        if step and _PACER:
            _PACER[0]()
        with np.errstate(all="ignore"):
            return twin(*args)

    call.__wrapped__ = twin  # type: ignore[attr-defined]
    call.__name__ = twin.__name__
    call.py_func = source  # type: ignore[attr-defined]
    return call


def _build() -> None:
    """Make every kernel's Python twin, once: its source function on a copy of its module's globals, kernels swapped."""
    if _TWINS:
        return
    from numba.extending import is_jitted

    from wbc.kernels import memory

    spaces = []
    inner: dict[int, Any] = {}  # what a twin calls: the other twins, without the warnings guard
    for module in _kernel_modules():
        space = dict(vars(module))
        spaces.append(space)
        for value in vars(module).values():
            if is_jitted(value) and value.py_func.__module__ == module.__name__:
                f = value.py_func
                inner[id(value)] = types.FunctionType(f.__code__, space, f.__name__, f.__defaults__, f.__closure__)
                _KERNELS[id(value)] = value
    for name, twin in (("floats", _floats), ("floats_f", _floats_f), ("ints", _ints)):
        inner[id(getattr(memory, name))] = twin
    for space in spaces:
        for name, value in list(space.items()):
            found = inner.get(id(value))
            if found is not None and _KERNELS.get(id(value)) is value:
                space[name] = found
    sources = {id(getattr(memory, name)): getattr(memory, name).py_func for name in ("floats", "floats_f", "ints")}
    sources.update({k: kernel.py_func for k, kernel in _KERNELS.items()})
    _TWINS.update({k: _quiet(f, sources[k]) for k, f in inner.items()})


def _wbc_modules() -> list[dict[str, Any]]:
    return [vars(m) for name, m in list(sys.modules.items())
            if (name == "wbc" or name.startswith("wbc.")) and isinstance(m, types.ModuleType)
            and name != __name__]


def use_python() -> None:
    """From now on, every name of ``wbc`` bound to a kernel calls its Python twin (see the module).

    Called again, it also covers the modules imported since.
    """
    global _ACTIVE
    _build()
    with _LOCK:
        _ACTIVE = True
        _swap()


def _swap() -> None:
    for space in _wbc_modules():
        for name, value in list(space.items()):
            kernel = _KERNELS.get(id(value))
            if kernel is not None and kernel is value:
                twin = _TWINS[id(value)]
                space[name] = twin
                _SWAPPED.append((space, name, kernel, twin))


def cover_new_modules() -> None:
    """While the twins serve, swap the kernels in the modules of ``wbc`` imported since (else nothing)."""
    with _LOCK:
        if _ACTIVE:
            _swap()


def use_compiled() -> None:
    """Bind every kernel's names to its dispatcher again: its next call compiles it or loads it from the cache."""
    global _ACTIVE
    with _LOCK:
        _ACTIVE = False
        for space, name, kernel, twin in _SWAPPED:
            if space.get(name) is twin:
                space[name] = kernel
        _SWAPPED.clear()


def twin(kernel: Any) -> Any:
    """The Python twin of one ``@njit`` kernel of :mod:`wbc.kernels` (what runs in its place while :func:`active`).

    Raises:
        WbcError: ``kernel`` is not one of them.
    """
    _build()
    found = _TWINS.get(id(kernel))
    if found is None:
        from wbc.exceptions import WbcError

        msg = f"{kernel!r} is not a compiled kernel of wbc.kernels"
        raise WbcError(msg)
    return found


def kernels() -> list[Any]:
    """Every ``@njit`` kernel of :mod:`wbc.kernels` (their dispatchers)."""
    _build()
    return list(_KERNELS.values())


def any_compiled() -> bool:
    """Whether this process has compiled (or loaded from the cache) any kernel of :mod:`wbc.kernels` yet."""
    return any(kernel.signatures for kernel in kernels())


def active() -> bool:
    """Whether the kernels run as Python (:func:`use_python` called, :func:`use_compiled` not since)."""
    return _ACTIVE
