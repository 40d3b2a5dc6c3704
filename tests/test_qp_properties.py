"""Properties of the per-step QP that hold for every state, target and gain.

For random states over the whole joint ranges and velocity limits, random
targets in the workspace and stiffnesses up to 10000 N/m, with the default
limits (torque, viable joint position, joint velocity), on the impedance and
OSC stacks of :mod:`wbc.stacks`:

* every QP the step solved (``QPController.qp.last_problems``) has a symmetric
  positive semi-definite Hessian;
* the commanded torque is finite and within the torque limits, whether the QP
  solved, a lower level was dropped, or the fallback acted;
* multiplying every task weight by the same c > 0 does not change the torque
  (each level's objective is scaled, its minimisers are not).
"""

from __future__ import annotations

import numpy as np
import pytest
import strategies as S
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

from helpers import qp_controller
from wbc.robots import PANDA_JOINT_DAMPING
from wbc.qp_controller import QPController
from wbc.stacks import impedance_controller, osc_controller
from wbc.tasks import ImpedanceTask, JointDampingTask, OSCTask, PostureTask

#: 25 examples: a random state over the whole ranges is often one the limits
#: cannot satisfy, and an infeasible step currently costs the native solver
#: up to seconds (tests/test_fallback.py, test_an_infeasible_step_returns_in_bounded_time).
HYPOTHESIS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

STACKS = {"impedance": impedance_controller, "osc": osc_controller}

state = {
    "q": S.joint_positions(),
    "v": S.joint_velocities(),
    "reference": S.references(),
    "t": S.times(),
    "kp": S.stiffnesses(50.0, 10000.0),
    "stack": st.sampled_from(sorted(STACKS)),
}


@HYPOTHESIS
@given(**state)
def test_every_hessian_is_symmetric_psd(robot, q, v, reference, t, kp, stack):
    controller = STACKS[stack](robot, reference, kp)
    controller(q, v, t)
    problems = controller.qp.last_problems
    assert problems, "the step must record the QPs it solved"
    for k, qp in enumerate(problems):
        H = np.asarray(qp.H)
        n = H.shape[0]
        assert H.shape == (n, n) == (robot.nv, robot.nv), f"problem {k}: H has shape {H.shape}"
        assert np.all(np.isfinite(H)), f"problem {k}: H is not finite"
        scale = float(np.max(np.abs(H)))
        asym = float(np.max(np.abs(H - H.T)))
        assert asym <= 1e-12 * scale, f"problem {k} ({stack}): H is not symmetric, max |H - H^T| = {asym:.3e}"
        eig = np.linalg.eigvalsh(0.5 * (H + H.T))
        assert eig[0] >= -1e-10 * eig[-1], (
            f"problem {k} ({stack}): H is not PSD, eigenvalues {eig} (kp={kp:g})"
        )


@HYPOTHESIS
@given(**state)
def test_torque_is_finite_and_within_the_limits(robot, q, v, reference, t, kp, stack):
    controller = STACKS[stack](robot, reference, kp)
    tau = controller(q, v, t)
    status = "failed" if controller.qp_failures else ("degraded" if controller.degraded_steps else "solved")
    note(f"status: {status}; {controller.qp.info.message}")
    assert tau.shape == (robot.nv,)
    assert np.all(np.isfinite(tau)), f"{stack} ({status}): torque is not finite: {tau}"
    over = np.abs(tau) - robot.limits.tau_max
    assert np.all(over <= 1e-9), (
        f"{stack} ({status}): |tau| exceeds the limits by up to {np.max(over):.3e} N·m: {tau}"
    )


def scaled_stack(robot, stack, reference, kp, weight, solver):
    """The stacks of :mod:`wbc.stacks` with every task weight multiplied by ``weight``."""
    if stack == "impedance":
        tasks = [
            (ImpedanceTask(
                robot, kp, joint_damping=PANDA_JOINT_DAMPING, reference=reference), 0, weight),
            (JointDampingTask(robot, PANDA_JOINT_DAMPING), 1, weight),
        ]
    else:
        tasks = [
            (OSCTask(robot, kp, reference=reference), 0, weight),
            (PostureTask(robot), 1, weight),
        ]
    return qp_controller(robot, tasks, solver=solver)


#: Torque agreement between a stack and its weight-scaled copy, relative to
#: max(1 N·m, |tau|). daqp (dual active set) solves these 7-variable QPs to
#: round-off: 1e-8 (measured 2e-10 over 300 random states with c in
#: [1e-3, 1e3]). The native proxsuite stops at an absolute KKT residual of
#: 1e-9 in cost units; scaling the cost by c moves that stopping point, and
#: the null-space regulariser (1e-6 of the level's scale) makes the top level
#: ill-conditioned (~1e6), so where a limit couples the null space to the
#: task the torque moves by up to ~1e-5 of its scale (measured: 1.4e-5 worst,
#: 4e-8 at the 99th percentile): 1e-4.
SCALE_TOLERANCE = {"proxsuite": 1e-4, "daqp": 1e-8}


#: States for the scaling test: slower and off the joint ends, so that most
#: are feasible (an infeasible one gives the brake for any weights, a trivial case).
scaling_state = {**state, "q": S.joint_positions(margin=0.1), "v": S.joint_velocities(0.3)}


@pytest.mark.parametrize("solver", sorted(SCALE_TOLERANCE))
@HYPOTHESIS
@given(c=st.floats(1e-3, 1e3), **scaling_state)
def test_scaling_every_weight_leaves_the_torque_unchanged(robot, solver, q, v, reference, t, kp, stack, c):
    base = scaled_stack(robot, stack, reference, kp, 1.0, solver)
    scaled = scaled_stack(robot, stack, reference, kp, c, solver)
    tau = base(q, v, t)
    tau_c = scaled(q, v, t)
    status = (base.qp_failures, base.degraded_steps)
    status_c = (scaled.qp_failures, scaled.degraded_steps)
    note(f"status (failures, degraded): w=1 {status}, w={c:g} {status_c}")
    assert status == status_c, f"{stack}: weights x {c:g} changed the outcome: {status} -> {status_c}"
    scale = max(1.0, float(np.max(np.abs(tau))))
    err = float(np.max(np.abs(tau - tau_c)))
    assert err <= SCALE_TOLERANCE[solver] * scale, (
        f"{stack} ({solver}): weights x {c:g} changed the torque by {err:.3e} N·m "
        f"(> {SCALE_TOLERANCE[solver]:.0e} x {scale:.3g}; status {status})\n{tau}\n{tau_c}"
    )
