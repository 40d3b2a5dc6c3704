"""The shipped push scenario end to end, per controller, against its measured figures.

``wbc push --controller C --json`` for every controller, 4.5 s of simulated
time: the figures it reports (mean tracking error from 1 s to the push, the
peak displacement and commanded force in the push) are those of the default
8 s run, since the run is causal and the push ends at 4 s. The two QP stacks
run the same scenario on each of their paths too: as ``wbc push`` builds
them (most steps through the compiled step), on the general path
(``compiled=False``: the KKT shortcut and the solver) and with every step
solved by the solver; each path must give the same figures, so a bug on any
one of them shows here.

The bands are narrow on purpose: each figure is deterministic (two runs of a
command agree to the last printed digit, a QP stack's torques to the
solver's tolerance, the J^T law's to round-off), so the band only has to
cover another CPU, BLAS or a numerically different but equivalent
implementation of the same law, and a dropped or sign-flipped term must not
fit in it. The measured effect of such bugs is far larger: dropping ``h`` in
the compiled step takes the OSC stack's mean error from 0.018 mm to 1.13 mm
(x 60).

Measured with ``wbc push --controller C --json`` (8 s) on this machine:

=================  ==============  ===============  ===============
controller         mean_err_m      peak_disp_m      peak_force_n
=================  ==============  ===============  ===============
jt                 6.151e-3        2.1081e-2        32.527
impedance          4.509e-3        2.2811e-2        34.824
osc                1.827e-5        2.2209e-2        37.629
osc-closed-form    1.787e-5        2.2209e-2        37.628
=================  ==============  ===============  ===============
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from helpers import on_the_solver

from wbc.apps.cli import main
from wbc.apps.scenario import Push, Scenario, run
from wbc.robots import panda
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Circle

DURATION = "4.5"  # s: the push (3 s to 4 s) and half a second after it

#: The figures above, by controller.
MEASURED = {
    "jt": {"mean_err_m": 6.151e-3, "peak_disp_m": 2.1081e-2, "peak_force_n": 32.527},
    "impedance": {"mean_err_m": 4.509e-3, "peak_disp_m": 2.2811e-2, "peak_force_n": 34.824},
    "osc": {"mean_err_m": 1.827e-5, "peak_disp_m": 2.2209e-2, "peak_force_n": 37.629},
    "osc-closed-form": {"mean_err_m": 1.787e-5, "peak_disp_m": 2.2209e-2, "peak_force_n": 37.628},
}

#: Relative bands. The mean tracking error: 20 %, the issue's own figure
#: for "a band a dropped term cannot hide in"; the errors of the laws are
#: 6.2 mm (the J^T law lags the moving target against its joint damping),
#: 4.5 mm (the same law with the null-space posture) and 0.018 mm (OSC's
#: feed-forward), so 20 % also tells every pair of laws apart. The OSC error
#: is a start-up tail, the smallest figure here and the one most sensitive to
#: a different round-off: 20 % still. The push response: 5 %: the laws
#: render the same spring (F/Kp = 20 mm) with different damping and differ
#: by 5-8 % in peak displacement and 7-16 % in peak force, and a lost damping
#: term moves the peak by tens of per cent (tests/test_examples.py: +46 %).
BAND = {"mean_err_m": 0.20, "peak_disp_m": 0.05, "peak_force_n": 0.05}

#: The Panda's torque-rate limit [N·m/s], which the QP stacks keep on every step.
TORQUE_RATE = 1000.0


def push_report(controller: str) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["push", "--controller", controller, "--json", "--duration", DURATION])
    assert code == 0, f"wbc push --controller {controller} exited {code}"
    return json.loads(out.getvalue())


@pytest.fixture(scope="module", params=sorted(MEASURED))
def report(request):
    return request.param, push_report(request.param)


@pytest.mark.slow
def test_push_figures_are_the_measured_ones(report):
    controller, figures = report
    misses = []
    for key, expected in MEASURED[controller].items():
        value = figures[key]
        if not abs(value - expected) <= BAND[key] * expected:
            misses.append(f"{key} = {value:.5g}, measured {expected:.5g} (band ±{BAND[key]:.0%})")
    assert not misses, f"wbc push --controller {controller}: " + "; ".join(misses)


@pytest.mark.slow
def test_push_keeps_the_limits_and_takes_no_fallback(report):
    controller, figures = report
    assert figures["qp_failures"] == 0, f"{controller}: {figures['first_fallback']}"
    assert figures["joint_limit_violation_rad"] == 0.0
    if controller in ("impedance", "osc"):
        # The QP keeps the motors' limits and the torque-rate band on every step.
        assert figures["tau_over_limit_steps"] == 0
        assert figures["max_tau_rate_nm_s"] <= TORQUE_RATE * (1.0 + 1e-9), figures["max_tau_rate_nm_s"]
        assert max(t / lim for t, lim in zip(figures["max_abs_tau_nm"], figures["tau_limit_nm"], strict=True)) <= 1.0
    else:
        # The closed forms leave the limits to the motors: the start-up from the home asks
        # for more than they have (measured: 32 steps for jt, 27 for osc-closed-form).
        assert figures["tau_over_limit_steps"] > 0


STACKS = {"impedance": impedance_controller, "osc": osc_controller}
STEPS = 4500  # 4.5 s at 1 ms


def path_run(stack: str, path: str):
    """The push scenario of ``wbc push --controller stack`` with the controller forced onto ``path``."""
    robot = panda()
    reference = Circle()  # wbc push's default circle
    controller = STACKS[stack](robot, reference, 1500.0, compiled=False)
    if path == "solver":
        on_the_solver(controller)
    log = run(robot, controller, Scenario(reference=reference, push=Push(), duration=float(DURATION)))
    return log.metrics(), dict(controller.steps_by_path)


@pytest.mark.slow
@pytest.mark.parametrize("path", ["general", "solver"])
@pytest.mark.parametrize("stack", sorted(STACKS))
def test_every_path_gives_the_push_figures(stack, path):
    figures, steps = path_run(stack, path)
    assert steps["compiled"] == 0 and sum(steps.values()) == STEPS, steps
    if path == "solver":
        assert steps["solver"] == STEPS, f"every step must call the solver: {steps}"
    else:
        # Measured: the KKT shortcut on 4275 (impedance) and 4319 (osc) steps, the solver on
        # the others (the start-up from the home, where the torque limits and the band bind).
        assert steps["closed_form"] > 0 and steps["solver"] > 0, steps
    assert figures["qp_failures"] == 0
    misses = [
        f"{key} = {figures[key]:.5g}, measured {expected:.5g}"
        for key, expected in MEASURED[stack].items()
        if not abs(figures[key] - expected) <= BAND[key] * expected
    ]
    assert not misses, f"{stack} on the {path} path: " + "; ".join(misses)
