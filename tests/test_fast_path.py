"""The compiled step's pieces against their references, what it covers, and its first run.

Each kernel of ``wbc.kernels`` against numpy or Pinocchio; the workspace one
compiled call fills (mass matrix, every level's rows and objective, every
limit) against the reference path's own arrays; the stacks the compiled step
serves and those it leaves to the reference path; the one-line notice of a
first compile, and a fresh process that finds the kernels cached.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from helpers import ContradictoryBounds, random_state

from wbc import compiled_stack
from wbc.apps.balance import balance_controller
from wbc.compiled_stack import SOLVE
from wbc.kernels import linalg
from wbc.kernels.assembly import velocity_bounds
from wbc.kernels.hierarchy import closed_form_hierarchy, levels_needing_objectives
from wbc.kernels.rotation import log3, log6
from wbc.limits import JointVelocityLimit, default_limits
from wbc.qp_controller import QPController
from wbc.robots import go2
from wbc.solve import REGULARIZATION, reference_closed_form_hierarchy, reference_null_projector
from wbc.stack import Stack
from wbc.stacks import (
    hybrid_controller,
    impedance_controller,
    osc_2task_controller,
    osc_3level_controller,
    osc_controller,
    osc_pose_controller,
)
from wbc.tasks import OSCTask, PostureTask
from wbc.trajectory import Circle, Fixed

DATA = Path(__file__).parent / "data"

STACKS = {
    "impedance": impedance_controller,
    "osc": osc_controller,
    "osc-pose": osc_pose_controller,
    "osc-3level": osc_3level_controller,
    "osc-2task": osc_2task_controller,
}


def _rotation(rng, angle):
    axis = rng.normal(size=3)
    return pin.exp3(angle * axis / np.linalg.norm(axis))


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-3, 0.5, 2.0, np.pi - 1e-2, np.pi - 1e-5, np.pi])
def test_log3_matches_pinocchio(rng, angle):
    for _ in range(20):
        R = _rotation(rng, angle)
        out = np.empty(3)
        log3(R, out)
        want = pin.log3(R)
        if angle >= np.pi - 1e-5:  # at pi the axis' sign is a convention: +w and -w are both the log
            assert min(np.abs(out - want).max(), np.abs(out + want).max()) < 1e-6
        else:
            np.testing.assert_allclose(out, want, rtol=0, atol=1e-10)


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-3, 0.5, 2.0, np.pi - 1e-2])
def test_log6_matches_pinocchio(rng, angle):
    """The SE(3) logarithm of the floating base's posture error (linear part first), to Pinocchio's ``log6``."""
    for _ in range(20):
        R, p = _rotation(rng, angle), rng.normal(size=3) * rng.choice([1e-6, 0.1, 3.0])
        out = np.empty(6)
        log6(R, p, out)
        want = pin.log6(pin.SE3(R, p)).vector
        np.testing.assert_allclose(out, want, rtol=0, atol=1e-10 * max(1.0, np.abs(want).max()))


def test_small_products_match_numpy(rng):
    A, B, C = rng.normal(size=(3, 7)), rng.normal(size=(7, 5)), rng.normal(size=(3, 5))
    x, y = rng.normal(size=7), rng.normal(size=3)
    np.testing.assert_allclose(linalg.mm(A, B), A @ B, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(linalg.mmt(A, A), A @ A.T, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(linalg.mtm(A, C), A.T @ C, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(linalg.mv(A, x), A @ x, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(linalg.mtv(A, y), A.T @ y, rtol=1e-13, atol=1e-13)
    H, P = rng.normal(size=(7, 7)), rng.normal(size=(7, 7))
    want = H + 1e-3 * P
    linalg.add_symmetrized(H, 1e-3, P)
    np.testing.assert_allclose(H, 0.5 * (want + want.T), rtol=1e-13, atol=1e-13)


def test_velocity_bounds_match_the_limit(robot, rng):
    limit = JointVelocityLimit(robot)
    for speed in (0.5, 1.5):  # within the limits, and past them (the recovery branch)
        v = speed * rng.uniform(-1.0, 1.0, robot.nv) * robot.limits.v_max
        lb, ub = np.empty(robot.nv), np.empty(robot.nv)
        velocity_bounds(v, limit.v_max, limit.deceleration, 1e-3, lb, ub)
        want_lb, want_ub = limit.bounds(v, 1e-3)
        np.testing.assert_allclose(lb, want_lb, rtol=1e-14, atol=1e-12)
        np.testing.assert_allclose(ub, want_ub, rtol=1e-14, atol=1e-12)


def _hierarchy(rng, sizes, n=7, dependent=False):
    """Random levels (H, c, A, b); with ``dependent`` the first level's rows have rank one less than their number."""
    levels = []
    for k, rows in enumerate(sizes):
        A = rng.normal(size=(rows, n))
        if dependent and k == 0:
            A[-1] = A[0] + A[1]
        B = rng.normal(size=(n, n))
        levels.append((B @ B.T + np.eye(n), rng.normal(size=n), A, rng.normal(size=rows)))
    return levels


