"""The fallback chain, rung by rung, each forced by the failure that triggers it.

QPController's declared order (wbc.status.FALLBACK_CHAIN): when the QP's
first level fails, (1) the relaxed QP with the soft limits slacked, (2) the
lab's J^T law on the first Cartesian task clipped to the torque limits,
(3) the brake. The status says which rung acted and why; each torque is
finite and within its limit. tests/test_fallback.py covers the brake alone.

Failures forced:
- relaxed: a soft limit whose own bounds contradict (lb > ub on joint 3);
- jt: a hard torque row that admits no torque (so no QP, relaxed or not, has
  a solution) on a stack with a Cartesian task;
- brake: the same, plus a reference that returns NaN (so the J^T law has no
  finite torque either), or a stack without a Cartesian task.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from helpers import ContradictoryBounds, NoAdmissibleTorque, mujoco_truth, qp_controller, random_state

import wbc
from wbc.baselines import JTImpedance
from wbc.apps.cli import main
from wbc.limits import default_limits
from wbc.qp_controller import QPController
from wbc.stack import Stack, stack_of
from wbc.relax import SLACK_TOLERANCE
from wbc.stacks import impedance_controller, osc_controller
from wbc.status import FALLBACK_CHAIN, Rung
from wbc.tasks import JointDampingTask, PostureTask
from wbc.trajectory import Circle


class NaNAfter:
    """A circle that breaks (returns NaN) from time ``t_break`` on: a faulty trajectory generator."""

    def __init__(self, t_break):
        self.circle = Circle()
        self.t_break = t_break

    def __call__(self, t):
        x, xd, xdd = self.circle(t)
        if t >= self.t_break:
            return np.full(3, np.nan), xd, xdd
        return x, xd, xdd


STACKS = {"impedance": impedance_controller, "osc": osc_controller}


def stack_with(robot, kind, extra, reference=None, **kwargs):
    limits = [*default_limits(robot, torque_rate=None), *extra]
    return STACKS[kind](robot, reference or Circle(), 1500.0, limits=limits, name=kind, **kwargs)


def within_limits(robot, tau):
    return np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= robot.limits.tau_max + 1e-9)


@pytest.mark.parametrize("kind", sorted(STACKS))
def test_relaxed_rung_serves_a_contradictory_soft_limit(robot, rng, kind, caplog):
    controller = stack_with(robot, kind, [ContradictoryBounds()])
    with caplog.at_level(logging.WARNING, logger="wbc.qp_controller"):
        for step in range(3):
            q, v = random_state(robot, rng, speed=0.3)
            tau = controller(q, v, 0.001 * step)
            status = controller.status
            assert status.level == "relaxed", status.describe()
            assert within_limits(robot, tau), tau
            # The diagnosis names the limit and the joint, and by how much: the relaxed
            # acceleration a of joint 3 costs (a + 1)^2 + (1 - a)^2 in slacks, least at
            # a in [-1, 1], where the two sides' shortfalls add up to exactly 2 rad/s².
            on_joint3 = [v for v in status.violations if v.limit == "ContradictoryBounds"]
            assert {v.joint for v in on_joint3} == {"panda_joint3"}, status.violations
            assert {v.side for v in on_joint3} == {"upper", "lower"}
            assert sum(v.amount for v in on_joint3) == pytest.approx(2.0, abs=1e-5)
            assert "ContradictoryBounds on panda_joint3" in status.describe()
            # The QP's own check names the contradiction before any solver is asked.
            assert status.reason.startswith("qp: the limits contradict each other"), status.reason
            assert "joint 2: 1 > -1" in status.reason
            # The torque is the relaxed acceleration through the dynamics.
            truth = mujoco_truth(robot, q, v)
            np.testing.assert_allclose(tau, np.clip(truth.M @ controller.last_ddq + truth.bias,
                                                    -robot.limits.tau_max, robot.limits.tau_max), atol=1e-6)
    assert controller.fallbacks == {"relaxed": 3, "jt": 0, "brake": 0}
    assert controller.qp_failures == 3
    warnings = [r for r in caplog.records if "fallback relaxed" in r.getMessage()]
    assert len(warnings) == 1, "the first step of a rung is logged, once"


def test_relaxed_rung_keeps_the_other_soft_limits_when_it_can(robot, rng):
    """Only the contradictory limit is violated: the position and velocity limits hold."""
    controller = stack_with(robot, "osc", [ContradictoryBounds()])
    lim = robot.limits
    for _ in range(3):
        q = rng.uniform(lim.q_lower + 0.3, lim.q_upper - 0.3)
        v = 0.1 * rng.uniform(-lim.v_max, lim.v_max)
        controller(q, v, 0.0)
        others = [x for x in controller.status.violations if x.limit != "ContradictoryBounds"]
        assert others == [] or all(x.amount < 10 * SLACK_TOLERANCE for x in others), others


@pytest.mark.parametrize("kind", sorted(STACKS))
def test_jt_rung_when_no_qp_can_be_solved(robot, rng, kind):
    """No torque is admissible by the constraints: the J^T law, clipped, is what the robot gets."""
    reference = Circle()
    controller = stack_with(robot, kind, [NoAdmissibleTorque()], reference)
    lab = JTImpedance(robot, reference, stiffness=1500.0)
    for step in range(3):
        q, v = random_state(robot, rng, speed=0.3)
        t = 0.3 * step
        tau = controller(q, v, t)
        assert controller.status.level == "jt", controller.status.describe()
        assert "relaxed: the hard limits" in controller.status.reason
        assert within_limits(robot, tau)
        expected = np.clip(lab(q, v, t), -robot.limits.tau_max, robot.limits.tau_max)
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-9,
                                   err_msg="the jt rung must be the lab's law, clipped")
    assert controller.fallbacks == {"relaxed": 0, "jt": 3, "brake": 0}


def test_brake_rung_when_the_jt_law_is_not_finite(robot, rng):
    """The reference breaks (NaN) while no torque is admissible: only the brake is left."""
    damping = np.array([3.0, 4.0, 3.5, 2.5, 1.5, 1.0, 0.7])
    controller = stack_with(robot, "impedance", [NoAdmissibleTorque()], NaNAfter(0.002), safe_damping=damping)
    levels = []
    for step in range(4):
        q, v = random_state(robot, rng, speed=0.3)
        tau = controller(q, v, 0.001 * step)
        levels.append(controller.status.level)
        assert within_limits(robot, tau), tau
        if controller.status.level == "brake":
            h = mujoco_truth(robot, q, v).bias
            np.testing.assert_allclose(tau, np.clip(h - damping * v, -robot.limits.tau_max, robot.limits.tau_max),
                                       atol=1e-7)
            assert "jt: the torque is not finite" in controller.status.reason
    assert levels == ["jt", "jt", "brake", "brake"]


def test_brake_rung_for_a_joint_space_stack(robot, rng):
    tasks = [(PostureTask(robot), 0), (JointDampingTask(robot), 1)]
    controller = qp_controller(robot, tasks, [*default_limits(robot), NoAdmissibleTorque()])
    q, v = random_state(robot, rng, speed=0.3)
    tau = controller(q, v, 0.0)
    assert controller.status.level == "brake"
    assert "jt: the stack has no Cartesian task" in controller.status.reason
    assert within_limits(robot, tau)


def test_a_solved_step_after_a_fallback_reports_qp(robot, rng):
    controller = stack_with(robot, "osc", [])
    broken = ContradictoryBounds()
    controller.limits.append(broken)
    controller.qp.limits.append(broken)
    controller.formulation.relaxed.limits.append(broken)
    q, v = random_state(robot, rng, speed=0.1)
    controller(q, v, 0.0)
    assert controller.status.level == "relaxed"
    for limits in (controller.limits, controller.qp.limits, controller.formulation.relaxed.limits):
        limits.remove(broken)
    controller(q, v, 0.001)
    assert controller.status.level == "qp" and controller.status.reason == ""
    assert controller.fallbacks["relaxed"] == 1


@pytest.mark.parametrize(
    "chain", [("jt", "relaxed"), ("bogus",), ("relaxed", "relaxed"), ("qp", "brake")]
)
def test_chain_order_is_declared(robot, chain):
    with pytest.raises(wbc.TaskDefinitionError, match="fallback_chain"):
        stack_with(robot, "osc", [], fallback_chain=chain)


def test_chain_always_ends_with_the_brake(robot):
    controller = stack_with(robot, "osc", [], fallback_chain=("relaxed",))
    assert controller.fallback_chain == (Rung.RELAXED, Rung.BRAKE)
    assert stack_with(robot, "osc", []).fallback_chain == FALLBACK_CHAIN


def test_push_json_reports_fallbacks_by_level(capsys):
    code = main(["push", "--controller", "osc", "--json", "--duration", "0.05"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert result["fallbacks"] == {"relaxed": 0, "jt": 0, "brake": 0}
    assert result["qp_failures"] == 0
    assert result["first_fallback"] is None
    assert 0.0 < result["max_tau_rate_nm_s"] <= 1000.0 * (1 + 1e-9)


# --- the controller's and the limits' own edges -----------------------------------------


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda r: Stack(r).add("posture"), r"task must be a Task, got str"),
        (lambda r: Stack(r, [object()]), r"limits\[0\] must be a Limit, got object"),
        (lambda r: QPController([PostureTask(r)]), "stack must be a wbc.Stack"),
        (lambda r: QPController(Stack(r)), "the stack has no task"),
        (lambda r: QPController(stack_of(r, [[], [PostureTask(r)]])), r"priorities must be consecutive from 0, got \[1\]"),
        (lambda r: (lambda s, t: [s.add(t), s.add(t)])(Stack(r), PostureTask(r)), "is already in this stack"),
        (lambda r: [stack_of(r, [t]) for t in [PostureTask(r)] * 2], "is already in another stack"),
        (lambda r: [QPController(s) for s in [stack_of(r, [PostureTask(r)])] * 2], "the stack already drives"),
        (lambda r: Stack(r).add(PostureTask(r), priority=-1), r"priority must be a non-negative integer, got -1"),
        (lambda r: Stack(r).add(PostureTask(r), priority=0.5), r"priority must be a non-negative integer, got 0.5"),
        (lambda r: Stack(r).add(PostureTask(r), weight=0.0), r"weight must be > 0, got 0"),
        (lambda r: Stack(r).add(PostureTask(r), weight=float("nan")), r"weight must be finite, got nan"),
        (lambda r: __import__("wbc.limits", fromlist=["x"]).JointPositionLimit(r, margin=2.0),
         "margin must be below half the narrowest joint range"),
        (lambda r: __import__("wbc.limits", fromlist=["x"]).JointPositionLimit(r, a_max=0.0), "a_max must be > 0"),
        (lambda r: __import__("wbc.limits", fromlist=["x"]).JointVelocityLimit(r, deceleration=0.0),
         "deceleration must be > 0"),
        (lambda r: __import__("wbc.limits", fromlist=["x"]).TorqueLimit(r, rate=0.0), "rate must be > 0"),
        (lambda r: default_limits(r, torque_rate=-5.0), "rate must be >= 0"),
    ],
)
def test_bad_stacks_and_limits_are_refused_by_name(robot, make, fragment):
    with pytest.raises(wbc.TaskDefinitionError, match=fragment):
        make(robot)
