"""QPController.steps_by_path counts each step under the path that produced it.

The tests that claim to exercise a solver read these counts, so each count is
checked here on a step that must take its path: the compiled step (no limit
active, the shipped stack), the general path's closed-form KKT solve (the
same step with ``compiled=False``), a solver call (the shortcut off, or a
torque limit binding), and the fallback (contradictory limits).
"""

from __future__ import annotations

import numpy as np
from helpers import ContradictoryBounds, on_the_solver, qp_controller, solver_steps

from wbc.limits import default_limits
from wbc.qp_controller import STEP_PATHS
from wbc.stacks import osc_controller
from wbc.tasks import OSCTask, PostureTask
from wbc.trajectory import Fixed


def flange(robot, q):
    ee = robot.frame(robot.ee_frame)
    return robot.compute_state(q, np.zeros(robot.nv), (ee,)).frame(ee).position.copy()


def one_step(controller, robot, q=None):
    q = robot.home if q is None else q
    controller(q, np.zeros(robot.nv), 0.0)
    return {key: n for key, n in controller.steps_by_path.items() if n}


def test_a_step_counts_under_its_path(robot):
    on_target = Fixed(flange(robot, robot.home) + np.array([0.01, 0.0, 0.0]))
    assert one_step(osc_controller(robot, on_target), robot) == {"compiled": 1}
    assert one_step(osc_controller(robot, on_target, compiled=False), robot) == {"closed_form": 1}
    general = on_the_solver(osc_controller(robot, on_target, compiled=False))
    assert one_step(general, robot) == {"solver": 1}
    assert solver_steps(general) == 1
    # 0.4 m away at 8000 N/m saturates the torques: the compiled step and the shortcut decline.
    far = Fixed(flange(robot, robot.home) + np.array([0.4, 0.0, 0.0]))
    assert one_step(osc_controller(robot, far, 8000.0), robot) == {"solver": 1}
    contradictory = qp_controller(
        robot, [OSCTask(robot, reference=on_target), PostureTask(robot)],
        [*default_limits(robot), ContradictoryBounds()], fallback_chain=("brake",),
    )
    assert one_step(contradictory, robot) == {"fallback": 1}
    assert solver_steps(contradictory) == 1


def test_the_counts_add_up_and_reset(robot):
    controller = osc_controller(robot, Fixed(flange(robot, robot.home)))
    for k in range(5):
        controller(robot.home, np.zeros(robot.nv), 0.001 * k)
    assert tuple(controller.steps_by_path) == STEP_PATHS
    assert sum(controller.steps_by_path.values()) == 5
    controller.reset()
    assert controller.steps_by_path == dict.fromkeys(STEP_PATHS, 0)
