"""The compiled step of the contact QP (wbc.compiled_contact) against the numpy path it replaces.

Twin controllers, one compiled and one ``compiled=False``, built alike
(their own tasks and contacts), are called on the same states:

* where the closed form decides (no inequality active) the torques agree to
  1e-9 (relative to the largest, or 1 N·m), on random states of the Go2 and the G1, with a foot lifted, and
  with the G1's hand reaching;
* where a solver runs, the QP the kernel assembled (every level's objective
  and rows, the inequalities, all on the same null-space basis) is the numpy
  path's to rounding, so the solver is handed the same problem;
* a stack with a task of the user's own runs the numpy path and says why;
* in a whole ``wbc balance`` run the compiled controller drives MuJoCo and
  its numpy twin, on the same states, gives the same torques.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_contact_qp import legged, near_stance, rel

import wbc
from wbc.apps import balance
from wbc.contacts import foot_contacts
from wbc.tasks.com_task import CoMTask
from wbc.tasks.contact_force_task import ContactForceTask
from wbc.tasks.frame_position_task import FramePositionTask
from wbc.tasks.joint_posture_task import JointPostureTask

#: Agreement of the torques where the closed form decides: relative to the largest torque, or 1 N·m
#: (:func:`test_contact_qp.rel`, the project's closed-form checks' measure).
TOL = 1e-9
#: Where a solver runs on the assembled QP (same problem to rounding, tolerance 1e-9 on its residuals).
SOLVER_TOL = 1e-4


def contact_qp(stack, contacts, *args, **options):
    """The one controller on a stack holding ``contacts``."""
    for contact in contacts:
        stack.add_contact(contact)
    return wbc.QPController(stack, *args, **options)


def twins(robot, reach=False):
    """The balance controller compiled, and its twin on the numpy path (separate tasks and contacts)."""
    compiled = balance.balance_controller(robot, reach=reach)
    reference = balance.balance_controller(robot, reach=reach, compiled=False)
    assert compiled.compiled is not None
    assert compiled.compiled_reason == ""
    assert reference.compiled is None
    assert reference.compiled_reason == "compiled=False"
    return compiled, reference


def hand_task(controller):
    return next((t for t in controller.stack.tasks if isinstance(t, FramePositionTask)), None)


def assembled_like_numpy(compiled, reference, t):
    """The QP the kernel left for the solver equals the numpy path's ``problem`` on the same state."""
    state = reference.last_state
    x_p, Z, levels, (C, lower, upper, lb, ub) = reference.formulation.problem(state, t)
    cc = compiled.compiled
    np.testing.assert_allclose(cc.xp, x_p, rtol=0, atol=1e-9 * max(1.0, np.abs(x_p).max()))
    np.testing.assert_allclose(cc.Z, Z, rtol=0, atol=1e-9)
    got_levels, got_C, got_lower, got_upper, got_lb, got_ub = cc.assembled()
    for (H, c, A, b), (Hc, cc_, Ac, bc) in zip(levels, got_levels, strict=True):
        for mine, theirs in ((Hc, H), (cc_, c), (Ac, A), (bc, b)):
            np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-9 * max(1.0, np.abs(theirs).max()))
    for mine, theirs in ((got_C, C), (got_lower, lower), (got_upper, upper), (got_lb, lb), (got_ub, ub)):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-9 * max(1.0, np.abs(theirs).max()))


