"""The QP stacks reproduce their closed-form laws when no limit binds.

(a) With no constraint, the QP [ImpedanceTask(kp, joint_damping=Kq) at level 0,
    JointDampingTask(Kq) at level 1] commands the lab's J^T torque
    (JTImpedance with Kd = 2 sqrt(kp)), and [OSCTask at level 0, PostureTask at
    level 1] commands Khatib's torque (ClosedFormOSC), for random states,
    references, times and gains, on every solver (per-solver tolerances below).
(b) The same with the default limits (torque, viable joint position, joint
    velocity), on states where the closed-form torque violates none of them
    with a margin (checked from the limits' own rows, and assumed).
    "Every solver" means the solver is called: each solver's case builds its
    controller with ``compiled=False`` and the general path's closed-form
    shortcut off, and asserts from ``QPController.steps_by_path`` that its step
    was solved by the solver. The two shortcuts that call no solver (the
    compiled step, and the general path's KKT solve) are cases of their own,
    each asserting that it took the step.
(c) critical_damping gives D Lambda^-1 D = 4 zeta^2 K, and every mode of
    Lambda e'' + D e' + K e = 0 has damping ratio zeta (generalized eigenproblem).
(d) Residual.objective is the weighted residual cost up to a constant.
(e) Physics: a long constant push at the flange settles at F/Kp along the push
    for the OSC QP stack and for ClosedFormOSC.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import strategies as S
from helpers import count_reached
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from helpers import qp_controller
from wbc.baselines import ClosedFormOSC, JTImpedance
from wbc.limits import default_limits
from wbc.objective import Residual
from wbc.apps.scenario import Push, Scenario, run
from wbc.solve import available_solvers
from wbc.stacks import POSTURE_STIFFNESS, impedance_controller, osc_controller
from wbc.tasks import ImpedanceTask, JointDampingTask, OSCTask, PostureTask, critical_damping
from wbc.trajectory import Circle, Fixed

#: Largest torque difference accepted between a QP and its closed form [N·m].
#: Exact active-set solvers (quadprog: Goldfarb-Idnani dual method; daqp: dual
#: active set) and the native proxsuite path (eps_abs = 1e-9) reach the
#: optimum to round-off, so the brief's 1e-6 N·m holds with a wide margin
#: (measured: < 1e-8). proxqp through qpsolvers: 1e-5.
#: osqp is ADMM: it stops when the primal and dual residuals are below
#: eps_abs + eps_rel * scale with eps = 1e-7 (wbc's setting) and the scale the
#: largest of |Hx|, |c|, |A^T y|. The dual residual is the gradient error,
#: i.e. a torque error in the M^-1 metric of the levels, and the scale here is
#: 1e2..1e4 (c = -A^T W b with W = Lambda or M and b up to ~1e3 m/s^2), so the
#: torque error allowed by its stopping rule is ~1e-7 * 1e4 = 1e-3 N·m; it
#: does not polish when no constraint is active, so the raw ADMM iterate is
#: returned. Measured: 3e-9 N·m when it polishes (the one-QP solve has the
#: level-0 tasks as equality rows), 3e-5 N·m when it does not (a single
#: level with no active constraint); the bound is the stopping rule's 1e-3.
#: daqp-native (DAQP called directly) is the same dual active-set method as daqp.
#: A back-end not listed here is held to osqp's bound.
TOLERANCE_NM = {
    "proxsuite": 1e-6, "daqp-native": 1e-6, "quadprog": 1e-6, "daqp": 1e-6, "proxqp": 1e-5, "osqp": 1e-3,
}
DEFAULT_TOLERANCE_NM = 1e-3

SOLVERS = available_solvers()

#: The two paths that answer without a solver: the compiled step
#: (wbc.compiled_step) and the general path's equality-constrained KKT solve.
#: Both are linear algebra on the same matrices: 1e-6 N·m, as the exact solvers.
SHORTCUTS = {"compiled": "compiled", "kkt": "closed_form"}
TOLERANCE_NM.update(dict.fromkeys(SHORTCUTS, 1e-6))

#: Every way a step reaches the QP's answer: each solver, then the shortcuts.
PATHS = [*SOLVERS, *SHORTCUTS]


def tolerance(path):
    return TOLERANCE_NM.get(path, DEFAULT_TOLERANCE_NM)


def path_options(path):
    """``(solver, compiled)`` of a controller that takes ``path``."""
    if path in SHORTCUTS:
        return "proxsuite", path == "compiled"
    return path, False


def expected_path(path):
    """The ``QPController.steps_by_path`` key a step on ``path`` counts under."""
    return SHORTCUTS.get(path, "solver")


def force_path(controller, path):
    """Switch the general path's closed-form shortcut off where ``path`` is a solver; return the controller."""
    if path not in SHORTCUTS:
        controller.qp.closed_form_first = False
    return controller