def _stacked(levels, n=7):
    H = np.stack([lv[0] for lv in levels])
    c = np.stack([lv[1] for lv in levels])
    A = np.vstack([lv[2] for lv in levels])
    b = np.concatenate([lv[3] for lv in levels])
    ends = np.cumsum([lv[2].shape[0] for lv in levels])
    rows = np.stack([ends - [lv[2].shape[0] for lv in levels], ends], axis=1).astype(np.int64)
    return H, c, A, b, rows


@pytest.mark.parametrize(
    ("sizes", "dependent"),
    [((3, 7), False), ((3, 3, 7), False), ((6, 7), True), ((3, 3, 2, 7), False), ((7,), False), ((5, 3, 7), False)],
    ids=["two-levels", "three-levels", "rank-deficient", "four-levels", "one-level", "no-freedom-left"],
)
def test_hierarchy_closed_form_matches_numpy(rng, sizes, dependent):
    n = 7
    levels = _hierarchy(rng, sizes, n, dependent)
    H, c, A, b, rows = _stacked(levels, n)
    wide = np.full(n, 1e10)
    no_rows = np.zeros((0, n))
    want = reference_closed_form_hierarchy(levels, no_rows, np.zeros(0), np.zeros(0), -wide, wide)
    x, ok = closed_form_hierarchy(H, c, A, b, rows, no_rows, np.zeros(0), np.zeros(0), -wide, wide, 1e-7)
    assert ok and want is not None
    np.testing.assert_allclose(x, want, rtol=1e-8, atol=1e-8)
    # The levels above keep their optimum: a level of full row rank is met exactly.
    if not dependent and sizes[0] < n:
        np.testing.assert_allclose(levels[0][2] @ x, levels[0][3], rtol=1e-8, atol=1e-8)
    # A bound the point crosses makes both refuse.
    lb = -wide.copy()
    lb[0] = x[0] + 1.0
    assert reference_closed_form_hierarchy(levels, no_rows, np.zeros(0), np.zeros(0), lb, wide) is None
    assert not closed_form_hierarchy(H, c, A, b, rows, no_rows, np.zeros(0), np.zeros(0), lb, wide, 1e-7)[1]


def test_only_the_levels_the_closed_form_reads_need_objectives(rng):
    full = _stacked(_hierarchy(rng, (3, 3, 7)))
    assert levels_needing_objectives(full[2], full[4], 1e-7).tolist() == [False, False, True]
    deficient = _stacked(_hierarchy(rng, (6, 3, 7), dependent=True))
    assert levels_needing_objectives(deficient[2], deficient[4], 1e-7).tolist() == [True, True, True]