def compare_on_states(compiled, reference, states, lift=()):
    """Both controllers on ``states``; return how many steps each check covered."""
    for name in lift:
        compiled.set_contact_active(name, False)
        reference.set_contact_active(name, False)
    closed = solved = 0
    hand, twin_hand = hand_task(compiled), hand_task(reference)
    start = None
    for k, (q, v) in enumerate(states):
        t = 0.001 * k
        if hand is not None and hand.target is not None:  # the hand's target moves 1 mm a step, up to 5 mm ahead
            start = hand.target.copy() if start is None else start
            hand.set_target(start + np.array([0.001, 0.0, 0.0]) * min(5, k))
            twin_hand.set_target(hand.target)
        tau = compiled(q, v, t)
        tau_ref = reference(q, v, t)
        assert compiled.status.rung.value == reference.status.rung.value
        if compiled.last_path == "compiled-kkt":
            assert reference.last_path == "kkt"
            assert rel(tau, tau_ref) < TOL
            np.testing.assert_allclose(compiled.last_x, reference.last_x, rtol=0, atol=1e-8)
            assert set(compiled.forces) == set(reference.forces)
            for name, f in reference.forces.items():
                np.testing.assert_allclose(compiled.forces[name], f, rtol=0, atol=1e-8)
            closed += 1
        elif compiled.last_path.startswith("compiled-"):
            assembled_like_numpy(compiled, reference, t)
            solved += 1
    return closed, solved


def gentle_states(robot, rng, n, scale=1.0):
    """States about the balance stance (where the balance run keeps the robot), off by ``scale`` times a little."""
    stance = balance.stance(robot)
    states = []
    for _ in range(n):
        q, v = near_stance(robot, rng, joints=0.005 * scale, speed=0.01 * scale, tilt=0.003 * scale,
                           shift=0.001 * scale)
        q[7:] = stance[7:] + (q[7:] - robot.standing[7:])
        states.append((q, v))
    return states


@pytest.mark.parametrize(("name", "reach"), [("go2", False), ("g1", False), ("g1", True)])
def test_the_compiled_step_gives_the_numpy_paths_torque_on_random_states(name, reach, rng):
    robot = legged(name)
    compiled, reference = twins(robot, reach)
    closed, solved = compare_on_states(compiled, reference, gentle_states(robot, rng, 25))
    assert closed + solved == 25 - 1  # the first step sets the targets and anchors in numpy
    assert closed >= 3, f"only {closed} of 25 steps took the closed form"
    # Rougher states make inequalities bind: the kernel hands the solver the numpy path's QP.
    rough = [near_stance(robot, rng, joints=0.05, speed=0.3, tilt=0.05, shift=0.01) for _ in range(10)]
    _, solved = compare_on_states(compiled, reference, rough)
    assert solved >= 1
    assert compiled.compiled.steps >= closed


def test_with_a_foot_lifted_the_compiled_step_lays_out_again_and_agrees(rng):
    robot = legged("go2")
    compiled, reference = twins(robot)
    states = gentle_states(robot, rng, 12)
    compare_on_states(compiled, reference, states[:4])
    closed, solved = compare_on_states(compiled, reference, states[4:], lift=("FL_foot",))
    assert compiled.sizes == reference.sizes == {"variables": robot.nv + 9, "equalities": 15,
                                                 "inequalities": 2 * robot.na + 15}
    assert set(compiled.forces) == {"FR_foot", "RL_foot", "RR_foot"}
    assert closed + solved == len(states[4:])  # on three feet the friction rows often bind: the solver's steps
    compiled.set_contact_active("FL_foot", True)
    reference.set_contact_active("FL_foot", True)
    compare_on_states(compiled, reference, states[:3])
    assert set(compiled.forces) == set(robot.feet)


def test_a_stack_the_kernel_does_not_know_runs_the_numpy_path_and_says_why():
    robot = legged("go2")

    class MyPosture(JointPostureTask):
        """A user's own task (here a posture with a changed residual)."""

        def compute_residual(self, state, t):
            return super().compute_residual(state, t)

    stack = wbc.Stack(robot, limits=[])
    stack.add(MyPosture(robot), priority=0)
    contacts = foot_contacts(robot)
    qp = contact_qp(stack, contacts)
    assert qp.compiled is None
    assert "MyPosture" in qp.compiled_reason
    qp(robot.standing, np.zeros(robot.nv), 0.0)
    assert qp.last_path in ("kkt", "equality-first", "levels")