#: Warnings the osqp back-end raises on every call, checked on their own in
#: tests/test_solvers.py (test_backends_emit_no_warnings): qpsolvers' hint that
#: osqp wants sparse matrices, osqp 1.x's deprecation of the ``polish``
#: setting wbc passes, and osqp's notice about its ``raise_error`` default.
#: Ignored here so that these tests measure the equivalence.
OSQP_WARNINGS = (
    "ignore::qpsolvers.warnings.SparseConversionWarning",
    "ignore::DeprecationWarning:osqp",
    "ignore::PendingDeprecationWarning:osqp",
)


def osqp_quiet(test):
    for spec in OSQP_WARNINGS:
        test = pytest.mark.filterwarnings(spec)(test)
    return test


HYPOTHESIS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def flange_position(robot, q):
    ee = robot.frame(robot.ee_frame)
    return robot.compute_state(q, np.zeros(robot.nv), (ee,)).frame(ee).position.copy()


def impedance_pair(robot, reference, kp, kq, path, limits, posture=None, posture_stiffness=None):
    """The lab's law as a QP (on ``path``) and in closed form; with ``posture_stiffness``, both with the posture."""
    solver, compiled = path_options(path)
    below = (
        (JointDampingTask(robot, kq), 1)
        if posture_stiffness is None
        else (PostureTask(robot, target=posture, stiffness=posture_stiffness, damping=kq), 1)
    )
    qp = qp_controller(
        robot,
        [(ImpedanceTask(robot, kp, joint_damping=kq, reference=reference), 0), below],
        limits=limits,
        solver=solver,
        compiled=compiled,
    )
    force_path(qp, path)
    jt = JTImpedance(
        robot, reference, stiffness=kp, damping=2.0 * np.sqrt(kp), joint_damping=kq, posture=posture,
        posture_stiffness=0.0 if posture_stiffness is None else posture_stiffness,
    )
    return qp, jt


def osc_pair(robot, reference, kp, zeta, posture, kq, dq, path, limits):
    solver, compiled = path_options(path)
    qp = qp_controller(
        robot,
        [
            (OSCTask(robot, kp, damping_ratio=zeta, reference=reference), 0),
            (PostureTask(robot, target=posture, stiffness=kq, damping=dq), 1),
        ],
        limits=limits,
        solver=solver,
        compiled=compiled,
    )
    force_path(qp, path)
    cf = ClosedFormOSC(
        robot, reference, stiffness=kp, damping_ratio=zeta, posture=posture, posture_stiffness=kq, posture_damping=dq
    )
    return qp, cf


def qp_solution_torque(robot, controller, q, v):
    """The torque of the QP's own solution, M q''* + h, by inverse dynamics (Pinocchio's RNEA).

    This is the QP's answer before the controller's last-line clip to the
    actuators' torque limits: with ``limits=[]`` the closed-form laws may ask
    for more than the motors have, and the QP must give exactly that q''.
    """
    model = robot.pin_model
    return pin.rnea(model, model.createData(), q, v, np.asarray(controller.last_ddq, dtype=float)).copy()


