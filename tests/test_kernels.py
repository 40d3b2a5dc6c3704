"""The compiled kernels against their numpy references, on random Panda states."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.kernels import dynamics, hierarchy, linalg, projection, task_terms
from wbc.kernels import qp as qp_kernels
from wbc.limits import JointPositionLimit
from wbc.solve import LevelQP
from wbc.tasks import critical_damping


@pytest.mark.parametrize("n", [3, 6, 7])
def test_sym_eig_matches_numpy(rng, n):
    for _ in range(20):
        B = rng.normal(size=(n, n))
        A = B @ B.T + 1e-3 * np.eye(n)
        w, V = linalg.sym_eig(A)
        np.testing.assert_allclose(V @ np.diag(w) @ V.T, A, atol=1e-12 * np.abs(A).max())
        np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-12)
        np.testing.assert_allclose(np.sort(w), np.linalg.eigvalsh(A), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("k", [3, 6])
@pytest.mark.parametrize("isotropic", [True, False])
def test_osc_terms_match_the_numpy_law(robot, ee_id, rng, k, isotropic):
    for _ in range(10):
        q = rng.uniform(robot.limits.q_lower, robot.limits.q_upper)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        state = robot.compute_state(q, v, (ee_id,), mass_matrix_inverse=True)
        ee = state.frame(ee_id)
        J, Jdv = ee.jacobian[:k], ee.jacobian_dot_v[:k]
        e, ed, xdd = rng.normal(size=k) * 0.02, rng.normal(size=k) * 0.2, rng.normal(size=k)
        K = np.full(k, 1200.0) if isotropic else rng.uniform(100.0, 3000.0, k)
        zeta = float(rng.uniform(0.3, 1.5))
        b, F, Lam = task_terms.osc_terms(J, Jdv, state.M_inv, e, ed, xdd, K, zeta, np.zeros(0))
        Lambda_inv = J @ state.M_inv @ J.T
        Lambda = np.linalg.inv(Lambda_inv)
        F_ref = K * e + critical_damping(Lambda, K, zeta) @ ed
        np.testing.assert_allclose(Lam, Lambda, rtol=1e-9, atol=1e-9 * np.abs(Lambda).max())
        np.testing.assert_allclose(F, F_ref, rtol=1e-9, atol=1e-9 * np.abs(F_ref).max())
        np.testing.assert_allclose(b, xdd + Lambda_inv @ F_ref - Jdv, rtol=1e-9, atol=1e-8)


def test_impedance_terms_match_numpy(robot, ee_id, rng):
    Kq = np.array([5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0])
    for _ in range(10):
        q = rng.uniform(robot.limits.q_lower, robot.limits.q_upper)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        state = robot.compute_state(q, v, (ee_id,), mass_matrix_inverse=True)
        J = state.frame(ee_id).jacobian[:3]
        F = rng.normal(size=3) * 30.0
        b, Lam = task_terms.impedance_terms(J, state.M_inv, F, Kq, v)
        np.testing.assert_allclose(b, J @ state.M_inv @ (J.T @ F - Kq * v), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(Lam, np.linalg.inv(J @ state.M_inv @ J.T), rtol=1e-9)


def test_viable_bounds_match_the_numpy_reference(robot, rng):
    limit = JointPositionLimit(robot)
    for _ in range(200):
        # Inside, near and past the limits, at speed.
        q = rng.uniform(robot.limits.q_lower - 0.02, robot.limits.q_upper + 0.02)
        v = rng.normal(size=robot.nv) * 2.0
        lb, ub = limit.bounds(q, v, 1e-3)
        lb_ref, ub_ref = limit.reference_bounds(q, v, 1e-3)
        np.testing.assert_allclose(lb, lb_ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(ub, ub_ref, rtol=1e-12, atol=1e-9)


def test_violation_matches_numpy(rng):
    n = 7
    for m_eq in (0, 3):
        qp = LevelQP(
            H=np.eye(n), c=np.zeros(n), E=rng.normal(size=(m_eq, n)), d=rng.normal(size=m_eq),
            C=rng.normal(size=(7, n)), lower=-np.ones(7), upper=np.ones(7),
            lb=-np.ones(n) * 2.0, ub=np.ones(n) * 2.0,
        )
        for _ in range(50):
            x = rng.normal(size=n) * 2.0
            assert qp.violation(x) == pytest.approx(qp.reference_violation(x), abs=1e-12)
        x = np.full(n, np.nan)
        assert np.isnan(qp.violation(x)), "a NaN solution must not pass the feasibility check"


def test_mass_matrix_terms_match_pinocchio(robot, rng):
    data = robot.create_data()
    for _ in range(20):
        q = rng.uniform(robot.limits.q_lower, robot.limits.q_upper)
        state = robot.compute_state(q, np.zeros(robot.nv), mass_matrix_inverse=True)
        M_ref, M_inv_ref = robot.reference_mass_matrix_terms(q, data)
        np.testing.assert_allclose(state.M, M_ref, rtol=0.0, atol=1e-14)
        np.testing.assert_allclose(state.M_inv, M_inv_ref, rtol=1e-10, atol=1e-10 * np.abs(M_inv_ref).max())
        np.testing.assert_allclose(state.M_inv @ state.M, np.eye(robot.nv), atol=1e-10)
    # Pinocchio 3 fills only the upper triangle: the kernel completes it.
    upper = np.triu(M_ref)
    M, M_inv = dynamics.mass_matrix_terms(upper, True)
    np.testing.assert_allclose(M, M_ref, atol=1e-14)
    np.testing.assert_allclose(M_inv, M_inv_ref, rtol=1e-10, atol=1e-10 * np.abs(M_inv_ref).max())


@pytest.mark.parametrize("rows", [3, 6, 12])
def test_null_projector_matches_pinv(rng, rows):
    from wbc.solve import reference_null_projector

    for _ in range(20):
        # Rank-deficient stacks as two or four tasks on one frame give (rank 3).
        base = rng.normal(size=(3, 7))
        A = np.vstack([base * rng.uniform(0.5, 2.0) for _ in range(rows // 3)]) if rows > 3 else base
        P = projection.null_projector(A, 1e-10)
        np.testing.assert_allclose(P, reference_null_projector(A), atol=1e-10)
        np.testing.assert_allclose(A @ P, 0.0, atol=1e-10 * np.abs(A).max())
        np.testing.assert_allclose(P @ P, P, atol=1e-10)
    full = rng.normal(size=(7, 7))
    np.testing.assert_allclose(projection.null_projector(full, 1e-10), 0.0, atol=1e-10)


def test_bounds_kernels_match_numpy(rng):
    for _ in range(50):
        lb, ub = -rng.uniform(0, 5, 7), rng.uniform(0, 5, 7)
        lb_new, ub_new = rng.normal(size=7) * 3.0, rng.normal(size=7) * 3.0
        lb_ref, ub_ref = np.maximum(lb, lb_new), np.minimum(ub, ub_new)
        qp_kernels.tighten_bounds(lb, ub, lb_new, ub_new)
        np.testing.assert_array_equal(lb, lb_ref)
        np.testing.assert_array_equal(ub, ub_ref)
        lower, upper = rng.normal(size=7), rng.normal(size=7)
        expected = bool((lb > ub).any() or (lower > upper).any())
        assert qp_kernels.limits_contradict(lb, ub, lower, upper) == expected
    # A NaN bound is kept (not silently dropped) and counts as contradictory.
    lb, ub = np.zeros(7), np.ones(7)
    qp_kernels.tighten_bounds(lb, ub, np.full(7, np.nan), ub)
    assert np.isnan(lb).all()
    assert qp_kernels.limits_contradict(lb, ub, np.zeros(0), np.zeros(0))


def random_level_qp(rng, m_eq, m_in=7, n=7):
    B = rng.normal(size=(n, n))
    return LevelQP(
        H=B @ B.T + np.eye(n), c=rng.normal(size=n), E=rng.normal(size=(m_eq, n)), d=rng.normal(size=m_eq),
        C=rng.normal(size=(m_in, n)), lower=-rng.uniform(1, 50, m_in), upper=rng.uniform(1, 50, m_in),
        lb=-rng.uniform(1, 50, n), ub=rng.uniform(1, 50, n),
    )


@pytest.mark.parametrize("m_eq", [0, 3, 6])
def test_pack_daqp_matches_numpy(rng, m_eq):
    qp = random_level_qp(rng, m_eq)
    ref = qp.daqp_arrays()
    out = [np.full_like(a, 7) for a in ref]
    qp_kernels.pack_daqp(qp.H, qp.c, qp.E, qp.d, qp.C, qp.lower, qp.upper, qp.lb, qp.ub, *out)
    for a, b in zip(out, ref, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("m_eq", [0, 3, 6])
def test_equality_qp_matches_the_kkt_system(rng, m_eq):
    from wbc.solve import reference_equality_qp

    inactive = 0
    for _ in range(30):
        qp = random_level_qp(rng, m_eq)
        x, ok = hierarchy.equality_qp(qp.H, qp.c, qp.E, qp.d, qp.C, qp.lower, qp.upper, qp.lb, qp.ub)
        x_ref = reference_equality_qp(qp)
        np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(x_ref).max()))
        assert ok == (qp.reference_violation(x_ref) <= 1e-9 * max(1.0, np.abs(x_ref).max())), (
            "the kernel must say 'no inequality active' exactly when the KKT point meets them"
        )
        inactive += ok
    assert inactive > 0, "the random QPs never left every inequality inactive: the test checks nothing"


def test_equality_qp_refuses_conflicting_rows(rng):
    qp = random_level_qp(rng, 3)
    E = np.vstack([qp.E, qp.E])  # the same rows twice, with other targets: no solution
    d = np.concatenate([qp.d, qp.d + 1.0])
    _, ok = hierarchy.equality_qp(qp.H, qp.c, E, d, qp.C, qp.lower * 1e9, qp.upper * 1e9, qp.lb * 1e9, qp.ub * 1e9)
    assert not ok


def test_joint_torque_terms_match_the_posture_law(robot, rng):
    from wbc.tasks import PostureTask

    task = PostureTask(robot, stiffness=rng.uniform(5, 50, robot.nv))
    for _ in range(10):
        q = rng.uniform(robot.limits.q_lower, robot.limits.q_upper)
        v = rng.normal(size=robot.nv)
        state = robot.compute_state(q, v, mass_matrix_inverse=True)
        tau0 = task.torque(state)
        neg, b = task_terms.joint_torque_terms(task.stiffness, task.target, q, task.damping, v, state.M_inv)
        np.testing.assert_allclose(neg, -tau0, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(b, state.M_inv @ tau0, rtol=1e-12, atol=1e-12)
        neg, _ = task_terms.joint_torque_terms(np.zeros(0), q, q, task.damping, v, state.M_inv)
        np.testing.assert_allclose(neg, task.damping * v, rtol=1e-14)


def test_inequalities_match_the_numpy_stacking(robot, rng):
    from wbc.limits import default_limits
    from wbc.solve import HierarchicalQP
    from wbc.tasks import PostureTask

    qp = HierarchicalQP([PostureTask(robot)], default_limits(robot), solver="daqp-native")
    for _ in range(20):
        q = rng.uniform(robot.limits.q_lower - 0.01, robot.limits.q_upper + 0.01)
        v = rng.normal(size=robot.nv) * 2.0
        state = robot.compute_state(q, v, mass_matrix_inverse=True)
        for a, b in zip(qp.inequalities(state, 1e-3), qp.reference_inequalities(state, 1e-3), strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_mass_matrix_that_is_not_positive_definite_gives_a_nan_inverse():
    """No silent garbage: the QP then fails on NaN and the fallback chain acts."""
    from wbc.kernels.dynamics import mass_matrix_terms

    M, M_inv = mass_matrix_terms(-np.eye(7), False)
    np.testing.assert_array_equal(M, -np.eye(7))
    assert np.all(np.isnan(M_inv))


@pytest.mark.parametrize("frame", ["attachment_site", "panda_link4", "panda_link1"])
def test_the_kernels_frame_jacobians_are_pinocchios_world_aligned_ones(frame):
    """J and J̇ of a frame from the joints' Jacobians equal getFrameJacobian(TimeVariation), LOCAL_WORLD_ALIGNED."""
    import pinocchio as pin

    import wbc
    from wbc.kernels.frames import frame_kinematics

    robot = wbc.panda()
    model = robot.pin_model
    data = model.createData()
    fid = model.getFrameId(frame)
    n = model.nv
    supports = np.zeros((1, n))
    for joint in model.supports[model.frames[fid].parentJoint]:
        if joint > 0:
            supports[0, model.joints[joint].idx_v] = 1.0
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, v = pin.randomConfiguration(model), rng.normal(size=n) * 2.0
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        frames = np.zeros((1, 12 * n + 16))
        frames[0, 12 * n :] = pin.updateFramePlacement(model, data, fid).homogeneous.ravel()
        frame_kinematics(data.J, data.dJ, supports, v, frames, True)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        dJ = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(frames[0, : 6 * n].reshape(6, n), J, rtol=0, atol=1e-13)
        np.testing.assert_allclose(frames[0, 6 * n : 12 * n].reshape(6, n), dJ, rtol=0, atol=1e-12)
        # The floating base's form: the same J to the bit, and the drift J̇v alone (no J̇).
        drifting = np.zeros_like(frames)
        drifting[0, 12 * n :] = frames[0, 12 * n :]
        frame_kinematics(data.J, data.dJ, supports, v, drifting, False)
        np.testing.assert_array_equal(drifting[0, : 6 * n], frames[0, : 6 * n])
        np.testing.assert_allclose(drifting[0, 6 * n : 6 * n + 6], dJ @ v, rtol=0, atol=1e-11)
        # and J̇v is the classical drift acceleration of the frame's origin
        pin.forwardKinematics(model, data, q, v, np.zeros(n))
        acceleration = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(frames[0, 6 * n : 9 * n].reshape(3, n) @ v, acceleration.linear, rtol=0, atol=1e-11)
        np.testing.assert_allclose(drifting[0, 6 * n : 6 * n + 6], acceleration.vector, rtol=0, atol=1e-11)