def momentum_stack(robot, compiled):
    """The CoM and the angular momentum at level 0; a posture over the base too, and least forces, below."""
    stack = wbc.Stack(robot, limits=[])
    stack.add(CoMTask(robot, stiffness=2000.0), priority=0)
    stack.add(wbc.AngularMomentumTask(robot, kd=20.0, target=[0.0, 0.0, 0.1]), priority=0)
    stack.add(JointPostureTask(robot, kp=100.0, base=True), priority=1)
    stack.add(ContactForceTask(robot), priority=1, weight=1e-5)
    return contact_qp(stack, foot_contacts(robot), "daqp-native", compiled=compiled)


@pytest.mark.parametrize("name", ["go2", "g1"])
def test_the_momentum_task_and_a_posture_over_the_base_run_compiled_and_agree(name, rng):
    """Every shipped task has a compiled form: AngularMomentumTask and JointPostureTask(base=True) too."""
    robot = legged(name)
    compiled, reference = momentum_stack(robot, True), momentum_stack(robot, False)
    assert compiled.compiled is not None and compiled.compiled_reason == ""
    states = [near_stance(robot, rng, joints=0.01, speed=0.05, tilt=0.01, shift=0.002) for _ in range(30)]
    closed, solved = compare_on_states(compiled, reference, states)
    assert closed + solved == len(states) - 1  # the first step sets the CoM's target in numpy
    assert closed >= 5, f"only {closed} of {len(states)} steps took the closed form"
    # A posture target off the stance, the base turned and moved: the base's difference on SE(3) is large.
    for controller in (compiled, reference):
        posture = next(t for t in controller.stack.tasks if isinstance(t, JointPostureTask))
        target = robot.standing.copy()
        target[:3] += [0.05, -0.03, 0.02]
        target[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.2, -0.1, 0.4)).coeffs()
        posture.target = target
    closed, solved = compare_on_states(compiled, reference, states[:10])
    assert closed + solved == 10


def test_the_compiled_kernels_set_the_same_targets_and_anchors_through_the_first_numpy_step():
    robot = legged("go2")
    compiled, _ = twins(robot)
    q, v = robot.standing.copy(), np.zeros(robot.nv)
    compiled(q, v, 0.0)
    assert compiled.last_path == "kkt"  # the first step sets the targets and anchors in numpy
    compiled(q, v, 0.001)
    assert compiled.last_path == "compiled-kkt"
    com = next(t for t in compiled.stack.tasks if isinstance(t, CoMTask))
    assert np.all(np.isfinite(com.integral_force))
    assert compiled.last_state is not None
    np.testing.assert_allclose(compiled.last_state.com, com.target, atol=1e-3)


class _Twin:
    """A controller that drives with the compiled step and runs its numpy twin on every same state."""

    def __init__(self, compiled, reference):
        self.inner, self.twin = compiled, reference
        self.closed_diffs: list[float] = []
        self.solver_diffs: list[float] = []
        self.paths: list[tuple[str, str]] = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __call__(self, q, v, t):
        hand, twin_hand = hand_task(self.inner), hand_task(self.twin)
        if hand is not None and hand.target is not None:
            twin_hand.set_target(hand.target)
        tau = self.inner(q, v, t)
        tau_ref = self.twin(q, v, t)
        self.paths.append((self.inner.last_path, self.twin.last_path))
        if self.inner.last_path == "compiled-kkt":
            self.closed_diffs.append(rel(tau, tau_ref))
        else:
            self.solver_diffs.append(rel(tau, tau_ref))
        return tau