def assert_same_torque(qp, closed_form, q, v, t, tol, what, path="solver"):
    """Check one step of a fresh controller ``qp`` against ``closed_form``, and that ``path`` took it."""
    before = dict(qp.steps_by_path)
    tau_out = qp(q, v, t)
    tau_cf = closed_form(q, v, t)
    assert qp.qp_failures == 0, f"{what}: the QP failed ({qp.qp.info.message})"
    taken = {key: n - before[key] for key, n in qp.steps_by_path.items() if n != before[key]}
    assert taken == {path: 1}, f"{what}: the step was meant for the {path} path, took {taken}"
    assert not qp.qp.info.kept_levels, f"{what}: a level failed ({qp.qp.info.message})"
    robot = qp.robot
    tau_qp = qp_solution_torque(robot, qp, q, v)
    err = float(np.max(np.abs(tau_qp - tau_cf)))
    assert err <= tol, (
        f"{what}: max |tau_qp - tau_closed_form| = {err:.3e} N·m > {tol:.0e}\n"
        f"qp: {tau_qp}\nclosed form: {tau_cf}\nq={q!r}\nv={v!r}\nt={t}"
    )
    # What the controller returns is that torque, clipped to the motors' limits at most.
    tau_max = robot.limits.tau_max
    out_err = float(np.max(np.abs(np.clip(tau_out, -tau_max, tau_max) - np.clip(tau_cf, -tau_max, tau_max))))
    assert out_err <= tol, f"{what}: returned torque {tau_out} is not the QP's {tau_qp} (clipped or not)"
    within = np.all(np.abs(tau_cf) <= tau_max)
    if within:
        assert float(np.max(np.abs(tau_out - tau_cf))) <= tol, f"{what}: returned {tau_out} != {tau_cf}"
    return err


def binding_limits(robot, limits, q, v, tau, dt, margin):
    """Names of the limits the torque ``tau`` would violate or touch (within ``margin``).

    The QP variable is qdd = M^-1 (tau - h); each limit is read from its own
    ``compute_qp_inequalities`` rows.
    """
    ee = robot.frame(robot.ee_frame)
    state = robot.compute_state(q, v, (ee,), mass_matrix_inverse=True)
    qdd = np.linalg.solve(state.M, tau - state.h)
    touched = []
    for limit in limits:
        ineq = limit.compute_qp_inequalities(state, dt)
        if ineq.C is not None:
            Cx = ineq.C @ qdd
            if np.any(Cx > ineq.upper - margin) or np.any(Cx < ineq.lower + margin):
                touched.append(type(limit).__name__)
        if ineq.lb is not None and np.any(qdd < ineq.lb + margin):
            touched.append(type(limit).__name__)
        if ineq.ub is not None and np.any(qdd > ineq.ub - margin):
            touched.append(type(limit).__name__)
    return touched


# --- (a) no constraint -------------------------------------------------------------


@pytest.mark.parametrize("path", PATHS)
@osqp_quiet
@HYPOTHESIS
@given(
    q=S.joint_positions(),
    v=S.joint_velocities(),
    reference=S.references(),
    t=S.times(),
    kp=S.stiffnesses(),
    kq=S.joint_dampings(),
)
def test_impedance_qp_is_the_jt_law_without_limits(robot, path, q, v, reference, t, kp, kq):
    qp, jt = impedance_pair(robot, reference, kp, kq, path, limits=[])
    what = f"impedance vs J^T ({path}, kp={kp:g})"
    assert_same_torque(qp, jt, q, v, t, tolerance(path), what, expected_path(path))


@pytest.mark.parametrize("path", PATHS)
@osqp_quiet
@HYPOTHESIS
@given(kq=S.joint_dampings(), posture=S.joint_positions(), kn=S.posture_stiffnesses(), **S.control_inputs())
def test_impedance_qp_with_a_posture_is_the_jt_law_with_its_null_space_term(
    robot, path, q, v, reference, t, kp, kq, posture, kn
):
    """A PostureTask below the impedance adds N^T K_n (q_n - q) to the lab's law, and nothing else."""
    qp, jt = impedance_pair(robot, reference, kp, kq, path, [], posture=posture, posture_stiffness=kn)
    what = f"impedance + posture vs J^T + N^T tau0 ({path})"
    assert_same_torque(qp, jt, q, v, t, tolerance(path), what, expected_path(path))


@pytest.mark.parametrize("path", PATHS)
@osqp_quiet
@HYPOTHESIS
@given(
    q=S.joint_positions(),
    v=S.joint_velocities(),
    reference=S.references(),
    t=S.times(),
    kp=S.stiffnesses(),
    zeta=S.damping_ratios(),
    posture=S.joint_positions(),
    kq=S.posture_stiffnesses(),
    dq=S.joint_dampings(),
)
def test_osc_qp_is_closed_form_osc_without_limits(
    robot, path, q, v, reference, t, kp, zeta, posture, kq, dq
):
    qp, cf = osc_pair(robot, reference, kp, zeta, posture, kq, dq, path, limits=[])
    what = f"OSC QP vs closed form ({path}, kp={kp:g})"
    assert_same_torque(qp, cf, q, v, t, tolerance(path), what, expected_path(path))