@pytest.mark.parametrize("robot_name", ["panda", "go2"])
def test_the_kernels_frame_poses_are_pinocchios_placements(robot_name):
    """oMi[parent] * placement, from views of Pinocchio's joint poses, equals updateFramePlacement for every frame."""
    import pinocchio as pin

    import wbc
    from wbc.kernels.frames import frame_placements, frame_poses, joint_pose_table

    robot = wbc.panda() if robot_name == "panda" else wbc.robots.go2()
    model = robot.pin_model
    data = model.createData()
    frame_ids = tuple(range(model.nframes))
    poses = (joint_pose_table(model, data), *frame_placements(model, frame_ids))  # the view taken once, before any pass
    n = model.nv
    frames = np.zeros((len(frame_ids), 12 * n + 16))
    rng = np.random.default_rng(3)
    for _ in range(5):
        pin.computeAllTerms(model, data, pin.randomConfiguration(model), rng.normal(size=n))
        frame_poses(*poses, frames, n)
        for s, fid in enumerate(frame_ids):
            want = pin.updateFramePlacement(model, data, fid).homogeneous
            np.testing.assert_allclose(frames[s, 12 * n :].reshape(4, 4), want, rtol=0, atol=1e-14)


def test_the_joint_pose_table_refuses_poses_not_laid_out_as_pinocchios_data():
    """The one view of data.oMi is built only on Pinocchio's contiguous layout: separate SE3 objects give None."""
    import types

    import pinocchio as pin

    import wbc
    from wbc.kernels.frames import joint_pose_table

    model = wbc.panda().pin_model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.randomConfiguration(model))
    table = joint_pose_table(model, data)
    assert table is not None
    assert table.shape == (model.njoints, 12)
    scattered = types.SimpleNamespace(oMi=[pin.SE3(pose) for pose in data.oMi])
    assert joint_pose_table(model, scattered) is None


def test_the_views_at_an_address_read_the_array_in_place(rng):
    """What the compiled step reads of Pinocchio's buffers: the array itself, its layout kept, later writes seen."""
    from wbc.kernels import memory

    M = np.asfortranarray(rng.normal(size=(3, 4)))
    h = rng.normal(size=5)
    table = np.arange(6, dtype=np.int64)
    views = (memory.floats_f(memory.address(M), (3, 4)), memory.floats(memory.address(h), (5,)),
             memory.ints(memory.address(table), (6,)))
    for view, array in zip(views, (M, h, table), strict=True):
        assert np.array_equal(view, array)
    M[1, 2], h[4], table[5] = 7.0, -3.0, 11
    assert views[0][1, 2] == 7.0
    assert views[1][4] == -3.0
    assert views[2][5] == 11
