"""Shared test helpers: random states, MuJoCo ground truth, tolerant comparisons.

Everything MuJoCo-side here is computed from MuJoCo alone (its own
``mj_forward``, ``mj_fullM``, ``mj_jacSite``), so comparing it with the
Pinocchio side of :class:`wbc.Robot` is a comparison of two independent
implementations of the same rigid-body model.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from wbc.limits import Limit
from wbc.objective import Inequality
from wbc.robot import Robot


def random_state(robot: Robot, rng: np.random.Generator, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Draw ``(q, v)`` uniformly within the joint ranges and ``speed`` times the velocity limits."""
    lim = robot.limits
    q = rng.uniform(lim.q_lower, lim.q_upper)
    v = speed * rng.uniform(-lim.v_max, lim.v_max)
    return q, v


def floating_random_state(robot, rng: np.random.Generator, spread: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A random state of a floating-base robot: the base within ``spread`` [m] of the origin in any
    orientation, the joints uniformly in range, velocities standard normal (Pinocchio's coordinates)."""
    import pinocchio as pin

    q = pin.neutral(robot.pin_model)
    q[:3] = rng.normal(0.0, spread, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(robot.q_lower, robot.q_upper)
    return q, rng.normal(0.0, 1.0, robot.nv)


def close_pipes(process) -> None:
    """Kill ``process`` if it still runs, wait for it, and close its pipes (on every path, a failed one too)."""
    if process.poll() is None:
        process.kill()
        process.wait()
    for pipe in (process.stdin, process.stdout, process.stderr):
        if pipe is not None:
            pipe.close()


@dataclass
class MujocoTruth:
    """Quantities computed by MuJoCo alone at one state, in Pinocchio's joint order."""

    M: np.ndarray  # (nv, nv) mass matrix, armature included
    bias: np.ndarray  # (nv,) qfrc_bias: Coriolis, centrifugal and gravity
    position: np.ndarray  # (3,) site origin in the world
    rotation: np.ndarray  # (3, 3) site to world
    jacobian: np.ndarray  # (6, nv) linear rows, then angular, world frame


def _index_maps(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (MuJoCo qpos addresses, MuJoCo dof addresses, Pinocchio v indices) per joint name."""
    m = robot.mj_model
    qpos = np.array([m.joint(name).qposadr[0] for name in robot.joint_names])
    dof = np.array([m.joint(name).dofadr[0] for name in robot.joint_names])
    model = robot.pin_model
    idx_v = np.array([model.joints[model.getJointId(name)].idx_v for name in robot.joint_names])
    return qpos, dof, idx_v


def mujoco_truth(robot: Robot, q: np.ndarray, v: np.ndarray, site: str | None = None) -> MujocoTruth:
    """Run MuJoCo's forward dynamics at ``(q, v)`` (Pinocchio order) and read back its quantities."""
    assert robot.nq == robot.nv, "helpers assume one revolute joint per velocity (the Panda)"
    m = robot.mj_model
    d = mujoco.MjData(m)
    qpos, dof, idx_v = _index_maps(robot)
    d.qpos[qpos] = q[idx_v]
    d.qvel[dof] = v[idx_v]
    mujoco.mj_forward(m, d)

    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    site_id = m.site(site or robot.ee_frame).id
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, site_id)

    nv = robot.nv
    M = np.zeros((nv, nv))
    M[np.ix_(idx_v, idx_v)] = full[np.ix_(dof, dof)]
    bias = np.zeros(nv)
    bias[idx_v] = d.qfrc_bias[dof]
    J = np.zeros((6, nv))
    J[:3, idx_v] = jacp[:, dof]
    J[3:, idx_v] = jacr[:, dof]
    return MujocoTruth(
        M=M,
        bias=bias,
        position=d.site_xpos[site_id].copy(),
        rotation=d.site_xmat[site_id].reshape(3, 3).copy(),
        jacobian=J,
    )


def assert_rel_close(actual: np.ndarray, desired: np.ndarray, rel: float, what: str) -> None:
    """Assert ``max|actual - desired| <= rel * max(1, max|desired|)``.

    The error is measured against the largest entry of ``desired`` (floored at
    1 in the quantity's SI unit), not entry by entry: entries that are zero by
    structure (a Jacobian column of a joint that does not move a point) have
    no meaningful relative error.
    """
    actual = np.asarray(actual, dtype=float)
    desired = np.asarray(desired, dtype=float)
    assert actual.shape == desired.shape, f"{what}: shape {actual.shape} != {desired.shape}"
    scale = max(1.0, float(np.max(np.abs(desired))))
    err = float(np.max(np.abs(actual - desired)))
    assert err <= rel * scale, (
        f"{what}: max abs error {err:.3e} exceeds {rel:.1e} x scale {scale:.3g}\n"
        f"actual:\n{actual}\ndesired:\n{desired}"
    )


class ContradictoryBounds(Limit):
    """A soft limit asking joint 3 to accelerate at >= +1 and <= -1 rad/s² at once (no QP can meet it)."""

    def compute_qp_inequalities(self, state, dt):
        n = state.v.shape[0]
        lb, ub = np.full(n, -1e3), np.full(n, 1e3)
        lb[2], ub[2] = 1.0, -1.0
        return Inequality(lb=lb, ub=ub)


class NoAdmissibleTorque(Limit):
    """A hard torque row no fallback may relax: tau_1 >= 1 and tau_1 <= -1 N·m at once."""

    soft = False

    def compute_qp_inequalities(self, state, dt):
        row = np.asarray(state.M)[:1]
        return Inequality(C=row, lower=np.array([1.0]) - state.h[:1], upper=np.array([-1.0]) - state.h[:1])


def call_cli(argv, capsys):
    """Run ``wbc`` with ``argv`` in-process; return ``(exit code, stdout, stderr)`` (argparse exits included)."""
    from wbc.apps.cli import main

    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


def qp_controller(robot: Robot, tasks, limits=None, solver: str = "proxsuite", **kwargs):
    """A :class:`wbc.QPController` over ``tasks``: each a task or ``(task, priority[, weight])``.

    A bare task sits at level 1 if it is a posture or joint-damping task and
    at level 0 otherwise (the usual shape: a Cartesian task above a joint
    task); ``limits`` ``None`` gives the default limits.
    """
    from wbc.qp_controller import QPController
    from wbc.stack import Stack
    from wbc.tasks import JointDampingTask, PostureTask

    stack = Stack(robot, limits)
    for item in tasks:
        task, priority, weight = (*item, 1.0)[:3] if isinstance(item, tuple) else (item, None, 1.0)
        if priority is None:
            priority = 1 if isinstance(task, (PostureTask, JointDampingTask)) else 0
        stack.add(task, priority=priority, weight=weight)
    return QPController(stack, solver, **kwargs)

def on_the_solver(controller):
    """Make ``controller`` (built with ``compiled=False``) call its QP solver on every step; return it.

    The general path answers a step whose limits are all inactive from the
    equality-constrained KKT system, without a solver (``qp.closed_form_first``);
    switched off, every step's QP goes to the solver, which the tests of a
    solver then check with :func:`solver_steps`.
    """
    assert controller.compiled_step is None, "build the controller with compiled=False"
    controller.qp.closed_form_first = False
    return controller


def solver_steps(controller) -> int:
    """Steps on which ``controller`` called a QP solver (successfully or not)."""
    paths = controller.steps_by_path
    return paths["solver"] + paths["fallback"]


def count_reached(test) -> int:
    """Run ``test``, a Hypothesis test taking ``reached`` first; return how many examples reached its check.

    A Hypothesis test whose filters (``assume``) reject a case fails only when
    no example is left; a test written as an inner ``@given`` function that
    appends to ``reached`` once past its filters lets the caller assert how
    many examples the check actually saw.
    """
    reached: list[int] = []
    test(reached)
    return len(reached)