@pytest.mark.parametrize("stack", sorted(STACKS))
def test_the_workspace_holds_the_reference_paths_arrays(robot, stack, rng):
    """One compiled call fills M, M^-1, every level's rows and objective and every limit as the reference path makes them."""
    q, v = random_state(robot, rng, speed=0.2)
    controller = STACKS[stack](robot, Circle(), 1500.0)
    previous = rng.uniform(-0.5, 0.5, robot.nv) * robot.limits.tau_max
    for limit in controller.limits:
        limit.commanded(previous)
    step = controller.compiled_step
    t = 0.3
    code, _ = step(q, v, t, False)  # no closed form: every level's objective is written
    assert code == SOLVE
    state = robot.compute_state(q, v, controller.formulation.frames, mass_matrix_inverse=True)
    np.testing.assert_allclose(step.M, state.M, rtol=0, atol=1e-12)
    np.testing.assert_allclose(step.M_inv, state.M_inv, rtol=1e-12, atol=1e-12)
    C, lower, upper, lb, ub = controller.qp.reference_inequalities(state, controller.dt)
    for got, want in ((step.C, C), (step.lower, lower), (step.upper, upper), (step.lb, lb), (step.ub, ub)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    for (H, c, A, b), level in zip(step.level_views, controller.qp.levels, strict=True):
        residuals = [task.compute_residual(state, t) for task in level]
        np.testing.assert_allclose(A, np.vstack([r.A for r in residuals]), rtol=0, atol=1e-13)
        np.testing.assert_allclose(b, np.concatenate([r.b for r in residuals]), rtol=1e-11, atol=1e-9)
        parts = [r.objective(task.weight) for task, r in zip(level, residuals, strict=True)]
        H_want, c_want = sum(p.H for p in parts), sum(p.c for p in parts)
        if not any(r.full_rank for r in residuals):
            scale = max(float(np.trace(H_want)) / robot.nv, 1e-12)
            H_want = H_want + REGULARIZATION * scale * reference_null_projector(np.vstack([r.A for r in residuals]))
            H_want = 0.5 * (H_want + H_want.T)
        np.testing.assert_allclose(H, H_want, rtol=1e-9, atol=1e-9 * float(np.abs(H_want).max()))
        np.testing.assert_allclose(c, c_want, rtol=1e-9, atol=1e-9 * max(1.0, float(np.abs(c_want).max())))


def test_it_serves_every_stack_of_the_shipped_tasks_and_limits_and_nothing_else(robot):
    circle = Circle()
    for make in STACKS.values():
        assert make(robot, circle).compiled_step is not None
    assert impedance_controller(robot, circle, posture_stiffness=0.0).compiled_step is not None
    assert osc_controller(robot, circle, torque_rate=None).compiled_step is not None  # joint limits without a rate
    assert osc_controller(robot, circle, limits=[]).compiled_step is not None
    assert osc_controller(robot, circle, compiled=False).compiled_step is None
    assert hybrid_controller(robot, circle).compiled_step is None  # the hybrid task has no compiled form

    class Mirrored(OSCTask):
        """A user's variant whose error the compiled form does not know."""

        def errors(self, ee, t):
            e, ed, xdd = super().errors(ee, t)
            return -e, -ed, xdd

    stack = Stack(robot, default_limits(robot))
    stack.add(Mirrored(robot, 1500.0, reference=circle), priority=0)
    stack.add(PostureTask(robot), priority=1)
    step = QPController(stack).compiled_step  # the hybrid step: the variant's rows evaluated in Python
    assert step is not None and step.hybrid and list(step.user_dims) == [stack.tasks[0]]
    foreign = Stack(robot, [*default_limits(robot), ContradictoryBounds()])
    foreign.add(OSCTask(robot, 1500.0, reference=circle), priority=0)
    assert QPController(foreign).compiled_step is None


def test_a_pinocchio_with_other_pose_layout_takes_the_reference_path(robot, monkeypatch):
    """Without the one view of the joints' poses the kernel reads, no compiled step: the reference path, same torque."""
    circle = Circle()
    q, v = robot.home + 0.05, np.full(robot.nv, 0.1)
    want = osc_controller(robot, circle)(q, v, 0.0)
    monkeypatch.setattr(compiled_stack, "joint_pose_table", lambda model, data: None)
    controller = osc_controller(robot, circle)
    assert controller.compiled_step is None
    np.testing.assert_allclose(controller(q, v, 0.0), want, rtol=0, atol=1e-9)


def test_the_kernel_reads_its_own_pinocchio_data(robot):
    """The addresses in the step's table are those of the Pinocchio data it keeps (M, h, J, J̇, the joints' poses)."""
    from wbc.kernels import assembly, memory

    step = osc_controller(robot, Circle()).compiled_step
    data = step.data
    want = [memory.address(a) for a in (data.M, data.nle, data.J, data.dJ, data.oMi[0].rotation)]
    got = [int(step.plan[i]) for i in (assembly.H_M, assembly.H_NLE, assembly.H_J, assembly.H_DJ, assembly.H_POSES)]
    assert got == want
    assert step.plan[assembly.H_JOINTS] == robot.pin_model.njoints


def test_a_compiled_step_is_not_copied(robot):
    """A copy would read the original's Pinocchio buffers at their addresses: copying says so, before any step."""
    import copy
    import pickle

    controller = osc_controller(robot, Circle())
    for duplicate in (copy.deepcopy, copy.copy, pickle.dumps):
        with pytest.raises(TypeError, match="cannot be copied or pickled"):
            duplicate(controller.compiled_step)
    with pytest.raises(TypeError, match="build a new controller"):
        copy.deepcopy(controller)
    with pytest.raises(TypeError, match="cannot be copied or pickled"):
        copy.deepcopy(balance_controller(go2()))


def test_limits_changed_after_the_build_are_laid_out_again(robot, rng):
    ee = robot.frame(robot.ee_frame)
    q, v = robot.home, np.zeros(robot.nv)
    controller = osc_controller(robot, Fixed(robot.compute_state(q, v, (ee,)).frame(ee).position))
    controller(q, v, 0.0)
    assert controller.compiled_step is not None
    broken = ContradictoryBounds()
    controller.qp.limits.append(broken)
    controller.limits.append(broken)
    controller(q, v, 0.001)
    assert controller.compiled_step is None  # a limit without a compiled form: the reference path
    assert controller.status.level != "qp"


def test_the_first_compile_is_announced_once(monkeypatch, capsys):
    class Cold:
        signatures: list = []

    monkeypatch.setattr(compiled_stack, "_ANNOUNCED", False)
    monkeypatch.setattr(compiled_stack.assembly, "assemble_step", Cold())
    monkeypatch.setattr(compiled_stack, "kernels_cached", lambda: False)
    compiled_stack.announce_first_compile()
    compiled_stack.announce_first_compile()
    err = capsys.readouterr().err
    assert err.count("compiling kernels, once: about") == 1
    assert f"about {compiled_stack.FIRST_COMPILE_S} s" in err


def test_a_warm_process_says_nothing(robot, monkeypatch, capsys):
    monkeypatch.setattr(compiled_stack, "_ANNOUNCED", False)
    osc_controller(robot, Circle())(robot.home, np.zeros(robot.nv), 0.0)  # compiled or loaded: in memory now
    compiled_stack.announce_first_compile()
    assert "compiling" not in capsys.readouterr().err


@pytest.mark.slow
def test_a_fresh_process_finds_the_kernels_cached(robot):
    osc_controller(robot, Circle())(robot.home, np.zeros(robot.nv), 0.0)  # this process compiled or loaded them
    assert compiled_stack.kernels_cached()
    child = (
        "import numpy as np\n"
        "from wbc.robots import panda\nfrom wbc.stacks import osc_controller\nfrom wbc.trajectory import Circle\n"
        "r = panda(); c = osc_controller(r, Circle()); c(r.home, np.zeros(r.nv), 0.0)\n"
        "print(c.compiled_step.steps + c.compiled_step.declined)\n"
    )
    done = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, env=dict(os.environ),
                          check=True)
    assert done.stdout.strip().splitlines()[-1] == "1"
    assert "compiling kernels" not in done.stderr