@pytest.mark.parametrize("solver", ["proxsuite", "daqp"])
@HYPOTHESIS
@given(
    q=S.joint_positions(),
    v=S.joint_velocities(),
    reference=S.references(),
    t=S.times(),
    kp=S.stiffnesses(),
    posture=S.joint_positions(),
    kq=S.posture_stiffnesses(),
)
def test_level_by_level_solve_is_the_closed_form_too(robot, solver, q, v, reference, t, kp, posture, kq):
    """The same laws with the one-QP shortcut off: level 0 alone (with its regulariser), then level 1.

    Level 1 runs on the null space of level 0's rows (wbc.solve.null_space_level),
    so it keeps level 0's task accelerations exactly: the torque is the closed
    form's to the solvers' tolerance (unconstrained torques here reach 1e3 N·m).
    """
    dq = np.full(robot.nv, 3.0)
    for (qp, closed_form), what in (
        (impedance_pair(robot, reference, kp, dq, solver, limits=[]), "impedance"),
        (osc_pair(robot, reference, kp, 1.0, posture, kq, dq, solver, limits=[]), "OSC"),
    ):
        assert hasattr(qp.qp, "equality_first"), "HierarchicalQP(equality_first=...) is the documented switch"
        qp.qp.equality_first = False
        scale = float(np.max(np.abs(closed_form(q, v, t))))
        bound = tolerance(solver) + 1e-8 * scale
        assert_same_torque(qp, closed_form, q, v, t, bound, f"{what}, level by level ({solver})", "solver")
        assert not qp.qp.info.equality_first


# --- (b) default limits, none binding ----------------------------------------------

#: Distance from every limit row the closed-form solution must keep for the
#: state to count as "no limit binds" [N·m for torque rows, rad/s² for bounds].
NOT_BINDING_MARGIN = 1e-3

#: Calm states: away from the joint ends, slow, target a few cm from the flange.
calm = {
    "q": S.joint_positions(margin=0.25),
    "v": S.joint_velocities(0.1),
    "offset": S.offsets(0.04),
    "circle": st.booleans(),
    "t": S.times(),
    "kp": S.stiffnesses(50.0, 2000.0),
}


def calm_reference(robot, q, offset, circle):
    center = flange_position(robot, q) + offset
    return Circle(center, 0.03, 0.25) if circle else Fixed(center)


#: Of the examples Hypothesis draws for each (b) test, how many must pass the
#: no-binding filter and reach the comparison. A Hypothesis test only fails
#: when no example passes ``assume``; the (b) tests count the ones that reach
#: the check instead (measured: 30 of 30 examples for every path and test,
#: the calm states are chosen so that most are; 20 leaves room for other seeds).
MIN_REACHED = 20


@pytest.mark.parametrize("path", PATHS)
@osqp_quiet
def test_impedance_qp_is_the_jt_law_when_no_limit_binds(robot, path):
    @HYPOTHESIS
    @given(kq=S.joint_dampings(), **calm)
    def check(reached, q, v, offset, circle, t, kp, kq):
        reference = calm_reference(robot, q, offset, circle)
        limits = default_limits(robot)
        qp, jt = impedance_pair(robot, reference, kp, kq, path, limits)
        touched = binding_limits(robot, limits, q, v, jt(q, v, t), qp.dt, NOT_BINDING_MARGIN)
        assume(not touched)
        reached.append(1)
        what = f"impedance vs J^T, limits on ({path})"
        assert_same_torque(qp, jt, q, v, t, tolerance(path), what, expected_path(path))

    n = count_reached(check)
    assert n >= MIN_REACHED, f"{path}: only {n} states passed the no-binding filter"


