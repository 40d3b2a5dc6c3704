"""The Go2's bound in MuJoCo walks on its planned pitch (slow): no fall, no QP failure, torques in their limits.

Before the plan (a level trunk) the QP gave up the height on the rear feet alone and the bound fell at 0.69 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.apps.walk import Scenario, run
from wbc.locomotion import ContactState


@pytest.mark.slow
def test_the_bound_walks_on_its_planned_pitch():
    figures, log = run(Scenario(gait="bound", speed=(0.2, 0.0), duration=4.0))
    assert figures["fell"] is False
    assert figures["qp_failures"] == 0
    assert figures["support_lost_at_s"] is None
    assert figures["max_abs_tau_nm"] <= figures["tau_limit_nm"] + 1e-9
    assert figures["max_stance_slip_m"] < 0.01
    assert abs(figures["mean_speed_mps"][0] - 0.2) <= 0.02, figures
    t, base, tilt, states = log.array("t"), log.array("base"), log.array("tilt"), log.array("states")
    walking = t >= 1.0
    assert base[walking, 2].min() > 0.25  # the height held (the level trunk's fell to 0.09 m)
    assert 3.0 < tilt[walking].max() < 25.0  # the trunk pitches, on its plan (about 12 degrees), no more
    pairs = states[walking][:, [0, 2]] == ContactState.STANCE.value
    assert np.any(pairs[:, 0] & ~pairs[:, 1]) and np.any(~pairs[:, 0] & pairs[:, 1])  # each pair alone in turn
