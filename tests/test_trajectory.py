"""Reference trajectories: velocity and acceleration are the derivatives of the position (finite differences)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.kernels.reference import evaluate
from wbc.trajectory import Circle, FigureEight, Fixed, Line, MinimumJerk, Shifted, compiled_form

H = 1e-6  # finite-difference step [s]

REFERENCES = {
    "circle": Circle(),
    "figure-eight": FigureEight((0.4, 0.1, 0.5), 0.12, 0.3),
    "line": Line((0.3, -0.1, 0.4), (0.5, 0.1, 0.6), period=3.0),
    "minimum-jerk": MinimumJerk((0.3, -0.1, 0.4), (0.5, 0.1, 0.6), duration=1.5, t0=0.5),
}


@pytest.mark.parametrize("name", REFERENCES)
@pytest.mark.parametrize("t", [0.1, 0.77, 1.3, 2.9])
def test_derivatives_match_finite_differences(name, t):
    ref = REFERENCES[name]
    x, xd, xdd = ref(t)
    xp, xdp, _ = ref(t + H)
    xm, xdm, _ = ref(t - H)
    np.testing.assert_allclose(xd, (xp - xm) / (2 * H), atol=1e-6, err_msg=f"{name} velocity")
    if name != "line":  # piecewise linear: no acceleration
        np.testing.assert_allclose(xdd, (xdp - xdm) / (2 * H), atol=1e-4, err_msg=f"{name} acceleration")


def test_minimum_jerk_is_at_rest_at_both_ends_and_reaches_its_end():
    ref = MinimumJerk((0.0, 0.0, 0.0), (0.2, 0.0, 0.0), duration=2.0, t0=1.0)
    for t in (0.0, 1.0, 3.0, 10.0):
        _, xd, xdd = ref(t)
        assert np.allclose(xd, 0.0) and np.allclose(xdd, 0.0)
    np.testing.assert_allclose(ref(3.0)[0], [0.2, 0.0, 0.0])
    np.testing.assert_allclose(ref(2.0)[0], [0.1, 0.0, 0.0])  # symmetric: half way at half time
    # peak speed 15/8 of the mean speed (Flash and Hogan)
    np.testing.assert_allclose(np.linalg.norm(ref(2.0)[1]), 15 / 8 * 0.2 / 2.0)


def test_line_and_eight_stay_on_their_paths():
    line = REFERENCES["line"]
    for t in np.linspace(0, 6, 37):
        x = line(t)[0]
        s = (x - line.start) @ (line.end - line.start) / np.sum((line.end - line.start) ** 2)
        assert -1e-12 <= s <= 1 + 1e-12
        np.testing.assert_allclose(x, line.start + s * (line.end - line.start), atol=1e-12)
    eight = REFERENCES["figure-eight"]
    np.testing.assert_allclose(eight(0.0)[0], eight.center)


@pytest.mark.parametrize(
    ("make", "name"),
    [(lambda: Line((0, 0, 0), (1, 1), 1.0), "end"), (lambda: Line((0, 0, 0), (1, 0, 0), 0.0), "period"),
     (lambda: MinimumJerk((0, 0, 0), (1, 0, 0), duration=-1.0), "duration"),
     (lambda: FigureEight(amplitude=float("nan")), "amplitude")],
)
def test_bad_parameters_are_refused_by_name(make, name):
    with pytest.raises(TaskDefinitionError, match=name):
        make()


@pytest.mark.parametrize(
    "reference",
    [
        Circle(),
        Circle(center=(0.3, -0.2, 0.6), radius=0.05, frequency_hz=1.3),
        Line((0.1, 0.2, 0.3), (0.4, -0.1, 0.5), 3.0),
        FigureEight(),
        MinimumJerk((0.1, 0.2, 0.3), (0.4, -0.1, 0.5), 2.0, 0.5),
        Fixed((0.3, 0.1, 0.2)),
        Shifted(Circle(), np.array([0.01, 0.02, 0.03])),
        Shifted(Shifted(Line((0.1, 0.2, 0.3), (0.4, -0.1, 0.5)), np.array([0.1, 0.0, 0.0])), np.array([0.0, 0.2, 0.0])),
    ],
    ids=lambda r: type(r).__name__,
)
def test_the_compiled_form_gives_the_python_reference(reference):
    """The compiled step evaluates a shipped trajectory itself: it must give what ``__call__`` gives."""
    form = compiled_form(reference)
    assert form is not None
    rng = np.random.default_rng(3)
    out = np.zeros(9)
    for t in np.concatenate([rng.uniform(-10.0, 100.0, 500), np.arange(0.0, 8.0, 0.01)]):
        assert evaluate(form, float(t), out)
        np.testing.assert_allclose(out, np.concatenate(reference(float(t))), rtol=0, atol=1e-15, err_msg=f"t = {t}")


def test_a_callable_has_no_compiled_form():
    """Any other callable is evaluated in Python at every step (its form is None)."""
    assert compiled_form(lambda t: (np.zeros(3), np.zeros(3), np.zeros(3))) is None
    assert compiled_form(Shifted(lambda t: (np.zeros(3), np.zeros(3), np.zeros(3)), np.ones(3))) is None
