"""The DCM pattern and its feedback law against independent computations (integrations, finite differences)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.locomotion import DcmFeedback, DcmPlan, SupportPolygon, natural_frequency

H = 1e-6  # finite-difference step [s]
COPS = np.array([[0.0, -0.1], [0.2, 0.1], [0.4, -0.1], [0.4, 0.0]])  # right, left, right, then both
DURATIONS = np.array([0.7, 0.7, 0.7, 1.0])
Z = 0.8  # CoM height [m]


def plans():
    single = DcmPlan.plan(COPS, DURATIONS, com_height=Z, t0=0.5, initial_com=[0.0, 0.0])
    double = DcmPlan.plan(COPS, DURATIONS, com_height=Z, double_support=0.2, initial_cop=[0.0, 0.0], t0=0.5)
    return {"single": single, "double": double}


def test_end_of_step_dcms_by_the_backward_recursion():
    plan = plans()["single"]
    omega = natural_frequency(Z)
    xi = COPS[-1]
    expected = []
    for p, T in zip(COPS[::-1], DURATIONS[::-1], strict=True):
        expected.append(xi)
        xi = p + math.exp(-omega * T) * (xi - p)  # Englsberger: xi_ini = p + e^{-omega T}(xi_eos - p)
    np.testing.assert_allclose(plan.step_end_dcm, expected[::-1])
    np.testing.assert_allclose(plan(0.5).dcm, xi)


@pytest.mark.parametrize("name", ["single", "double"])
def test_the_reference_is_continuous_and_ends_at_the_final_dcm(name):
    plan = plans()[name]
    for t in plan.starts[1:]:
        before, after = plan(t - 1e-9), plan(t + 1e-9)
        np.testing.assert_allclose(before.dcm, after.dcm, atol=1e-7, err_msg=f"DCM at {t}")
        np.testing.assert_allclose(before.com, after.com, atol=1e-7, err_msg=f"CoM at {t}")
        np.testing.assert_allclose(before.com_velocity, after.com_velocity, atol=1e-6, err_msg=f"CoM velocity at {t}")
        if name == "double":  # a ramping CoP is continuous, so is the DCM's velocity
            np.testing.assert_allclose(before.cop, after.cop, atol=1e-7)
            np.testing.assert_allclose(before.dcm_velocity, after.dcm_velocity, atol=1e-6)
    assert plan.t_end == pytest.approx(0.5 + DURATIONS.sum())
    np.testing.assert_allclose(plan(plan.t_end).dcm, COPS[-1], atol=1e-12)
    late = plan(plan.t_end + 10.0)
    np.testing.assert_allclose(late.dcm, COPS[-1], atol=1e-12)
    np.testing.assert_allclose(late.com, COPS[-1], atol=1e-6)  # the CoM comes to rest on it


@pytest.mark.parametrize("name", ["single", "double"])
@pytest.mark.parametrize("t", [0.61, 1.05, 1.25, 1.95, 2.55, 3.1])
def test_dynamics_hold_along_the_plan(name, t):
    plan = plans()[name]
    omega = plan.omega
    ref, ahead, behind = plan(t), plan(t + H), plan(t - H)
    np.testing.assert_allclose(ref.dcm_velocity, (ahead.dcm - behind.dcm) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(ref.dcm_velocity, omega * (ref.dcm - ref.cop), atol=1e-12)
    np.testing.assert_allclose(ref.com_velocity, (ahead.com - behind.com) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(ref.com_velocity, omega * (ref.dcm - ref.com), atol=1e-9)  # c_dot = omega (xi - c)
    np.testing.assert_allclose(ref.com_acceleration, (ahead.com_velocity - behind.com_velocity) / (2 * H), atol=1e-5)
    np.testing.assert_allclose(ref.com_acceleration, omega**2 * (ref.com - ref.cop), atol=1e-9)


def test_the_dcm_matches_a_backward_integration_of_its_ode():
    plan = plans()["double"]
    omega, h = plan.omega, 5e-4
    ts = np.arange(plan.t_end, 0.5 - h / 2, -h)
    xi = COPS[-1].copy()
    for t in ts[:-1]:  # backward in time: stable; Heun steps
        k1 = omega * (xi - plan(t).cop)
        guess = xi - h * k1
        k2 = omega * (guess - plan(t - h).cop)
        xi = xi - h / 2 * (k1 + k2)
    np.testing.assert_allclose(plan(0.5).dcm, xi, atol=1e-6)


def test_the_cop_ramps_linearly_in_double_support():
    plan = plans()["double"]
    # step 1 begins at 0.5 + 0.7 with the ramp from COPS[0] to COPS[1] over 0.2 s
    np.testing.assert_allclose(plan(1.2 + 0.05).cop, COPS[0] + 0.25 * (COPS[1] - COPS[0]))
    np.testing.assert_allclose(plan(1.2 + 0.3).cop, COPS[1])
    np.testing.assert_allclose(plan(0.55).cop, [0.0, -0.025])  # the first step ramps from the initial CoP


def test_feedback_law_by_hand():
    law = DcmFeedback(omega=3.5, gain=2.0)
    p = law([0.10, 0.02], [0.08, 0.0], [0.35, 0.0])
    # xi_ref - xi_dot_ref / omega + (1 + k / omega)(xi - xi_ref)
    np.testing.assert_allclose(p, [0.08 - 0.1 + (1 + 2 / 3.5) * 0.02, (1 + 2 / 3.5) * 0.02])
    sole = SupportPolygon.rectangle([0.0, 0.0], 0.0, 0.1, 0.05)
    np.testing.assert_allclose(law([0.5, 0.0], [0.0, 0.0], [0.0, 0.0], support=sole), [0.1, 0.0])


def test_closed_loop_dcm_error_decays_at_the_gain():
    plan = plans()["double"]
    law = DcmFeedback(omega=plan.omega, gain=3.0)
    dt, t = 1e-4, 0.6
    xi = plan(t).dcm + np.array([0.02, -0.01])
    for _ in range(5000):  # 0.5 s, with the pendulum's xi_dot = omega (xi - p)
        ref = plan(t)
        p = law(xi, ref.dcm, ref.dcm_velocity)
        xi = xi + dt * plan.omega * (xi - p)
        t += dt
    np.testing.assert_allclose(xi - plan(t).dcm, np.array([0.02, -0.01]) * math.exp(-3.0 * 0.5), rtol=1e-2)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: DcmPlan.plan([[0, 0, 0]], [1.0], com_height=Z), "cops must be a finite array of shape (n, 2)"),
        (lambda: DcmPlan.plan(COPS, [1.0], com_height=Z), "durations must have shape (4,), got shape (1,)"),
        (lambda: DcmPlan.plan(COPS, [1.0, 0.0, 1.0, 1.0], com_height=Z), "durations[1] must be > 0, got 0"),
        (lambda: DcmPlan.plan(COPS, [1.0, 0.1, 1.0, 1.0], com_height=Z, double_support=0.2),
         "durations[1] must be >= 0.2 (the double support), got 0.1"),
        (lambda: DcmPlan.plan(COPS, DURATIONS, com_height=-1.0), "com_height must be > 0, got -1"),
        (lambda: DcmPlan.plan(COPS, DURATIONS, com_height=Z, double_support=-0.1), "double_support must be >= 0"),
        (lambda: DcmPlan.plan(COPS, DURATIONS, com_height=Z, final_dcm=[0.0]), "final_dcm must have shape (2,)"),
        (lambda: DcmFeedback(omega=0.0, gain=1.0), "omega must be > 0, got 0"),
        (lambda: DcmFeedback(omega=3.0, gain=-1.0), "gain must be >= 0, got -1"),
    ],
)
def test_errors(make, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        make()
    assert message in str(excinfo.value)
