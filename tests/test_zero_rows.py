"""Rows the contacts fix are left out of the hierarchy, not taken for a rank deficiency.

A stance sole's orientation task, or an idle swing foot's, leaves rows that no z
moves (zero on the contact QP's null space). The compiled step makes them exactly
zero; the hierarchy's kernels then judge the rank of the other rows, solve with
them alone and build the levels' null projectors without them. Each result is
checked against the same problem with the zero rows removed (an independent
formulation of the same hierarchy) and, on the G1's walking stack, against the
numpy reference path.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.kernels.contact_rows import level_null_projector_into
from wbc.kernels.hierarchy import RANK_RCOND, closed_form_with_ranks, prefix_decomposition, zero_row
from wbc.kernels.projection import null_projector


def problem(rng, n=9, rows=(4, 3)):
    """Two levels on ``n`` unknowns: random rows, level 0 full rank, a well-posed last-level objective."""
    A0 = rng.standard_normal((rows[0], n))
    A1 = rng.standard_normal((rows[1], n))
    b0, b1 = rng.standard_normal(rows[0]), rng.standard_normal(rows[1])
    return A0, b0, A1, b1


def solve(A0, b0, A1, b1):
    n = A0.shape[1]
    A = np.vstack([A0, A1])
    b = np.concatenate([b0, b1])
    levels = np.array([[0, A0.shape[0]], [A0.shape[0], A.shape[0]]], dtype=np.int64)
    H = np.zeros((2, n, n))
    c = np.zeros((2, n))
    for k, (Ak, bk) in enumerate(((A0, b0), (A1, b1))):
        H[k] = Ak.T @ Ak + 1e-6 * np.eye(n)
        c[k] = -Ak.T @ bk
    full, w, U = prefix_decomposition(A, levels, RANK_RCOND)
    none = np.zeros((0, n))
    x, ok = closed_form_with_ranks(H, c, A, b, levels, none, np.zeros(0), np.zeros(0), np.full(n, -1e9),
                                   np.full(n, 1e9), RANK_RCOND, full, w, U)
    return x, ok, full


def with_zero_rows(A, b, where):
    """``A``, ``b`` with exactly zero rows inserted before the rows ``where`` (their targets nonzero: ignored)."""
    A = np.insert(A, where, 0.0, axis=0)
    b = np.insert(b, where, 7.0)
    return A, b


@pytest.mark.parametrize("seed", range(5))
def test_zero_rows_leave_the_rank_and_the_solution_as_without_them(seed):
    rng = np.random.default_rng(seed)
    A0, b0, A1, b1 = problem(rng)
    x_ref, ok_ref, full_ref = solve(A0, b0, A1, b1)
    Z0, zb0 = with_zero_rows(A0, b0, [0, 2, 4])
    x, ok, full = solve(Z0, zb0, A1, b1)
    assert ok and ok_ref
    assert full[0] == full_ref[0] == 1  # the zero rows are not a deficiency
    np.testing.assert_allclose(x, x_ref, rtol=1e-10, atol=1e-12)
    assert np.allclose(A0 @ x, b0)  # level 0 met exactly, the zero rows' targets asked nothing


def test_a_real_deficiency_is_still_found_beside_zero_rows():
    rng = np.random.default_rng(3)
    A0, b0, A1, b1 = problem(rng)
    A0[2] = A0[0] + A0[1]  # dependent
    b0[2] = b0[0] + b0[1]
    Z0, zb0 = with_zero_rows(A0, b0, [1])
    x, ok, full = solve(Z0, zb0, A1, b1)
    assert full[0] == 0
    x_ref, ok_ref, _ = solve(A0, b0, A1, b1)
    assert ok and ok_ref
    np.testing.assert_allclose(x, x_ref, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_the_levels_null_projector_ignores_zero_rows(seed):
    rng = np.random.default_rng(seed)
    n = 8
    A = rng.standard_normal((3, n))
    Z, _ = with_zero_rows(A, np.zeros(3), [0, 2])
    k = Z.shape[0]
    P, L, Y, bound = np.zeros(n * n), np.zeros(n * n), np.zeros(n * n), np.zeros(n * n + n)
    got = level_null_projector_into(Z, P, L, Y, bound).copy()
    np.testing.assert_allclose(got, null_projector(A, 1e-7), atol=1e-10)
    np.testing.assert_allclose(got, np.eye(n) - np.linalg.pinv(A) @ A, atol=1e-10)
    assert k == 5 and zero_row(Z, 0) and not zero_row(Z, 1)


def test_the_g1_walking_stack_keeps_its_first_level_full_and_matches_the_numpy_path():
    """At the G1's stance the idle swing tasks and the stance soles' orientation rows are fixed by the contacts."""
    import wbc
    from wbc.kernels import contact_workspace
    from wbc.robots.legged import stance

    robot = wbc.g1()
    compiled = wbc.stacks.controller("g1-walk", robot=robot)
    reference = wbc.stacks.controller("g1-walk", robot=robot, compiled=False)
    rng = np.random.default_rng(0)
    for k in range(4):
        q = stance(robot)
        v = 0.02 * rng.standard_normal(robot.nv)
        taus = []
        for controller in (compiled, reference):
            controller.reset()
            controller.start(q, v)
            controller(q, v, 0.0)  # the first step sets the contacts' anchors on the numpy path
            taus.append(controller(q, v, (k + 1) * robot.dt))
        assert compiled.last_path.startswith("compiled-"), compiled.last_path
        np.testing.assert_allclose(taus[0], taus[1], rtol=1e-7, atol=1e-7)
    full = contact_workspace.plan_tables(compiled.compiled.plan)[4]
    assert full[0] == 1  # before: 0, and every closed-form step took an eigen-decomposition


def test_the_equality_first_solve_leaves_zero_rows_out():
    """The solver path's equality-first QP gets the nonzero rows only (a zero row, 0 = 0, is no constraint)."""
    from wbc.solvers.hierarchy import HierarchicalQP

    captured = {}

    class Probe(HierarchicalQP):
        def _solve_equality_first(self, objective, E, d, C, lower, upper, lb, ub):
            captured["E"] = E
            return super()._solve_equality_first(objective, E, d, C, lower, upper, lb, ub)

    import wbc
    from wbc.tasks import JointDampingTask

    robot = wbc.panda()
    tasks = [JointDampingTask(robot), JointDampingTask(robot)]
    tasks[1].priority = 1
    rng = np.random.default_rng(1)
    n = robot.nv
    A0 = np.vstack([rng.standard_normal((2, n)), np.zeros((2, n))])
    b0 = np.concatenate([rng.standard_normal(2), np.zeros(2)])
    A1, b1 = np.eye(n), rng.standard_normal(n)
    levels = []
    for A, b in ((A0, b0), (A1, b1)):
        levels.append((A.T @ A + 1e-6 * np.eye(n), -A.T @ b, A, b))
    qp = Probe(tasks, solver="daqp-native")
    C = np.eye(n)[:1]
    x = qp.solve_assembled(levels, C, np.array([-0.01]), np.array([0.01]), np.full(n, -1e3), np.full(n, 1e3), True)
    assert captured["E"].shape[0] == 2
    np.testing.assert_allclose(A0[:2] @ x, b0[:2], atol=1e-8)