@pytest.mark.parametrize("path", PATHS)
@osqp_quiet
def test_impedance_stack_is_its_closed_form_when_no_limit_binds(robot, path):
    """wbc.stacks.impedance_controller as shipped (null-space posture, default limits) against JTImpedance.

    Near the home (its posture), so that the posture torque stays within the wrist's 12 N·m.
    """

    @HYPOTHESIS
    @given(dq=S.joint_offsets(0.5), **{k: calm[k] for k in ("v", "offset", "circle", "t", "kp")})
    def check(reached, dq, v, offset, circle, t, kp):
        q = robot.home + dq
        reference = calm_reference(robot, q, offset, circle)
        solver, compiled = path_options(path)
        qp = force_path(impedance_controller(robot, reference, kp, solver, compiled=compiled), path)
        jt = JTImpedance(robot, reference, stiffness=kp, posture_stiffness=POSTURE_STIFFNESS)
        touched = binding_limits(robot, qp.limits, q, v, jt(q, v, t), qp.dt, NOT_BINDING_MARGIN)
        assume(not touched)  # a fresh controller: no previous command, so no torque-rate band yet
        reached.append(1)
        what = f"impedance stack vs its closed form ({path})"
        assert_same_torque(qp, jt, q, v, t, tolerance(path), what, expected_path(path))

    n = count_reached(check)
    assert n >= MIN_REACHED, f"{path}: only {n} states passed the no-binding filter"


@pytest.mark.parametrize("path", PATHS)
@osqp_quiet
def test_osc_qp_is_closed_form_osc_when_no_limit_binds(robot, path):
    @HYPOTHESIS
    @given(zeta=S.damping_ratios(), dq_posture=S.joint_offsets(0.3), kq=S.posture_stiffnesses(0.0, 10.0), **calm)
    def check(reached, q, v, offset, circle, t, kp, zeta, dq_posture, kq):
        reference = calm_reference(robot, q, offset, circle)
        posture = q + dq_posture  # a posture torque of a few N·m: within the wrist's 12 N·m
        limits = default_limits(robot)
        dq = np.full(robot.nv, 2.0)
        qp, cf = osc_pair(robot, reference, kp, zeta, posture, kq, dq, path, limits)
        touched = binding_limits(robot, limits, q, v, cf(q, v, t), qp.dt, NOT_BINDING_MARGIN)
        assume(not touched)
        reached.append(1)
        what = f"OSC QP vs closed form, limits on ({path})"
        assert_same_torque(qp, cf, q, v, t, tolerance(path), what, expected_path(path))

    n = count_reached(check)
    assert n >= MIN_REACHED, f"{path}: only {n} states passed the no-binding filter"


def test_binding_check_is_not_vacuous(robot):
    """The no-binding filter above does reject states where a limit binds."""
    q = robot.home.copy()
    reference = Fixed(flange_position(robot, q) + np.array([0.3, 0.0, 0.0]))
    limits = default_limits(robot)
    _, jt = impedance_pair(robot, reference, 8000.0, np.full(7, 5.0), "proxsuite", limits)
    tau = jt(q, np.zeros(7), 0.0)
    assert np.any(np.abs(tau) > robot.limits.tau_max), "setup: 0.3 m at 8000 N/m must exceed a torque limit"
    assert "TorqueLimit" in binding_limits(robot, limits, q, np.zeros(7), tau, 1e-3, NOT_BINDING_MARGIN)


# --- (c) critical damping ----------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(Lambda=S.spd_matrices(), k=st.floats(10.0, 1e4), zeta=st.floats(0.0, 3.0))
def test_critical_damping_isotropic_identity(Lambda, k, zeta):
    K = k * np.eye(3)
    D = critical_damping(Lambda, np.full(3, k), zeta)
    np.testing.assert_allclose(D, D.T, rtol=0, atol=1e-9 * np.max(np.abs(D)) + 1e-12,
                               err_msg="D must be symmetric")
    lhs = D @ np.linalg.solve(Lambda, D)
    np.testing.assert_allclose(lhs, 4.0 * zeta**2 * K, rtol=0, atol=1e-8 * k,
                               err_msg=f"D Lambda^-1 D != 4 zeta^2 K (zeta={zeta}, k={k})")
    # For K = k I the docstring's closed form: D = 2 zeta sqrt(k) Lambda^(1/2).
    root = scipy.linalg.sqrtm(Lambda).real
    np.testing.assert_allclose(D, 2.0 * zeta * np.sqrt(k) * root, rtol=0,
                               atol=1e-8 * np.sqrt(k) * np.max(root))


