r"""The compiled contact step's two packed arrays (:func:`wbc.kernels.contact.contact_step`): ``plan`` and ``store``.

A compiled call costs per array argument (numba types it and wraps it in a
reference-counted handle), and an array made inside the step is an
allocation. So the step takes two arrays, laid out once per set of active
contacts by :func:`lay_out` (:class:`wbc.compiled_contact.CompiledContactQP`
keeps one per layout) and viewed at their addresses (:mod:`wbc.kernels.memory`):

* ``plan`` (int64): the sizes (``S_*`` of :mod:`wbc.kernels.contact_layout`,
  first, so that the rows' kernels read ``plan`` as their ``sizes``), the
  table sizes, the addresses of Pinocchio's buffers the step reads
  (``data.M``, ``data.nle``, ``data.J``, ``data.dJ``, ``data.Jcom``,
  ``data.Ag``, ``data.dAg``), the mode (``M_*``), the offset of every float
  region in ``store`` (:data:`FLOATS`), then the tables (tasks, levels,
  contacts) and the levels' integer scratch;
* ``store`` (float64): every region of :data:`FLOATS`: the parameters, the
  frames, the outputs the solver and the controller read (``Z``, ``Az``,
  ``Hs``, ``x``, ``tau`` ...) and every intermediate of the step, so the step
  allocates nothing (but on the rare paths of a rank-deficient level: an
  eigen-decomposition, as :mod:`wbc.kernels.hierarchy` documents).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbc.kernels.hierarchy import closed_form_work
from wbc.kernels.memory import floats, floats_f, ints

#: ``plan``'s header after the sizes (``S_NV`` .. ``S_NQ``, 0 .. 8): the numbers of tasks, levels, active contacts,
#: frame slots and inequality rows, then the addresses of Pinocchio's buffers, then the mode (``M_*``, 3 entries).
(P_TASKS, P_LEVELS, P_CONTACTS, P_FRAMES, P_INEQ, A_M, A_NLE, A_J, A_DJ, A_JCOM, A_AG, A_DAG) = range(9, 21)
P_MODE = 21
#: Where ``plan``'s float offsets start (one per region of :data:`FLOATS`, and the end).
P_FLOATS = P_MODE + 3

#: The regions of ``store``, in order (their sizes: :func:`float_sizes`).
FLOATS = ("params", "frames", "masks", "com", "xp", "Z", "Az", "bz", "Hs", "cs", "Cz", "lower", "upper", "bounds",
          "lb", "x", "tau", "Jc", "M", "Rb", "rhs", "vectors", "Rerr", "A0", "b0", "QR", "reflectors", "reflect",
          "y", "Y", "Ax", "bx", "e3", "Rd", "Rrel", "prel", "error6", "prefix", "z", "closed", "G", "P", "L",
          "YL", "bound", "Crow")
(F_PARAMS, F_FRAMES, F_MASKS, F_COM, F_XP, F_Z, F_AZ, F_BZ, F_HS, F_CS, F_CZ, F_LOWER, F_UPPER, F_BOUNDS, F_LB, F_X,
 F_TAU, F_JC, F_M, F_RB, F_RHS, F_VECTORS, F_RERR, F_A0, F_B0, F_QR, F_REFLECTORS, F_REFLECT, F_Y0, F_Y, F_AX, F_BX,
 F_E3, F_RD, F_RREL, F_PREL, F_ERROR6, F_PREFIX, F_ZSOL, F_CLOSED, F_G, F_P, F_L, F_YL, F_BOUND,
 F_CROW) = range(len(FLOATS))
#: Columns of the tables in ``plan``.
TASK_COLUMNS, LEVEL_COLUMNS, CONTACT_COLUMNS = 6, 2, 6


def float_sizes(nv: int, na: int, nf: int, nx: int, nz: int, rows: int, n_levels: int, n_ineq: int,
                n_frames: int, n_params: int) -> list[int]:
    """The floats of each region of :data:`FLOATS` for these sizes."""
    m0 = 6 + nf
    slots = max(n_frames, 1)
    return [n_params, slots * (12 * nv + 16), n_frames * nv, 9, nx, nx * nz, rows * nz, rows, n_levels * nz * nz,
            n_levels * nz, n_ineq * nz, n_ineq, n_ineq, nz, nz, nx, na, nf * nv, nv * nv, 9, nf, 15, 9, m0 * nx, m0,
            nx * m0, m0, max(m0, nz, 1), m0, nx, 3 * nx, max(nv, nf, 3), 3, 9, 9, 3, 6, 2 * rows * rows + rows, nz,
            closed_form_work(nz, rows), nz * nz, nz * nz, nz * nz, nz * nz, nz * nz + nz, nx]


def lay_out(sizes: np.ndarray, tasks_i: np.ndarray, levels_i: np.ndarray, contacts_i: np.ndarray, n_frames: int,
            n_ineq: int, n_params: int, addresses: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``(plan, store)`` for a layout: ``sizes`` (``S_*``), the three tables, and the buffers' seven addresses."""
    if len(sizes) != P_TASKS:
        msg = f"sizes must hold the {P_TASKS} S_* entries, got {len(sizes)}"
        raise ValueError(msg)
    nv, na, nf, nx, nz, rows = (int(sizes[k]) for k in range(6))
    n_levels = levels_i.shape[0]
    region = float_sizes(nv, na, nf, nx, nz, rows, n_levels, n_ineq, n_frames, n_params)
    offsets = np.concatenate([[0], np.cumsum(region)]).astype(np.int64)
    header = [*sizes, tasks_i.shape[0], n_levels, contacts_i.shape[0], n_frames, n_ineq, *addresses, 0, 0, 0]
    plan = np.concatenate([np.asarray(header, dtype=np.int64), offsets, tasks_i.ravel(), levels_i.ravel(),
                           contacts_i.ravel(), np.zeros(2 * n_levels, dtype=np.int64)]).astype(np.int64)
    return plan, np.zeros(int(offsets[-1]))