def test_a_read_only_state_reuses_the_compiled_kernel(robot):
    """numba types a read-only or strided array apart from a writable one: neither may cost a second compile."""
    from wbc.kernels import assembly
    from wbc.stacks import osc_controller
    from wbc.trajectory import Circle

    controller = osc_controller(robot, Circle(), 1500.0)
    controller(robot.home.copy(), np.zeros(robot.nv), 0.0)
    before = list(assembly.assemble_step.signatures)
    home = robot.home
    assert not home.flags.writeable
    zero = np.zeros(robot.nv)
    zero.flags.writeable = False
    controller(home, zero, 0.001)
    strided = np.zeros((robot.nv, 2))[:, 0]  # a column of a log: not contiguous
    controller(home.copy(), strided, 0.002)
    assert assembly.assemble_step.signatures == before
    # the caller's writable, contiguous arrays are passed as they are, and not written
    q, v = robot.home.copy(), np.full(robot.nv, 0.1)
    tau = controller(q, v, 0.003)
    assert controller.compiled_step.q_in is q and controller.compiled_step.v_in is v
    np.testing.assert_array_equal(q, robot.home)
    np.testing.assert_array_equal(v, np.full(robot.nv, 0.1))
    twin = osc_controller(robot, Circle(), 1500.0)
    for t, (q_k, v_k) in enumerate([(robot.home.copy(), np.zeros(robot.nv)), (home, zero), (home, strided)]):
        twin(q_k, v_k, 0.001 * t)
    # the same torque, to rounding: two controllers' buffers differ in alignment, and so may Eigen's sums
    np.testing.assert_allclose(twin(q.copy(), v.copy(), 0.003), tau, rtol=0, atol=1e-9)


