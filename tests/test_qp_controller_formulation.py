"""One controller step for both kinds of robot: the formulation comes from the stack, the step and the chain are one."""

from __future__ import annotations

import numpy as np
import pytest

import wbc
from wbc.contact_qp import ContactFormulation
from wbc.contacts import PointContact
from wbc.formulation import FixedBase
from wbc.robots.legged import stance
from wbc.status import Rung
from wbc.tasks.joint_posture_task import JointPostureTask

PHASES = {"dynamics", "assembly", "solve", "total"}


def _unreachable_stance(compiled, **options):
    """A Go2 whose feet must each push 2 kN down: no torque within the limits does it (the QP fails)."""
    robot = wbc.go2()
    stack = wbc.Stack(robot, limits=[])
    stack.add(JointPostureTask(robot, kp=100.0), priority=0)
    for foot in robot.feet:
        stack.add_contact(PointContact(foot, min_normal_force=2000.0))
    return robot, wbc.QPController(stack, "daqp-native", compiled=compiled, **options)


def test_the_formulation_follows_from_the_stack_and_the_step_reports_alike():
    arm = wbc.stacks.controller("osc")
    legged = wbc.stacks.controller("go2-stand")
    assert type(arm) is type(legged) is wbc.QPController
    assert type(arm.formulation) is FixedBase
    assert type(legged.formulation) is ContactFormulation
    # The rungs follow from the formulation: a floating base has no J^T law.
    assert arm.fallback_chain == (Rung.RELAXED, Rung.JT, Rung.BRAKE)
    assert legged.fallback_chain == (Rung.RELAXED, Rung.BRAKE)
    assert set(arm.fallbacks) == {"relaxed", "jt", "brake"}
    assert set(legged.fallbacks) == {"relaxed", "brake"}
    robot = arm.robot
    arm_result = arm.step(robot.home.copy(), np.zeros(robot.nv), 0.0)
    go2 = legged.robot
    legged.start(stance(go2), np.zeros(go2.nv))
    first = legged.step(stance(go2), np.zeros(go2.nv), 0.0)  # the numpy path's first step sets the targets
    assert first.path == "kkt"
    legged_result = legged.step(stance(go2), np.zeros(go2.nv), 0.002)
    for result in (arm_result, legged_result):
        assert set(result.phase_us) == PHASES
        total = result.phase_us["total"]
        assert total > 0.0
        assert sum(result.phase_us[p] for p in ("dynamics", "assembly", "solve")) == pytest.approx(total)
        assert result.rung is Rung.QP
    assert arm_result.forces == {}
    assert set(legged_result.forces) == set(go2.feet)
    assert sum(arm.steps_by_path.values()) == 1
    assert legged.steps_by_path == {"compiled": 1, "closed_form": 1, "solver": 0, "fallback": 0}
    assert legged_result.path == "compiled-kkt"
    assert legged_result.ddq.shape == (go2.nv,)
    np.testing.assert_array_equal(legged.last_x[: go2.nv], legged_result.ddq)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_floating_base_follows_the_chain_it_is_given(compiled):
    robot, controller = _unreachable_stance(compiled, fallback_chain=("brake",))
    assert controller.fallback_chain == (Rung.BRAKE,)
    q = stance(robot)
    v = np.zeros(robot.nv)
    v[6:] = np.linspace(-2.0, 2.0, robot.na)
    tau = controller(q, v, 0.0)
    # No relaxed rung was asked for: straight to the brake, whose torque with no QP torque yet is
    # the joint damping alone, clipped: clip(0 - D v_a).
    assert controller.status.rung is Rung.BRAKE
    assert controller.status.reason.startswith("qp: ")
    assert "relaxed" not in controller.status.reason
    expected = np.clip(-controller.safe_damping * v[6:], -robot.tau_max, robot.tau_max)
    np.testing.assert_array_equal(tau, expected)
    assert controller.fallbacks == {"relaxed": 0, "brake": 1}
    assert controller.steps_by_path["fallback"] == 1 and controller.failed
    assert controller.first_fallbacks["brake"] is controller.status
    assert controller.forces and all(np.all(np.isfinite(f)) for f in controller.forces.values())


def test_the_relaxed_rung_of_either_base_is_the_same_loop(caplog):
    robot, controller = _unreachable_stance(True)
    tau = controller(stance(robot), np.zeros(robot.nv), 0.0)
    assert controller.status.rung is Rung.RELAXED
    # The contact QP without its soft rows: its torque is the one the formulation makes of x.
    state = controller.last_state
    planned = controller.formulation.torque(state, controller.last_x)
    np.testing.assert_allclose(tau, np.clip(planned, -robot.tau_max, robot.tau_max), rtol=0, atol=1e-9)
    assert any("fallback relaxed" in record.getMessage() for record in caplog.records)


def test_a_qp_torque_that_is_not_finite_on_the_arm_goes_to_the_relaxed_rung(monkeypatch):
    controller = wbc.stacks.controller("osc", compiled=False)
    robot = controller.robot
    monkeypatch.setattr(controller.qp, "solve", lambda state, t, dt: np.full(robot.nv, np.nan))
    q, v = robot.home.copy(), np.zeros(robot.nv)
    tau = controller(q, v, 0.0)
    assert controller.status.rung is Rung.RELAXED
    assert controller.status.reason.startswith("qp: the torque is not finite")
    # The relaxed rung's torque: M ddq + h of its accelerations (an independent Pinocchio pass), clipped.
    state = robot.compute_state(q, v, (), mass_matrix=True)
    raw = state.M @ controller.last_ddq + state.h
    np.testing.assert_allclose(tau, np.clip(raw, -robot.tau_max, robot.tau_max), rtol=0, atol=1e-9)
