"""Inverse kinematics with mink: start configurations on the reference path."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mink
import numpy as np

from wbc._validation import positive_integer, scalar, vector
from wbc.exceptions import NoSolutionFound

if TYPE_CHECKING:
    from wbc.robot import Robot


def solve_position_ik(
    robot: Robot,
    position: Any,
    q_init: Any = None,
    tolerance: float = 1e-5,
    max_iterations: int = 500,
    solver: str = "daqp",
) -> np.ndarray:
    """Return joint positions that put the end-effector site at ``position``.

    Runs mink's differential IK on the robot's MuJoCo model (which shares its
    kinematics with the Pinocchio model): a frame task on the end-effector
    site that keeps the orientation it has at ``q_init``, a low-cost posture
    task toward ``q_init`` for the redundancy, and mink's configuration limits,
    so the answer is within the joint ranges.

    Args:
        robot: The robot.
        position: Target position of ``robot.ee_frame`` in the world, shape ``(3,)`` [m].
        q_init: Start of the iterations and posture reference [rad]; default ``robot.home``.
        tolerance: Position error at which to stop [m].
        max_iterations: Iteration budget.
        solver: QP solver used by mink.

    Returns:
        Joint positions, shape ``(n_q,)`` [rad].

    Raises:
        TaskDefinitionError: ``position`` or ``q_init`` is malformed, ``tolerance``
            is not > 0 or ``max_iterations`` not a positive integer.
        NoSolutionFound: The target was not reached (e.g. out of reach).
    """
    target = vector("position", position, 3)
    tolerance = scalar("tolerance", tolerance, minimum=0.0, strict_minimum=True)
    max_iterations = positive_integer("max_iterations", max_iterations)
    q0 = vector("q_init", robot.home if q_init is None else q_init, robot.nq)
    model = robot.mj_model
    configuration = mink.Configuration(model, q0.copy())
    ee = mink.FrameTask(robot.ee_frame, "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3)
    start = configuration.get_transform_frame_to_world(robot.ee_frame, "site")
    ee.set_target(mink.SE3.from_rotation_and_translation(start.rotation(), target))
    posture = mink.PostureTask(model, cost=1e-3)
    posture.set_target(q0)
    limits = [mink.ConfigurationLimit(model)]
    dt = 0.05
    error = np.inf
    for _ in range(max_iterations):
        velocity = mink.solve_ik(configuration, [ee, posture], dt, solver, damping=1e-6, limits=limits)
        configuration.integrate_inplace(velocity, dt)
        error = float(np.linalg.norm(configuration.get_transform_frame_to_world(robot.ee_frame, "site").translation() - target))
        if error < tolerance:
            return np.array(configuration.q[: robot.nq])
    msg = f"IK did not reach {target.tolist()} (remaining error {error:.4g} m after {max_iterations} iterations)"
    raise NoSolutionFound(msg)