def test_the_rank_test_decides_as_the_singular_values(rng):
    """full_row_rank (a Cholesky bound first, the eigenvalues when it proves nothing) decides as numpy's SVD.

    Matrices are drawn with condition numbers on both sides of the cut-off
    (1e-7), none within a factor 2 of it, where round-off may decide.
    """
    from wbc.kernels.hierarchy import full_row_rank, surely_well_conditioned

    decided = {True: 0, False: 0}
    for _ in range(400):
        m, n = int(rng.integers(1, 7)), 7
        U, _ = np.linalg.qr(rng.standard_normal((m, m)))
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        s = np.sort(10.0 ** rng.uniform(-10.0, 2.0, m))[::-1]
        ratio = s[-1] / s[0]
        if 0.5e-7 < ratio < 2e-7:
            continue
        E = U @ np.diag(s) @ V[:m]
        want = bool(ratio > 1e-7)
        assert full_row_rank(E, 1e-7) == want, (m, ratio)
        G = E @ E.T
        if surely_well_conditioned(G, 1e-14):
            assert want, "the bound proved a ratio the singular values deny"
        decided[want] += 1
    assert decided[True] > 50 and decided[False] > 50, decided


def _rows_with_singular_values(rng, s, n=7):
    """A ``(len(s), n)`` matrix with the singular values ``s`` and random singular vectors."""
    m = len(s)
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return U @ np.diag(s) @ V[:m]