def balance_with_twin(monkeypatch, robot_name, task, duration, push=0.0):
    made = []

    def controller(robot, reach=False, solver=balance.SOLVER, momentum=False):
        compiled = balance_controller(robot, reach=reach, solver=solver, momentum=momentum)
        twin = _Twin(compiled, balance_controller(robot, reach=reach, solver=solver, momentum=momentum, compiled=False))
        made.append(twin)
        return twin

    balance_controller = balance.balance_controller
    monkeypatch.setattr(balance, "balance_controller", controller)
    figures, _ = balance.run(balance.Scenario(robot=robot_name, duration=duration, task=task, push_force=push,
                                              push_start=0.1, push_duration=0.1))
    return figures, made[0]


def test_in_a_short_balance_run_the_numpy_twin_gives_the_same_torques(monkeypatch):
    figures, twin = balance_with_twin(monkeypatch, "go2", None, 0.3)
    assert not figures["fell"]
    assert figures["qp_failures"] == 0
    assert len(twin.closed_diffs) >= 0.9 * len(twin.paths)
    assert max(twin.closed_diffs) < TOL


@pytest.mark.slow
@pytest.mark.parametrize(("robot_name", "task", "push", "duration"), [
    ("go2", None, 150.0, 1.0), ("g1", None, 0.0, 1.0), ("g1", "reach", 0.0, 1.0),
    ("g1", "momentum", 100.0, 0.5),  # the push (0.1-0.2 s) and its first recovery
])
def test_in_a_whole_balance_run_the_numpy_twin_gives_the_same_torques(monkeypatch, robot_name, task, push, duration):
    figures, twin = balance_with_twin(monkeypatch, robot_name, task, duration, push)
    assert not figures["fell"]
    assert figures["qp_failures"] == 0
    # 1 s: the Go2's push (0.1-0.2 s) and most of its recovery, where inequalities bind (45 % of the steps
    # take the closed form); the G1's reach most of the way (the same run's 2 s took 15 s with its twin).
    assert len(twin.closed_diffs) >= 0.3 * len(twin.paths)
    if push:
        assert twin.solver_diffs, "the push made the solver run"
    assert max(twin.closed_diffs) < TOL
    # Where a solver ran (the push), on the same assembled QP: the same answer to the solver's tolerance.
    assert all(d < SOLVER_TOL for d in twin.solver_diffs)


def test_an_edit_after_the_first_steps_reaches_the_kernel(rng):
    """Gains and targets edited between steps (the tasks' own attributes) change the compiled step as the numpy one."""
    robot = legged("g1")
    compiled, reference = twins(robot, reach=True)
    states = gentle_states(robot, rng, 8)
    compare_on_states(compiled, reference, states[:3])
    for controller in (compiled, reference):
        com = next(t for t in controller.stack.tasks if isinstance(t, CoMTask))
        com.set_target(com.target + np.array([0.002, 0.0, 0.0]))
        posture = next(t for t in controller.stack.tasks if isinstance(t, JointPostureTask))
        posture.kp = posture.kp * 1.5
        controller.contacts[0].kp = 10.0
    closed, solved = compare_on_states(compiled, reference, states[3:])
    assert closed + solved == len(states[3:])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda q, v: q.__setitem__(8, np.nan), "q"),
        (lambda q, v: v.__setitem__(2, np.inf), "v"),
        (lambda q, v: q.__setitem__(slice(3, 7), q[3:7] * 1.01), "unit norm"),
    ],
    ids=["nan-q", "inf-v", "quaternion"],
)
def test_a_bad_state_is_named_by_the_compiled_step_as_by_the_numpy_path(change, message):
    """The kernel checks the state in its pass (the call checks only types and shapes): the same errors come out."""
    from wbc.exceptions import TaskDefinitionError

    robot = legged("go2")
    compiled, reference = twins(robot)
    q, v = balance.stance(robot), np.zeros(robot.nv)
    for controller in (compiled, reference):
        controller(q, v, 0.0)
        controller(q, v, 0.001)
    assert compiled.last_path == "compiled-kkt"
    steps = compiled.compiled.steps
    for controller in (compiled, reference):
        bad_q, bad_v = q.copy(), v.copy()
        change(bad_q, bad_v)
        with pytest.raises(TaskDefinitionError, match=message):
            controller(bad_q, bad_v, 0.002)
    assert compiled.compiled.steps == steps, "no step was counted for the bad state"
    assert rel(compiled(q, v, 0.002), reference(q, v, 0.002)) < TOL, "and the next good state runs on"
    assert compiled.last_path == "compiled-kkt"