@njit(cache=True, inline="always")
def viewed(plan: np.ndarray, store: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """``plan`` and ``store`` viewed at their addresses (views of them then carry no reference count)."""
    return ints(plan.ctypes.data, plan.shape), floats(store.ctypes.data, store.shape)


@njit(cache=True, inline="always")
def at(plan: np.ndarray, store: np.ndarray, k: int) -> np.ndarray:  # pragma: no cover - compiled
    """Region ``k`` of :data:`FLOATS` (flat)."""
    return store[plan[P_FLOATS + k] : plan[P_FLOATS + k + 1]]


@njit(cache=True, inline="always")
def plan_tables(plan: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          np.ndarray]:  # pragma: no cover - compiled
    """The tables (tasks, levels, contacts), the mode and the levels' two integer rows (ranks, needs)."""
    o = P_FLOATS + len(FLOATS) + 1
    n_tasks, n_levels, n_contacts = plan[P_TASKS], plan[P_LEVELS], plan[P_CONTACTS]
    tasks_i = plan[o : o + TASK_COLUMNS * n_tasks].reshape((n_tasks, TASK_COLUMNS))
    o += TASK_COLUMNS * n_tasks
    levels_i = plan[o : o + LEVEL_COLUMNS * n_levels].reshape((n_levels, LEVEL_COLUMNS))
    o += LEVEL_COLUMNS * n_levels
    contacts_i = plan[o : o + CONTACT_COLUMNS * n_contacts].reshape((n_contacts, CONTACT_COLUMNS))
    o += CONTACT_COLUMNS * n_contacts
    return (tasks_i, levels_i, contacts_i, plan[P_MODE : P_MODE + 3], plan[o : o + n_levels],
            plan[o + n_levels : o + 2 * n_levels])


@njit(cache=True, inline="always")
def pinocchio_buffers(plan: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Pinocchio's ``M`` (its upper triangle), ``nle``, ``J``, ``dJ``, ``Jcom``, ``Ag``, ``dAg``, at their addresses."""
    nv = plan[0]
    return (floats_f(plan[A_M], (nv, nv)), floats(plan[A_NLE], (nv,)), floats_f(plan[A_J], (6, nv)),
            floats_f(plan[A_DJ], (6, nv)), floats_f(plan[A_JCOM], (3, nv)), floats_f(plan[A_AG], (6, nv)),
            floats_f(plan[A_DAG], (6, nv)))
