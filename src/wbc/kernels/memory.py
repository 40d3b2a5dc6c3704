"""Arrays a compiled step reads in place, by their address: Pinocchio's buffers, and views without a reference count.

A compiled call costs per array argument: numba types it, and wraps it in a
reference-counted handle (an allocation) for the call. Pinocchio's buffers
that a step reads (``data.M``, ``data.nle``, ``data.J``, ``data.dJ``, the
joints' poses) sit at fixed addresses for the life of their ``pin.Data``
(Pinocchio sizes them once, in ``createData``), so a step's integer table
carries their addresses, taken when the step is built, and the kernel views
them here. The holder (:class:`wbc.compiled_stack.CompiledStack`) keeps the
``pin.Data`` alive as long as the table.

The same views serve the step's own arrays: a view made from an address owns
no reference count, so the slices the kernel takes of it cost no atomic
increment and decrement each (numba's views of an argument share its count).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.numpy_support import carray, farray


@intrinsic
def _pointer(typingctx, address):  # type: ignore[no-untyped-def]
    """The integer ``address`` as a ``void*`` (for numba's ``carray``)."""
    if not isinstance(address, types.Integer):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(address), codegen


@njit(cache=True, inline="always")
def floats(address: int, shape: tuple[int, ...]) -> np.ndarray:  # pragma: no cover - compiled
    """The C-ordered float64 array of ``shape`` at ``address``."""
    return carray(_pointer(address), shape, np.float64)  # type: ignore[call-arg]


@njit(cache=True, inline="always")
def floats_f(address: int, shape: tuple[int, ...]) -> np.ndarray:  # pragma: no cover - compiled
    """The Fortran-ordered (column-major, as Eigen's) float64 array of ``shape`` at ``address``."""
    return farray(_pointer(address), shape, np.float64)  # type: ignore[call-arg]


@njit(cache=True, inline="always")
def ints(address: int, shape: tuple[int, ...]) -> np.ndarray:  # pragma: no cover - compiled
    """The C-ordered int64 array of ``shape`` at ``address``."""
    return carray(_pointer(address), shape, np.int64)  # type: ignore[call-arg]


def address(array: np.ndarray) -> int:
    """The address of ``array``'s first element (what the views above take)."""
    return int(array.__array_interface__["data"][0])


class Pinned:
    """A compiled step's holder of views of Pinocchio's data (at its addresses, or as numpy views): never copied.

    A copy would read the original's buffers (or, in another process, none),
    and numpy's copy of a view is no longer a view of the workspace the
    kernel writes: copying or pickling raises, before any step.
    """

    def __reduce__(self) -> tuple:  # type: ignore[type-arg]
        msg = ("a controller's compiled step reads its Pinocchio data in place and cannot be copied or pickled: "
               "build a new controller (wbc.stacks.controller(name, robot, ...)) instead")
        raise TypeError(msg)