class _TwinWalker:
    """The walk's driver: the compiled walker drives MuJoCo, its numpy twin (another Walker, ``compiled=False``)
    steps on the same states and measurements; per step the paths, the torques' difference, and what the step had."""

    def __init__(self, walker, twin, measurements):
        self.walker, self.twin, self.measurements = walker, twin, measurements
        self.last = None
        self.steps: list[dict] = []

    def reset(self):
        self.walker.controller.reset()
        self.twin.controller.reset()

    def start(self, q, v):
        self.walker.controller.start(q, v)
        self.twin.controller.start(q, v)

    def __call__(self, q, v, t):
        m = self.measurements
        self.last = self.walker.step(q, v, t, m.normal, m.height, m.vertical)
        switched = self.walker.controller.compiled.layout_changed
        ramping = any(c.active and c.normal_force_bound is not None for c in self.walker.contacts)
        swinging = any(task.active for task in self.walker.swing_tasks)
        twin = self.twin.step(q, v, t, m.normal, m.height, m.vertical)
        self.steps.append({"path": self.walker.controller.last_path, "twin": self.twin.controller.last_path,
                           "diff": rel(self.last.result.tau, twin.result.tau), "switched": switched,
                           "ramping": ramping, "swinging": swinging})
        return self.last.result.tau


def test_in_a_short_trot_the_numpy_twin_gives_the_same_torques():
    """The walker's stack (swing tasks, ramping contacts, contacts switching) runs compiled, as the numpy path."""
    from wbc.apps import walk
    from wbc.apps.runner import Runner
    from wbc.walker import Walker

    robot = balance.load("go2")
    walker = Walker(robot, walk.GAITS["trot"](), start=walk.GAIT_START_S)
    assert walker.controller.compiled is not None and walker.controller.compiled_reason == ""
    twin = Walker(robot, walk.GAITS["trot"](), start=walk.GAIT_START_S, compiled=False)
    assert twin.controller.compiled is None
    measurements = walk.Measurements(robot, [c.offset for c in walker.contacts])
    driver = _TwinWalker(walker, twin, measurements)
    commands = walk.Commands(walker, walk.Scenario(speed=(0.5, 0.0)))
    twin.set_command(0.5, 0.0, 0.0)
    runner = Runner(robot, driver, [commands, measurements], sim=balance.LeggedSim(robot))
    runner.run(runner.steps_for(1.0))  # the stand, then the trot's first 0.5 s: lift-offs, swings, touchdowns
    steps = driver.steps
    assert all(s["path"].startswith("compiled-") for s in steps), {s["path"] for s in steps}
    closed = [s for s in steps if s["path"] == "compiled-kkt"]
    solved = [s for s in steps if s["path"] != "compiled-kkt"]
    assert all(s["twin"] == "kkt" for s in closed)
    assert max(s["diff"] for s in closed) < TOL
    assert not solved or max(s["diff"] for s in solved) < SOLVER_TOL
    # Non-vacuous: the run had ramping contacts, swinging feet and switches, each on the compiled path.
    for key, least in (("ramping", 50), ("swinging", 200), ("switched", 4)):
        assert sum(s[key] for s in steps) >= least, key
    assert sum(s["switched"] and s["path"] == "compiled-kkt" for s in steps) >= 1
    # A set of active contacts seen before takes its kept layout again (a trot switches among a few).
    assert len(walker.controller.compiled._layouts) < sum(s["switched"] for s in steps)
    assert walker.controller.qp_failures == twin.controller.qp_failures == 0