def _check_independence_claims(rng, draws, band):
    """Draw ``draws`` matrices; fail on any false claim of independence or any unproven well-conditioned one.

    ``band``: s_min / s_max drawn in [1e-12, 1e-8], where round-off decides; else every singular value
    log-uniform in [1e-12, 1e3] (tiny rows and large). Returns how many were proven and how many hold.
    """
    from wbc.kernels.hierarchy import surely_independent_rows

    proved = holding = 0
    for _ in range(draws):
        m = int(rng.integers(2 if band else 1, 8))
        if band:
            top = 10.0 ** rng.uniform(-3.0, 3.0)
            ratio = 10.0 ** rng.uniform(-12.0, -8.0)
            middle = top * 10.0 ** rng.uniform(np.log10(ratio), 0.0, m - 2)
            s = np.sort(np.concatenate([[top, top * ratio], middle]))[::-1]
        else:
            s = np.sort(10.0 ** rng.uniform(-12.0, 3.0, m))[::-1]
        E = _rows_with_singular_values(rng, s)
        truth = np.linalg.svd(E, compute_uv=False)
        holds = bool(truth[-1] > 1e-9 * max(truth[0], 1.0))
        holding += holds
        if surely_independent_rows(E, 1e-9):
            assert holds, f"claimed independent, but s_min / max(s_max, 1) = {truth[-1] / max(truth[0], 1.0):.3g}"
            proved += 1
        elif truth[-1] > 1e-3 * max(truth[0], 1.0) * np.sqrt(m):
            raise AssertionError(f"a well-conditioned E was not proven independent: {truth}")
    return proved, holding


def test_surely_independent_rows_never_claims_what_the_singular_values_deny(rng):
    """surely_independent_rows (the level-by-level path's stacking test) is sufficient for
    s_min > 1e-9 max(s_max, 1), and proves the well-conditioned cases, large rows and small."""
    from wbc.kernels.hierarchy import surely_independent_rows

    proved, holding = _check_independence_claims(rng, 2000, band=False)
    assert proved > 0.9 * holding > 300, (proved, holding)
    E = rng.standard_normal((3, 7))
    assert not surely_independent_rows(np.vstack([E, E[0] + E[1]]), 1e-9)
    assert not surely_independent_rows(rng.standard_normal((8, 7)), 1e-9), "more rows than columns"
    assert surely_independent_rows(np.zeros((0, 7)), 1e-9)


def test_surely_independent_rows_in_the_band_where_round_off_decides(rng):
    """s_min / s_max between 1e-12 and 1e-8, drawn on purpose: no false claim, and most of the
    independent ones (the ratio above 1e-9) still proven without an SVD."""
    proved, holding = _check_independence_claims(rng, 4000, band=True)
    assert proved > 0.9 * holding > 500, (proved, holding)


def test_surely_independent_rows_refuses_the_matrices_a_gram_test_claimed():
    """Regression: four matrices that a Cholesky bound on E Eᵀ (threshold rcond² = 1e-18, below the round-off
    of forming E Eᵀ) claimed independent, on the AMD EPYC CI machine: s_min / max(s_max, 1) from 3.6e-12 to 1.3e-10."""
    from wbc.kernels.hierarchy import surely_independent_rows

    data = np.load(DATA / "falsely_independent_rows.npz")
    assert len(data.files) == 4
    for name in data.files:
        E = data[name]
        truth = np.linalg.svd(E, compute_uv=False)
        assert not truth[-1] > 1e-9 * max(truth[0], 1.0), name
        assert not surely_independent_rows(E, 1e-9), name


def test_the_decomposed_prefix_gives_the_same_basis_and_projector(rng):
    """A deficient prefix is decomposed once: its row basis and null projector equal those computed afresh."""
    from wbc.kernels.hierarchy import null_projector_from, prefix_decomposition, row_basis, row_basis_from
    from wbc.kernels.projection import null_projector

    for _ in range(50):
        m, n = int(rng.integers(2, 7)), 7
        E = rng.standard_normal((m, n))
        E[-1] = E[0] * rng.uniform(-2.0, 2.0) + (E[1] if m > 2 else 0.0)  # one dependent row
        rows = np.array([[0, m], [m, m + n]], dtype=np.int64)
        A = np.vstack([E, np.eye(n)])
        full, w, U = prefix_decomposition(A, rows, 1e-7)
        assert full[0] == 0 and U.shape == (m, m)
        d = rng.standard_normal(m)
        for got, want in zip(row_basis_from(E, d, w, U, 1e-7), row_basis(E, d, 1e-7), strict=True):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(null_projector_from(E, w, U, 1e-10), null_projector(E, 1e-10), rtol=0, atol=1e-12)