@settings(max_examples=50, deadline=None)
@given(
    Lambda=S.spd_matrices(),
    stiffness=S.unit_arrays(3).map(lambda u: 10.0 + 5000.0 * u),
    zeta=st.floats(0.0, 3.0),
)
def test_critical_damping_every_mode_has_the_ratio(Lambda, stiffness, zeta):
    """Modes from the generalized eigenproblem K phi = w^2 Lambda phi (phi^T Lambda phi = 1)."""
    K = np.diag(stiffness)
    D = critical_damping(Lambda, stiffness, zeta)
    np.testing.assert_allclose(D @ np.linalg.solve(Lambda, D), 4.0 * zeta**2 * K, rtol=0,
                               atol=1e-8 * np.max(stiffness),
                               err_msg="D Lambda^-1 D != 4 zeta^2 K (anisotropic K)")
    w2, Phi = scipy.linalg.eigh(K, Lambda)
    omega = np.sqrt(w2)
    modal = Phi.T @ D @ Phi  # 2 zeta omega_i on the diagonal, 0 off it (the modes decouple)
    scale = max(1.0, float(np.max(np.abs(modal))))
    off = modal - np.diag(np.diag(modal))
    assert np.max(np.abs(off)) <= 1e-8 * scale, f"D couples the modes of (Lambda, K): {modal}"
    ratios = np.diag(modal) / (2.0 * omega)
    np.testing.assert_allclose(ratios, zeta, rtol=0, atol=1e-8, err_msg=f"modal damping ratios {ratios}")


@settings(max_examples=30, deadline=None)
@given(Lambda=S.spd_matrices(max_condition=100.0), k=st.floats(10.0, 1e4), zeta=st.floats(0.05, 0.95))
def test_critical_damping_closed_loop_poles(Lambda, k, zeta):
    """Underdamped case: every pole of the closed loop has -Re(s)/|s| = zeta."""
    D = critical_damping(Lambda, np.full(3, k), zeta)
    n = 3
    A = np.block([
        [np.zeros((n, n)), np.eye(n)],
        [-np.linalg.solve(Lambda, k * np.eye(n)), -np.linalg.solve(Lambda, D)],
    ])
    poles = np.linalg.eigvals(A)
    ratio = -poles.real / np.abs(poles)
    np.testing.assert_allclose(ratio, zeta, rtol=0, atol=1e-6, err_msg=f"poles {poles}")


# --- (d) residual and objective ----------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(
    A=S.unit_arrays((4, 7), -2.0, 2.0),
    b=S.unit_arrays(4, -5.0, 5.0),
    W=st.one_of(st.none(), S.spd_matrices(4, 100.0, 3.0)),
    weight=st.floats(1e-3, 1e3),
    x1=S.unit_arrays(7, -10.0, 10.0),
    x2=S.unit_arrays(7, -10.0, 10.0),
)
def test_objective_is_the_residual_cost_up_to_a_constant(A, b, W, weight, x1, x2):
    residual = Residual(A, b, W)
    objective = residual.objective(weight)
    W_ = np.eye(4) if W is None else W

    def cost(x):  # 1/2 w (Ax - b)^T W (Ax - b), written out here
        r = A @ x - b
        return 0.5 * weight * float(r @ W_ @ r)

    for x in (x1, x2):
        assert residual.value(x, weight) == pytest.approx(cost(x), rel=1e-10, abs=1e-9)
    d_objective = objective.value(x1) - objective.value(x2)
    d_cost = cost(x1) - cost(x2)
    scale = max(1.0, abs(cost(x1)), abs(cost(x2)))
    assert abs(d_objective - d_cost) <= 1e-9 * scale, (
        f"Objective.value differences {d_objective} != residual cost differences {d_cost}"
    )
    # the dropped constant is 1/2 w b^T W b
    constant = 0.5 * weight * float(b @ W_ @ b)
    assert cost(x1) - objective.value(x1) == pytest.approx(constant, rel=1e-9, abs=1e-9 * scale)
    np.testing.assert_allclose(objective.H, objective.H.T, rtol=0, atol=1e-12 * np.max(np.abs(objective.H)))


# --- (e) static stiffness ----------------------------------------------------------

PUSH_START = 0.2  # [s] at rest on the target first
PUSH_LENGTH = 1.3  # [s] critically damped task-space loop: settles to < 1 % well within this
PUSH_FORCE = np.array([30.0, 0.0, 0.0])  # [N] the lab's push, at the flange point


def make_osc(kind, robot, reference, kp):
    if kind == "osc-qp":
        return osc_controller(robot, reference, kp)
    return ClosedFormOSC(robot, reference, stiffness=kp)