@pytest.mark.parametrize("name", ["go2", "g1"])
def test_the_contact_step_allocates_nothing(name, rng):
    """The contact kernel works in its store's regions: no allocation in a step, closed form or the solver's turn.

    numba counts one handle per array argument of a call from Python (``plan``, ``store``, ``q``, ``v``: 4); the
    step itself, which once made 30-odd arrays, makes none.
    """
    from numba.core.runtime import _nrt_python, rtsys

    from wbc.kernels import contact as kernel
    from wbc.kernels.contact_layout import CLOSED_FORM, SOLVE
    from wbc.solvers.hierarchy import REGULARIZATION

    robot = legged(name)
    controller = balance.balance_controller(robot)
    states = gentle_states(robot, rng, 6)
    controller.set_contact_active(robot.feet[0], False)  # on the other feet the friction rows often bind: SOLVE
    states += [near_stance(robot, rng, joints=0.02, speed=0.5, tilt=0.02, shift=0.002) for _ in range(40)]
    enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        seen = set()
        for k, (q, v) in enumerate(states):
            controller(q, v, 0.001 * k)  # lays out and writes what a step needs, runs Pinocchio
            compiled = controller.compiled
            if k == 0 or not compiled.prepare():  # (the first step is the numpy path's: it sets the targets)
                continue
            before = rtsys.get_allocation_stats()
            code = kernel.contact_step(compiled.plan, compiled.store, compiled.q_in, compiled.v_in, 0.001 * k,
                                       REGULARIZATION)
            after = rtsys.get_allocation_stats()
            assert after.alloc - before.alloc == 4, (code, after.alloc - before.alloc)
            assert after.free - before.free == 4
            seen.add(int(code))
    finally:
        if not enabled:
            _nrt_python.memsys_disable_stats()
    assert seen <= {CLOSED_FORM, SOLVE}, seen
    assert SOLVE in seen and (name == "g1" or CLOSED_FORM in seen), seen  # (the G1's stance binds a limit: no closed form)


def test_the_sole_orientation_task_runs_compiled_and_agrees(rng):
    """The walker's sole task (SoleOrientationTask) has a compiled form: held toward a target, then idle (zero
    rows), on the G1 standing on one sole, the compiled step gives the numpy path's torques."""
    from wbc.tasks.sole_orientation_task import SoleOrientationTask

    robot = legged("g1")
    lifted, standing = robot.feet

    def controller(compiled):
        stack = wbc.Stack(robot, limits=[])
        stack.add(CoMTask(robot, stiffness=2000.0), priority=0)
        stack.add(SoleOrientationTask(robot, lifted, kp=400.0), priority=0)
        stack.add(JointPostureTask(robot, kp=50.0), priority=1)
        stack.add(ContactForceTask(robot), priority=1, weight=1e-5)
        qp = contact_qp(stack, foot_contacts(robot), "daqp-native", compiled=compiled)
        qp.set_contact_active(lifted, False)
        return qp

    compiled, reference = controller(True), controller(False)
    assert compiled.compiled is not None and compiled.compiled_reason == ""
    states = gentle_states(robot, rng, 24)
    target = pin.rpy.rpyToMatrix(0.0, 0.05, 0.1)
    for qp in (compiled, reference):
        next(t for t in qp.stack.tasks if isinstance(t, SoleOrientationTask)).target = target
    closed, solved = compare_on_states(compiled, reference, states[:12])
    for qp in (compiled, reference):
        next(t for t in qp.stack.tasks if isinstance(t, SoleOrientationTask)).idle()
    more = compare_on_states(compiled, reference, states[12:])
    assert closed + solved + sum(more) >= 20, (closed, solved, more)  # (the first step is the numpy path's)
    assert stack_steps(compiled) > 0


def stack_steps(controller):
    """Steps the compiled step took (closed form or handed to the solver)."""
    return controller.compiled.steps + controller.compiled.declined