@pytest.mark.slow
@pytest.mark.parametrize("kp", [1500.0, 500.0])
@pytest.mark.parametrize("kind", ["osc-qp", "osc-closed-form"])
def test_constant_flange_push_settles_at_f_over_kp(robot, kind, kp):
    x_home = flange_position(robot, robot.home)
    reference = Fixed(x_home)
    push = Push(
        force=PUSH_FORCE, start=PUSH_START, duration=PUSH_LENGTH, body="panda_link8", offset=(0.0, 0.0, 0.0)
    )
    controller = make_osc(kind, robot, reference, kp)
    log = run(robot, controller, Scenario(reference=reference, push=push, duration=PUSH_START + PUSH_LENGTH))
    assert log.qp_failures == 0, f"{kind}: {log.qp_failures} QP failures"

    expected = float(np.linalg.norm(PUSH_FORCE)) / kp  # a spring of stiffness Kp under |F|
    direction = PUSH_FORCE / np.linalg.norm(PUSH_FORCE)
    settled = log.window(PUSH_START + PUSH_LENGTH - 0.1, PUSH_START + PUSH_LENGTH)
    displacement = np.mean(log.x[settled], axis=0) - x_home
    along = float(displacement @ direction)
    across = float(np.linalg.norm(displacement - along * direction))
    print(f"{kind} kp={kp:g}: settled {along * 1e3:.4f} mm along, {across * 1e3:.4f} mm across, "
          f"F/Kp = {expected * 1e3:.4f} mm")
    assert along == pytest.approx(expected, rel=0.02), (
        f"{kind}, Kp = {kp:g} N/m: settled {along * 1e3:.3f} mm along the push, "
        f"F/Kp = {expected * 1e3:.3f} mm"
    )
    assert across < 0.02 * expected, f"{kind}: displacement across the push {across * 1e3:.3f} mm"
    speed = float(np.max(np.linalg.norm(log.xd[settled], axis=1)))
    assert speed < 1e-3, f"{kind}: not settled, flange speed {speed:.2e} m/s at the end of the push"


@pytest.mark.parametrize(("compiled", "kkt"), [(True, "compiled-kkt"), (False, "kkt")])
def test_posture_on_a_floating_base_is_the_closed_form_contact_inverse_dynamics(rng, compiled, kkt):
    r"""wbc.PostureTask, the arm's posture task, on the Go2's floating base (``base=True``): with the feet held and no
    inequality active the QP is :class:`~wbc.baselines.ContactInverseDynamics`' closed form
    (:math:`\ddot q^* = K (q_d \ominus q) - D\nu` projected on the contacts, least-norm forces), on both paths;
    JointPostureTask, its older name, gives the same torques (to rounding)."""
    from test_contact_qp import contact_qp, legged, near_stance, rel, satisfied

    import wbc
    from wbc.baselines import ContactInverseDynamics
    from wbc.contacts import PointContact
    from wbc.tasks.contact_force_task import ContactForceTask

    robot = legged("go2")
    stiffness = rng.uniform(50.0, 400.0, robot.nv)

    def controller(posture):
        stack = wbc.Stack(robot, limits=[])
        stack.add(posture, priority=0)
        stack.add(ContactForceTask(robot), priority=1)
        feet = [PointContact(f, mu=1.0, min_normal_force=0.0) for f in robot.feet]
        return contact_qp(stack, feet, compiled=compiled)

    qp = controller(wbc.PostureTask(robot, kp=stiffness, base=True))
    older = controller(wbc.JointPostureTask(robot, kp=stiffness, base=True))
    law = ContactInverseDynamics(robot, kp=stiffness)
    inactive = 0
    for q, v in (near_stance(robot, rng) for _ in range(40)):
        tau, tau_older, tau_law = (c(q, v, 0.0) for c in (qp, older, law))
        if satisfied(qp, np.concatenate([law.acceleration, law.forces.ravel()])):  # else a limit binds the law's
            inactive += 1
            assert (qp.last_path, older.last_path) == (kkt, kkt)
            assert rel(qp.last_ddq, law.acceleration) < 1e-9
            assert rel(tau, tau_law) < 1e-9
            assert rel(tau_older, tau) < 1e-12
    assert inactive >= 12, f"only {inactive} of 40 states left every inequality inactive"


def test_posture_with_base_rows_needs_a_floating_base(robot):
    from wbc.exceptions import TaskDefinitionError

    with pytest.raises(TaskDefinitionError, match="base=True needs a floating-base robot"):
        PostureTask(robot, base=True)
