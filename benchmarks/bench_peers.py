"""PlaCo's ``DynamicsSolver`` beside wbc's ``osc`` step and the J^T law, on the recorded states of a push run.

An optional extra: PlaCo (C++, pip package ``placo``) comes with ``pip install 'wbc[peers]'``.

1. **Record** one push run of the ``osc`` stack (:func:`wbc.stacks.osc_controller`, the compiled
   step, Kp 1500 N/m, the default 30 N push) in MuJoCo (:func:`wbc.apps.scenario.run`): every
   step's ``(q, v, t)`` and torque.
2. **Set PlaCo's problem to wbc's**: the same URDF text wbc gives Pinocchio
   (:func:`wbc.robots.panda.panda_urdf`: example-robot-data's Panda with the fingers fixed open)
   with the same rotor inertia (0.1 kg·m²), the floating base masked; a position task on the
   flange (``panda_link8``, where wbc's ``attachment_site`` frame sits) following the same circle;
   a joints task toward the home below it; the URDF's torque limits. What cannot be matched
   (PlaCo's gains are accelerations, its priorities weights) is printed with the check.
3. **Check** PlaCo's torque against wbc's on every recorded state before timing: the
   difference, per step, and the same with wbc's own task acceleration fed to PlaCo (which
   leaves the posture and the weighting as the only differences).
4. **Time** every controller on every recorded state, interleaved in one process (``--order``:
   by default shuffled afresh each step, seeded, so each controller follows each other as often; a
   call made right after a heavy one runs on cold caches, and a rotating order gives each
   controller nearly always the same predecessor), ``time.perf_counter_ns`` around one call: PlaCo (state written, its
   kinematics updated, the target set, ``solve``), wbc ``osc`` compiled and with
   ``compiled=False``, the J^T law (:class:`wbc.baselines.JTImpedance`, ``wbc bench``'s ``jt``).
   Prints medians, p99 and the ratios of the medians to the J^T law's, and writes
   ``benchmarks/results/peers.{md,json}``.

Usage::

    pip install -e '.[peers]'
    python benchmarks/bench_peers.py [--steps 8000] [--passes 3] [--posture-weight 1e-5] [--order shuffled]
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
MISSING = (
    "bench_peers.py needs PlaCo, the optional extra 'peers' of wbc: pip install 'wbc[peers]' "
    "(or pip install 'placo>=0.10'); it is not installed in this Python ({exe})."
)

KP = 1500.0  # N/m, the osc stack's default
WARMUP = 50  # first steps of each pass left out of the timings, as wbc bench does


class PlacoOSC:
    """PlaCo's ``DynamicsSolver`` on the Panda, set up as close to wbc's ``osc`` stack as its API allows.

    Args:
        robot: wbc's Panda (its URDF text, joint names, home and rotor inertia are taken).
        reference: The flange's reference (position, velocity, acceleration at ``t``).
        kp: The position task's gain [1/s²] (PlaCo's gains are accelerations).
        posture_kp, posture_kd: The joints task's gains [1/s², 1/s].
        posture_weight: The joints task's weight (the position task's is 1).
        torque_cost: PlaCo's torque regularisation weight (its default 1e-3).
    """

    def __init__(self, robot: Any, reference: Any, kp: float, posture_kp: float, posture_kd: float,
                 posture_weight: float, torque_cost: float) -> None:
        import placo

        from wbc.robots.panda import panda_description_dir, panda_urdf

        urdf = panda_description_dir() / "urdf" / "panda.urdf"
        self.model = placo.RobotWrapper(str(urdf), placo.Flags.ignore_collisions, panda_urdf())
        pm = robot.pin_model
        for name in robot.joint_names:
            self.model.set_rotor_inertia(name, float(pm.armature[pm.joints[pm.getJointId(name)].idx_v]))
        self.solver = placo.DynamicsSolver(self.model)
        self.solver.dt = float(robot.dt)
        self.solver.mask_fbase(True)
        self.solver.enable_torque_limits(True)
        self.solver.torque_cost = torque_cost
        self.task = self.solver.add_position_task("panda_link8", np.zeros(3))
        self.task.configure("flange", "soft", 1.0)
        self.task.kp = kp
        self.task.kd = -1.0  # PlaCo's critical damping, 2 sqrt(kp)
        self.posture = self.solver.add_joints_task()
        self.posture.set_joints({name: float(x) for name, x in zip(robot.joint_names, robot.home, strict=True)})
        self.posture.configure("posture", "soft", posture_weight)
        self.posture.kp = posture_kp
        self.posture.kd = posture_kd
        self.reference = reference
        self._q = self.model.state.q[7:]  # views on PlaCo's state (7 + 6 entries of the masked free flyer)
        self._v = self.model.state.qd[6:]
        self.failures = 0

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return PlaCo's torque for state ``(q, v)`` at time ``t`` [N·m]."""
        self._q[:] = q
        self._v[:] = v
        self.model.update_kinematics()
        x, xd, xdd = self.reference(t)
        task = self.task
        task.target_world = x
        task.dtarget_world = xd
        task.ddtarget_world = xdd
        result = self.solver.solve(False)
        if not result.success:
            self.failures += 1
        return result.tau[6:]


class MatchedPlaco(PlacoOSC):
    """The check's PlaCo: wbc's own OSC task acceleration fed as the target acceleration (kp = kd = 0).

    Not timed: computing wbc's acceleration costs Python. What is left between its torque and
    wbc's is the posture (PlaCo's joints task against wbc's posture in the M⁻¹ metric) and the
    weighting (PlaCo's weights against wbc's strict priority).
    """

    def __init__(self, robot: Any, reference: Any, *args: Any) -> None:
        super().__init__(robot, reference, *args)
        from wbc.tasks import OSCTask

        self.task.kp = 0.0
        self.task.kd = 0.0
        self.robot = robot
        self.osc = OSCTask(robot, KP, damping_ratio=1.0, reference=reference)
        self.fid = robot.frame(robot.ee_frame)
        self.data = robot.create_data()
        self.posture_gains = (self.posture.kp, self.posture.kd)
        self.closed_form = np.zeros(robot.nv)

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        state = self.robot.compute_state(q, v, (self.fid,), self.data, mass_matrix_inverse=True)
        a_star, _, _ = self.osc.desired_acceleration(state, t)
        # What this problem is when the position task is strict and no limit binds: the task's
        # acceleration, and in its null space the joint acceleration nearest the joints task's
        # (Euclidean metric), tau = M qdd + h.
        ee = state.frame(self.fid)
        J = self.osc.jacobian(ee)
        J_pinv = J.T @ np.linalg.inv(J @ J.T)
        kp, kd = self.posture_gains
        qdd_posture = kp * (self.robot.home - q) - kd * v
        qdd = J_pinv @ (a_star - self.osc.jacobian_dot_v(ee)) + qdd_posture - J_pinv @ (J @ qdd_posture)
        self.closed_form = state.M @ qdd + state.h
        self._q[:] = q
        self._v[:] = v
        self.model.update_kinematics()
        x, xd, _ = self.reference(t)
        self.task.target_world = x
        self.task.dtarget_world = xd
        self.task.ddtarget_world = a_star
        result = self.solver.solve(False)
        if not result.success:
            self.failures += 1
        return result.tau[6:]


def gains(robot: Any) -> dict[str, float]:
    """PlaCo's scalar gains nearest wbc's at the home (wbc's act through Λ⁻¹ and M⁻¹, which vary).

    The position task: wbc's task-space closed loop is Λ ë + D ė + K e = 0, its acceleration
    Λ⁻¹K e; PlaCo's is kp e, so kp = K · mean(eig Λ⁻¹(home)). The posture: wbc's joint
    acceleration M⁻¹(K_q e - D_q q̇); PlaCo's kp e - kd q̇ with kp = K_q · mean(diag M⁻¹(home)),
    kd = mean(D_q · diag M⁻¹(home)).
    """
    from wbc.stacks import POSTURE_STIFFNESS

    fid = robot.frame(robot.ee_frame)
    state = robot.compute_state(robot.home, np.zeros(robot.nv), (fid,), mass_matrix_inverse=True)
    J = state.frame(fid).jacobian[:3]
    lambda_inv = J @ state.M_inv @ J.T
    minv = np.diag(state.M_inv)
    return {
        "kp": float(KP * np.mean(np.linalg.eigvalsh(lambda_inv))),
        "posture_kp": float(POSTURE_STIFFNESS * np.mean(minv)),
        "posture_kd": float(np.mean(robot.joint_damping * minv)),
        "effective_mass_kg": [float(m) for m in 1.0 / np.linalg.eigvalsh(lambda_inv)],
    }


def same_model(robot: Any, peer: PlacoOSC, log: Any, every: int = 80) -> dict[str, float]:
    """Largest differences of PlaCo's M, h and flange position from wbc's Pinocchio model's on recorded states."""
    data, fid = robot.create_data(), robot.frame(robot.ee_frame)
    worst = {"M": 0.0, "h": 0.0, "flange_position_m": 0.0}
    for k in range(0, len(log.t), every):
        q, v = log.q[k], log.qd[k]
        state = robot.compute_state(q, v, (fid,), data)
        peer._q[:] = q
        peer._v[:] = v
        peer.model.update_kinematics()
        M = peer.model.mass_matrix()[6:, 6:]
        worst["M"] = max(worst["M"], float(np.max(np.abs(M - state.M))))
        worst["h"] = max(worst["h"], float(np.max(np.abs(peer.model.non_linear_effects()[6:] - state.h))))
        x = peer.model.get_T_world_frame("panda_link8")[:3, 3]
        dx = float(np.max(np.abs(x - state.frame(fid).position)))
        worst["flange_position_m"] = max(worst["flange_position_m"], dx)
    return worst


def record(robot: Any, steps: int) -> Any:
    """One push run of the ``osc`` stack (compiled): the states to replay."""
    from wbc import stacks
    from wbc.apps.scenario import Scenario, run

    controller = stacks.osc_controller(robot, robot.circle, KP)
    return run(robot, controller, Scenario(reference=robot.circle, duration=steps * robot.dt))


def replay(controllers: dict[str, Any], log: Any, q0: np.ndarray, v0: np.ndarray) -> dict[str, np.ndarray]:
    """Every controller on every recorded state, untimed: their torques, and the osc step's path per step."""
    for c in controllers.values():
        if hasattr(c, "reset"):
            c.reset()
            c.start(q0, v0)
    n = len(log.t)
    out = {name: np.zeros((n, len(q0))) for name in controllers}
    paths = []
    osc = controllers["wbc osc (compiled)"]
    for k in range(n):
        q, v, t = log.q[k], log.qd[k], float(log.t[k])
        before = dict(osc.steps_by_path)
        for name, c in controllers.items():
            out[name][k] = c(q, v, t)
        paths.append(next((p for p, c in osc.steps_by_path.items() if c != before.get(p, 0)), "?"))
    out["_path"] = np.array(paths)
    return out


#: How the calls of one step are ordered (``--order``).
ORDERS = ("shuffled", "rotating")
#: The seed of the shuffled order.
ORDER_SEED = 0


def call_orders(names: list[str], steps: int, order: str) -> list[list[str]]:
    """Each step's order of the controllers' calls.

    ``shuffled``: a permutation drawn afresh each step (seeded), so each
    controller follows each other equally often. ``rotating``: the list
    rotated by one each step, so a controller nearly always follows the same
    one; the cache a heavy predecessor leaves cold then counts against it alone.
    """
    if order == "rotating":
        return [[names[(k + i) % len(names)] for i in range(len(names))] for k in range(steps)]
    rng = np.random.default_rng(ORDER_SEED)
    return [[names[i] for i in rng.permutation(len(names))] for _ in range(steps)]


def time_all(
    controllers: dict[str, Any], log: Any, q0: np.ndarray, v0: np.ndarray, passes: int, order: str = "shuffled",
    phases_of: str | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Interleaved timing: each step, every controller once, in :func:`call_orders`' order; µs per call, warm-up left out.

    Returns the times per controller, and the ``phase_us`` of each timed call of
    the controller ``phases_of`` (read after the timed call, outside it; empty
    when ``None``).
    """
    names = list(controllers)
    n = len(log.t)
    times: dict[str, list[int]] = {name: [] for name in names}
    phases: dict[str, list[float]] = {}
    orders = call_orders(names, n, order)
    for _ in range(passes):
        for c in controllers.values():
            if hasattr(c, "reset"):
                c.reset()
                c.start(q0, v0)
        for k in range(n):
            q, v, t = log.q[k], log.qd[k], float(log.t[k])
            for name in orders[k]:
                c = controllers[name]
                start = time.perf_counter_ns()
                c(q, v, t)
                elapsed = time.perf_counter_ns() - start
                if k >= WARMUP:
                    times[name].append(elapsed)
                    if name == phases_of:
                        for key, us in c.phase_us.items():
                            phases.setdefault(key, []).append(us)
    return {name: np.array(v) * 1e-3 for name, v in times.items()}, {key: np.array(v) for key, v in phases.items()}


def _windows(t: np.ndarray, dt: float) -> list[list[float]]:
    """The time windows [start, end] of consecutive steps in ``t`` (gaps under 20 steps merged)."""
    out = [[float(t[0]), float(t[0])]]
    for x in t[1:]:
        if x - out[-1][1] > 20 * dt:
            out.append([float(x), float(x)])
        else:
            out[-1][1] = float(x)
    return [[round(a, 3), round(b, 3)] for a, b in out]


def difference(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """Per-step max |a - b| over the joints [N·m]: median, p99, max (over ``mask``'s steps)."""
    d = np.max(np.abs(a - b), axis=1)
    if mask is not None:
        d = d[mask]
    if d.size == 0:
        return {"steps": 0}
    return {"steps": int(d.size), "p50": float(np.median(d)), "p99": float(np.percentile(d, 99)), "max": float(d.max())}


#: The Go2 problem's recorded run: a lateral push on the base [N], from [s], for [s]; its length [steps].
GO2_PUSH_N = 150.0
GO2_PUSH_START_S = 1.0
GO2_PUSH_S = 0.1
GO2_STEPS = 2500


def go2_urdf_text(robot: Any, contacts: list[Any]) -> str:
    """The Go2's URDF (example-robot-data's, as :func:`wbc.go2` reads it) for PlaCo, with a frame at each contact point.

    wbc's point contacts sit at each foot's lowest point (``Contact.offset`` in the foot link, 1.5 cm
    below its origin); PlaCo's point contact is a position task on a frame, so each gets a massless
    link on a fixed joint there (a frame, no body in the dynamics). The meshes are dropped: PlaCo's
    dynamics take the inertials only (wbc resolves the mesh paths for MuJoCo).
    """
    import re

    from wbc.robots.legged import GO2_URDF
    from wbc.robots.meshes import example_robot_data_urdf

    text = example_robot_data_urdf(GO2_URDF).read_text(encoding="utf-8")
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.DOTALL)
    extra = "".join(
        f'<link name="{c.name}_contact"/><joint name="{c.name}_contact_joint" type="fixed">'
        f'<parent link="{c.frame}"/><child link="{c.name}_contact"/>'
        f'<origin xyz="{float(c.offset[0])!r} {float(c.offset[1])!r} {float(c.offset[2])!r}" rpy="0 0 0"/></joint>'
        for c in contacts
    )
    return text.replace("</robot>", extra + "</robot>")


class PlacoGo2:
    """PlaCo's ``DynamicsSolver`` on the Go2 standing, set up from wbc's balance controller's own tasks and contacts.

    Every gain is read from wbc's objects (:func:`wbc.apps.balance.balance_controller`): the CoM's
    K [N/m] and D [N·s/m] become PlaCo's kp = K/m, kd = D/m (the same acceleration), its integral
    term (K_i, clamped) is integrated here the same way and fed as the CoM task's target
    acceleration; the base orientation's and the posture's gains are accelerations already. wbc's
    level 0 (CoM, base orientation) is strict above level 1 (posture, least-norm forces); PlaCo
    has hard tasks (equalities: infeasible when the push makes level 0 so under the friction
    cone) or weights, so level 0 is soft with ``level0_weight`` (or ``hard``), the posture's weight
    1, the forces' ``weight_forces`` wbc's ContactForceTask weight. Each contact: a hard position
    task on its frame toward where it is at the first state with wbc's stabilisation kp/kd, a
    unilateral point contact (world z) with PlaCo's pyramid |f_x|, |f_y| <= mu' f_z set to wbc's
    inscribed pyramid, mu' = mu/sqrt(2). PlaCo's contact has f_z >= 0, not wbc's minimum normal
    force; with ``min_normal`` it is emulated by a fixed force f_min pre-applied at each foot
    (``extra_force = -sum J^T f_min``, so PlaCo's f' = f - f_min >= 0), which makes PlaCo's friction
    rows act on f_z - f_min (tighter by mu' f_min). Torque limits: the URDF's, as wbc's.
    Not matched: wbc's joint-position rows (0.05 s horizon; none binds on this run, the margins
    are printed) and wbc's tiny null-space regularisation.
    """

    def __init__(self, robot: Any, controller: Any, q0: np.ndarray, level0_weight: float, hard: bool,
                 torque_cost: float, min_normal: bool) -> None:
        import pinocchio as pin
        import placo

        from wbc.robots.legged import GO2_URDF
        from wbc.robots.meshes import example_robot_data_urdf
        from wbc.tasks.base_orientation_task import BaseOrientationTask
        from wbc.tasks.com_task import CoMTask
        from wbc.tasks.contact_force_task import ContactForceTask
        from wbc.tasks.joint_posture_task import JointPostureTask

        self.robot = robot
        contacts = list(controller.contacts)
        self.model = placo.RobotWrapper(str(example_robot_data_urdf(GO2_URDF)), placo.Flags.ignore_collisions,
                                        go2_urdf_text(robot, contacts))
        names = [self.model.model.names[j] for j in range(2, self.model.model.njoints)]
        if names != list(robot.joint_names):
            msg = f"PlaCo's joints {names} differ from wbc's {list(robot.joint_names)}"
            raise RuntimeError(msg)
        pm = robot.pin_model
        for name in robot.joint_names:  # zero on the Go2; set in case the model gains any
            self.model.set_rotor_inertia(name, float(pm.armature[pm.joints[pm.getJointId(name)].idx_v]))
        tasks = list(controller.stack.tasks)
        com = next(t for t in tasks if isinstance(t, CoMTask))
        base = next(t for t in tasks if isinstance(t, BaseOrientationTask))
        posture = next(t for t in tasks if isinstance(t, JointPostureTask))
        forces = next(t for t in tasks if isinstance(t, ContactForceTask))
        s = self.solver = placo.DynamicsSolver(self.model)
        s.dt = float(robot.dt)
        s.enable_torque_limits(True)
        s.torque_cost = torque_cost
        priority = "hard" if hard else "soft"
        data = pm.createData()
        self.com_target = pin.centerOfMass(pm, data, q0).copy()  # wbc's target: the CoM at the first step
        pin.framesForwardKinematics(pm, data, q0)
        self.mass = float(com.mass)
        stiffness, damping = np.asarray(com.stiffness), np.asarray(com.damping)
        if np.ptp(stiffness) > 0 or np.ptp(damping) > 0:
            msg = "PlaCo's CoM task has one kp and one kd: wbc's CoM gains differ per axis"
            raise RuntimeError(msg)
        self.com = s.add_com_task(self.com_target)
        self.com.configure("com", priority, level0_weight)
        self.com.kp = float(stiffness[0]) / self.mass
        self.com.kd = float(damping[0]) / self.mass
        self.integral_gain, self.integral_limit = float(com.integral), float(com.integral_limit)
        self.base = s.add_orientation_task(robot.base_frame, robot.base_rotation(q0))
        self.base.configure("base", priority, level0_weight)
        self.base.kp, self.base.kd = float(base.stiffness), float(base.damping)
        kp, kd = np.asarray(posture.stiffness), np.asarray(posture.damping)
        if np.ptp(kp) > 0 or np.ptp(kd) > 0:
            msg = "PlaCo's joints task has one kp and one kd: wbc's posture gains differ per joint"
            raise RuntimeError(msg)
        self.posture = s.add_joints_task()
        self.posture.set_joints({n: float(x) for n, x in zip(robot.joint_names, posture.target[7:], strict=True)})
        self.posture.configure("posture", "soft", float(posture.weight))
        self.posture.kp, self.posture.kd = float(kp[0]), float(kd[0])
        self.contacts, self.frames = [], []
        self._q, self._v = self.model.state.q, self.model.state.qd  # the same coordinates as Pinocchio's
        self._q[:] = q0
        self.model.update_kinematics()
        for c in contacts:
            frame = f"{c.name}_contact"
            task = s.add_position_task(frame, self.model.get_T_world_frame(frame)[:3, 3].copy())
            task.configure(frame, "hard", 1.0)
            task.kp, task.kd = float(c.kp), float(c.kd)
            contact = s.add_unilateral_point_contact(task)
            contact.mu = float(c.friction)  # wbc's pyramid coefficient along each tangent, mu / sqrt(2)
            contact.weight_forces = float(forces.weight)
            self.contacts.append(contact)
            self.frames.append(frame)
        self.min_normal = [float(c.min_normal_force) for c in contacts] if min_normal else None
        self.setup = {
            "level0": priority, "level0_weight": level0_weight, "com_kp": self.com.kp, "com_kd": self.com.kd,
            "com_integral_per_mass": self.integral_gain / self.mass, "base_kp": self.base.kp,
            "base_kd": self.base.kd, "posture_kp": self.posture.kp, "posture_kd": self.posture.kd,
            "posture_weight": float(posture.weight), "weight_forces": float(forces.weight),
            "contact_kp": [float(c.kp) for c in contacts], "contact_kd": [float(c.kd) for c in contacts],
            "placo_mu": [float(c.friction) for c in contacts], "wbc_mu": [float(c.mu) for c in contacts],
            "min_normal_force_n": self.min_normal if min_normal else 0.0,
            "wbc_min_normal_force_n": [float(c.min_normal_force) for c in contacts],
            "torque_cost": torque_cost, "torque_limits": True, "joint_limits": False,
            "contact_offsets_m": [[float(x) for x in c.offset] for c in contacts],
        }
        self.failures = 0
        self.last_forces = np.full((len(contacts), 3), np.nan)
        self.reset()

    def reset(self) -> None:
        """A new run: the CoM's integral back to zero (as wbc's CoMTask at a time going back)."""
        self._integral = np.zeros(3)
        self._last_t: float | None = None
        self.failures = 0

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Nothing to do: the targets and anchors are the first recorded state's, set once."""

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """PlaCo's torque for Pinocchio's state ``(q, v)`` at time ``t`` [N·m] (NaN where it fails)."""
        self._q[:] = q
        self._v[:] = v
        model = self.model
        model.update_kinematics()
        if self.integral_gain > 0.0:
            if self._last_t is not None and t > self._last_t:
                step = self.integral_gain * (self.com_target - model.com_world()) * (t - self._last_t)
                self._integral = np.clip(self._integral + step, -self.integral_limit, self.integral_limit)
            self._last_t = t
            self.com.ddtarget_world = self._integral / self.mass
        if self.min_normal is not None:
            extra = np.zeros(self.robot.nv)
            for frame, fmin in zip(self.frames, self.min_normal, strict=True):
                extra -= fmin * model.frame_jacobian(frame, "local_world_aligned")[2]
            self.solver.extra_force = extra
        result = self.solver.solve(False)
        if not result.success:
            self.failures += 1
            return np.full(self.robot.na, np.nan)
        return result.tau[6:]

    def forces(self) -> np.ndarray:
        """The last solve's contact forces, world axes, ``(4, 3)`` [N] (the pre-applied minimum added back)."""
        f = np.array([np.asarray(c.wrench).ravel()[:3] for c in self.contacts])
        if self.min_normal is not None:
            f[:, 2] += self.min_normal
        return f


def record_go2(robot: Any, steps: int, push_n: float) -> Any:
    """One run of ``go2-stand`` (wbc bench's row: the balance controller in MuJoCo), pushed on the base along y.

    Returns the per-step ``q, qd, t, tau`` (as :func:`record`'s log) and the push window.
    """
    from types import SimpleNamespace

    from wbc.apps import balance
    from wbc.apps.runner import Hook, Runner

    class Recorder(Hook):
        def __init__(self) -> None:
            self.q: list[np.ndarray] = []
            self.qd: list[np.ndarray] = []
            self.t: list[float] = []
            self.tau: list[np.ndarray] = []

        def after(self, runner: Any, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                  compute_us: float) -> None:
            self.q.append(q.copy())
            self.qd.append(v.copy())
            self.t.append(t)
            self.tau.append(tau.copy())

    controller = balance.balance_controller(robot)
    recorder = Recorder()
    push = balance.Push(np.array([0.0, push_n, 0.0]), robot.base_frame, GO2_PUSH_START_S, GO2_PUSH_S)
    runner = Runner(robot, controller, [push, recorder], sim=balance.LeggedSim(robot))  # type: ignore[arg-type]
    runner.run(steps)
    return SimpleNamespace(q=np.array(recorder.q), qd=np.array(recorder.qd), t=np.array(recorder.t),
                           tau=np.array(recorder.tau), qp_failures=int(controller.qp_failures))


def replay_go2(controllers: dict[str, Any], log: Any, wbc_name: str,
               placo_names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Every controller on every recorded state, untimed: torques, wbc's path and normal forces, PlaCo's forces."""
    q0, v0 = log.q[0], log.qd[0]
    for c in controllers.values():
        if hasattr(c, "reset"):
            c.reset()
            c.start(q0, v0)
    n = len(log.t)
    out: dict[str, Any] = {name: np.zeros((n, len(q0) - 7)) for name in controllers}
    wbc = controllers[wbc_name]
    paths, wbc_f = [], np.zeros((n, len(wbc.contacts), 3))
    placo_f = {name: np.zeros((n, len(wbc.contacts), 3)) for name in placo_names}
    for k in range(n):
        q, v, t = log.q[k], log.qd[k], float(log.t[k])
        for name, c in controllers.items():
            out[name][k] = c(q, v, t)
            if name in placo_f:
                placo_f[name][k] = c.forces()
        paths.append(wbc.last_path)
        wbc_f[k] = [wbc.forces[c.name][:3] for c in wbc.contacts]
    out["_path"] = np.array(paths)
    out["_wbc_forces"] = wbc_f
    out["_placo_forces"] = placo_f
    return out


def main_go2(args: Any, argv: list[str] | None) -> int:
    """``--problem go2-stand``: PlaCo beside wbc's contact QP and the closed form on a pushed Go2's recorded states."""
    import importlib.metadata

    from wbc import ContactInverseDynamics
    from wbc.apps import balance
    from wbc.apps.bench import library_versions, machine_info
    from wbc.solve import REGULARIZATION

    robot = balance.load("go2")
    steps = GO2_STEPS if args.steps is None else args.steps
    print(f"recording go2-stand, {steps} steps, a {args.push_force:g} N lateral push at {GO2_PUSH_START_S:g} s "
          f"for {GO2_PUSH_S:g} s ...", file=sys.stderr)
    log = record_go2(robot, steps, args.push_force)
    wbc_name, closed_name = "wbc ContactQPController", "wbc ContactInverseDynamics (closed form)"
    placo_name, placo_min = "PlaCo DynamicsSolver", "PlaCo, minimum normal force emulated"
    wbc_ctrl = balance.balance_controller(robot)
    q0 = log.q[0]
    level0 = (args.level0_weight, args.level0_hard, args.torque_cost)
    controllers = {
        placo_name: PlacoGo2(robot, wbc_ctrl, q0, *level0, min_normal=False),
        wbc_name: wbc_ctrl,
        closed_name: ContactInverseDynamics(robot, target=balance.stance(robot)),
        placo_min: PlacoGo2(robot, wbc_ctrl, q0, *level0, min_normal=True),
    }
    # Checked, not timed: PlaCo with level 0 as hard tasks, the nearest to the strict priority where it is feasible.
    placo_hard = "PlaCo, level 0 hard"
    checked = {**controllers, placo_hard: PlacoGo2(robot, wbc_ctrl, q0, 1.0, True, args.torque_cost, False)}
    torques = replay_go2(checked, log, wbc_name, (placo_name, placo_min))
    paths = torques.pop("_path")
    wbc_f = torques.pop("_wbc_forces")
    placo_f = torques.pop("_placo_forces")
    wbc_tau = torques[wbc_name]
    free = np.isin(paths, ("kkt", "compiled-kkt"))  # the closed form decided: no inequality binds
    push = (log.t >= GO2_PUSH_START_S) & (log.t < GO2_PUSH_START_S + GO2_PUSH_S)
    failures = {name: checked[name].failures for name in (placo_name, placo_min, placo_hard)}
    solved = np.all(np.isfinite(torques[placo_hard]), axis=1)
    check = {
        "wbc replay vs the recorded run": difference(wbc_tau, log.tau),
        "PlaCo vs wbc, all steps": difference(torques[placo_name], wbc_tau),
        "PlaCo vs wbc, steps no inequality binds (wbc's closed form, kkt)": difference(
            torques[placo_name], wbc_tau, free),
        "PlaCo vs wbc, steps an inequality binds (wbc's solver path)": difference(torques[placo_name], wbc_tau, ~free),
        "PlaCo vs wbc, the push's steps": difference(torques[placo_name], wbc_tau, push),
        "PlaCo min normal force emulated vs wbc, all steps": difference(torques[placo_min], wbc_tau),
        "PlaCo min normal force emulated vs wbc, steps an inequality binds": difference(
            torques[placo_min], wbc_tau, ~free),
        "PlaCo level 0 hard vs wbc, steps no inequality binds": difference(torques[placo_hard], wbc_tau, free & solved),
        "PlaCo level 0 hard vs wbc, steps an inequality binds and PlaCo solves": difference(
            torques[placo_hard], wbc_tau, ~free & solved),
        "closed form vs wbc, steps no inequality binds": difference(torques[closed_name], wbc_tau, free),
    }
    force_check = {
        name: {"all steps": difference(f.reshape(len(f), -1), wbc_f.reshape(len(f), -1)),
               "steps no inequality binds": difference(f.reshape(len(f), -1), wbc_f.reshape(len(f), -1), free)}
        for name, f in placo_f.items()
    }
    qa = log.q[:, 7:]
    margin = float(np.min(np.minimum(qa - robot.q_lower, robot.q_upper - qa)))
    path_share = {str(p): float(np.mean(paths == p)) for p in np.unique(paths)}
    bound_t = log.t[~free]
    windows = [] if bound_t.size == 0 else _windows(bound_t, float(robot.dt))
    setup = controllers[placo_name].setup
    unmatched = [
        "wbc's level 0 (CoM, base orientation) is strict over level 1 (posture, forces): PlaCo's level 0 is "
        + ("hard (equalities: infeasible when a push makes it so)" if args.level0_hard
           else f"soft with weight {args.level0_weight:g} against the posture's 1"),
        (f"wbc's minimum normal force {setup['wbc_min_normal_force_n'][0]:g} N: PlaCo's unilateral contact has f_z >= 0 "
        "(the second PlaCo emulates it with a pre-applied force, its friction rows then on f_z - f_min)"),
        (f"wbc's joint-position rows ({wbc_ctrl.joint_limit_horizon:g} s horizon): PlaCo's joint limits are another law, left off "
        f"(the closest joint stays {margin:.3f} rad from its limit on this run)"),
        f"wbc's null-space regularisation ({REGULARIZATION:g} of each level's scale) and PlaCo's QP regularisation",
    ]
    for line in unmatched:
        print("not matched:", line, file=sys.stderr)
    if args.check_only:
        print(json.dumps({"paths": path_share, "windows": windows, "placo_failures": failures, "check": check,
                          "forces": force_check, "setup": setup}, indent=1))
        return 0
    timed = {name: controllers[name] for name in (placo_name, wbc_name, closed_name, placo_min)}
    print(f"timing {len(timed)} controllers on {len(log.t)} states, {args.passes} passes, interleaved ...",
          file=sys.stderr)
    times, phases = time_all(timed, log, log.q[0], log.qd[0], args.passes, args.order, phases_of=wbc_name)
    closed = float(np.median(times[closed_name]))
    placo = float(np.median(times[placo_name]))
    # The timed steps in time_all's order (each pass, the steps after the warm-up): which were wbc's closed form.
    free_timed = np.tile(free[WARMUP:], args.passes)
    rows = [
        {"controller": name, "p50_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99)),
         "ratio_to_closed_form": float(np.median(t)) / closed, "ratio_to_placo": float(np.median(t)) / placo,
         "p50_us_steps_no_inequality_binds": float(np.median(t[free_timed])),
         "p50_us_steps_an_inequality_binds": float(np.median(t[~free_timed])) if (~free_timed).any() else None,
         "calls": int(t.size)}
        for name, t in times.items()
    ]
    wbc_phases = {key: float(np.median(v)) for key, v in phases.items()}
    command = "python benchmarks/bench_peers.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    result = {
        "command": command.strip(),
        "problem": "go2-stand",
        "machine": machine_info(),
        "versions": {**library_versions(), "placo": importlib.metadata.version("placo")},
        "steps": len(log.t), "passes": args.passes, "warmup": WARMUP, "order": args.order,
        "push": {"force_n": args.push_force, "direction": [0.0, 1.0, 0.0], "start_s": GO2_PUSH_START_S,
                 "duration_s": GO2_PUSH_S, "body": robot.base_frame},
        "recorded_run_qp_failures": log.qp_failures,
        "placo_setup": setup,
        "not_matched": unmatched,
        "wbc_paths": path_share,
        "wbc_inequality_windows_s": windows,
        "placo_failures_in_check": failures,
        "check_tau_diff_nm": check,
        "check_force_diff_n": force_check,
        "rows": rows,
        "wbc_p50_over_placo_p50": float(np.median(times[wbc_name])) / placo,
        "wbc_p50_at_most_placo_p50": bool(float(np.median(times[wbc_name])) <= placo),
        "wbc_phase_p50_us": wbc_phases,
    }
    return _publish(args.out, "peers_go2", result, to_markdown_go2(result))


def to_markdown_go2(r: dict[str, Any]) -> str:
    """The Go2 result as the tables printed and written to peers_go2.md."""
    s, m, v, p = r["placo_setup"], r["machine"], r["versions"], r["push"]
    lines = [
        (f"`{r['command']}` — {r['steps']} recorded states of `go2-stand` (wbc's balance controller in MuJoCo, "
         f"a {p['force_n']:g} N lateral push on the base at {p['start_s']:g} s for {p['duration_s']:g} s), "
         f"{r['passes']} interleaved passes ({r.get('order', 'rotating')} order), first {r['warmup']} steps of each left out; "
         f"{m['cpu']}, {m['cores']} cores, load {m.get('load_average_1min')}; wbc {v.get('wbc_commit')}, "
         f"placo {v['placo']}, pinocchio {v.get('pinocchio')}."),
        "",
        ("| controller | p50 [µs] | p99 [µs] | p50 / closed form | p50 / PlaCo | p50, steps no inequality binds [µs] "
        "| p50, steps one binds [µs] |"),
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in r["rows"]:
        bound = row["p50_us_steps_an_inequality_binds"]
        lines.append(f"| {row['controller']} | {row['p50_us']:.1f} | {row['p99_us']:.1f} | "
                     f"{row['ratio_to_closed_form']:.2f} | {row['ratio_to_placo']:.2f} | "
                     f"{row['p50_us_steps_no_inequality_binds']:.1f} | "
                     + ("" if bound is None else f"{bound:.1f}") + " |")
    lines += [
        "",
        (f"wbc's p50 over PlaCo's: {r['wbc_p50_over_placo_p50']:.2f} (the issue asks at most 1: "
         + ("met" if r["wbc_p50_at_most_placo_p50"] else "not met") + "). The contact QP's own phases, p50: "
         + ", ".join(f"{k} {v:.1f} µs" for k, v in r["wbc_phase_p50_us"].items()) + "."),
    ]
    lines += [
        "",
        (f"PlaCo's set-up (from wbc's balance controller): CoM task kp {s['com_kp']:.1f} 1/s², kd {s['com_kd']:.1f} "
         f"1/s (wbc's K/m, D/m), integral {s['com_integral_per_mass']:.1f} 1/s³ fed as its target acceleration; "
         f"base orientation kp {s['base_kp']:g}, kd {s['base_kd']:g}; both {s['level0']}"
         + (f" (weight {s['level0_weight']:g})" if s["level0"] == "soft" else "")
         + f"; joints task kp {s['posture_kp']:g}, kd {s['posture_kd']:g}, weight {s['posture_weight']:g}; "
         f"four unilateral point contacts at the feet's lowest points, hard position tasks kp {s['contact_kp'][0]:g}, "
         f"kd {s['contact_kd'][0]:g}, PlaCo mu {s['placo_mu'][0]:.4f} (wbc's mu {s['wbc_mu'][0]:g} / √2), "
         f"weight_forces {s['weight_forces']:g}; torque limits (URDF), torque cost {s['torque_cost']:g}. "
         f"PlaCo failures on the check pass: {r['placo_failures_in_check']}."),
        "",
        "Not matched: " + "; ".join(r["not_matched"]) + ".",
        "",
        "wbc's steps by path: " + ", ".join(f"{k} {100 * x:.1f} %" for k, x in r["wbc_paths"].items())
        + "; an inequality binds in " + (", ".join(f"{a:.3f}-{b:.3f} s" for a, b in r["wbc_inequality_windows_s"])
                                         or "no window") + ".",
        "",
        "| torque check, per-step max over joints of abs difference [N·m] | steps | p50 | p99 | max |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for name, d in r["check_tau_diff_nm"].items():
        if d.get("steps", 0) == 0:
            lines.append(f"| {name} | 0 | | | |")
        else:
            lines.append(f"| {name} | {d['steps']} | {d['p50']:.2e} | {d['p99']:.2e} | {d['max']:.2e} |")
    lines += ["", "| contact forces against wbc's, per-step max over feet and axes [N] | steps | p50 | p99 | max |",
              "| --- | ---: | ---: | ---: | ---: |"]
    for name, parts in r["check_force_diff_n"].items():
        for part, d in parts.items():
            if d.get("steps", 0):
                lines.append(f"| {name}, {part} | {d['steps']} | {d['p50']:.2e} | {d['p99']:.2e} | {d['max']:.2e} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", choices=("panda-osc", "go2-stand"), default="panda-osc",
                        help="panda-osc: the Panda's osc step (peers.{md,json}); go2-stand: the Go2 standing on the "
                        "contact QP (peers_go2.{md,json}) (default: panda-osc)")
    parser.add_argument("--steps", type=int, default=None,
                        help=f"steps of the recorded push run (default: 8000, 8 s; go2-stand {GO2_STEPS})")
    parser.add_argument("--passes", type=int, default=3, help="timed passes over the recorded states (default: 3)")
    parser.add_argument("--order", choices=ORDERS, default="shuffled",
                        help="each step's order of the calls: shuffled afresh (default) or rotating by one")
    parser.add_argument("--posture-weight", type=float, default=1e-5,
                        help="PlaCo's joints-task weight, the position task's being 1 (default: 1e-5: near "
                        "the strict priority's closed form; 1e-7 is worse numerically)")
    parser.add_argument("--torque-cost", type=float, default=0.0,
                        help="PlaCo's torque regularisation (its default is 1e-3; wbc has none) (default: 0)")
    parser.add_argument("--push-force", type=float, default=GO2_PUSH_N,
                        help=f"go2-stand: the lateral push on the base [N] (default: {GO2_PUSH_N:g})")
    parser.add_argument("--level0-weight", type=float, default=1e7,
                        help="go2-stand: PlaCo's weight of wbc's level 0 (CoM, base orientation), the posture's "
                        "being 1 (default: 1e7: the nearest the strict priority of those tried, 1e3 to 1e7)")
    parser.add_argument("--level0-hard", action="store_true",
                        help="go2-stand: PlaCo's level 0 as hard tasks (fails where the push makes it infeasible)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for peers.md and peers.json")
    parser.add_argument("--check-only", action="store_true", help="print the torque check, time nothing, write nothing")
    args = parser.parse_args(argv)
    try:
        import placo  # noqa: F401
    except ImportError:
        print(MISSING.format(exe=sys.executable), file=sys.stderr)
        return 2
    if args.problem == "go2-stand":
        return main_go2(args, argv)
    if args.steps is None:
        args.steps = 8000
    import importlib.metadata

    from wbc import stacks
    from wbc.apps.bench import library_versions, machine_info
    from wbc.robots import panda

    robot = panda()
    print(f"recording a push run of the osc stack, {args.steps} steps ...", file=sys.stderr)
    log = record(robot, args.steps)
    reference = robot.circle
    g = gains(robot)
    placo_args = (g["kp"], g["posture_kp"], g["posture_kd"], args.posture_weight, args.torque_cost)
    controllers = {
        "PlaCo DynamicsSolver": PlacoOSC(robot, reference, *placo_args),
        "wbc osc (compiled)": stacks.osc_controller(robot, reference, KP),
        "wbc osc (compiled=False)": stacks.osc_controller(robot, reference, KP, compiled=False),
        "J^T law (jt)": stacks.controller("jt", robot, reference, stiffness=KP),
    }
    q0, v0 = log.q[0], log.qd[0]

    # The check, before any timing: the same model, then the torques.
    model_diff = same_model(robot, controllers["PlaCo DynamicsSolver"], log)
    matched = MatchedPlaco(robot, reference, *placo_args)
    def closed_form(q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return matched.closed_form.copy()  # computed by matched's call just before

    torques = replay({**controllers, "PlaCo, wbc's task acceleration": matched, "closed form": closed_form},
                     log, q0, v0)
    closed = torques["closed form"]
    paths = torques.pop("_path")
    wbc_tau = torques["wbc osc (compiled)"]
    free = paths == "compiled"
    check = {
        "wbc osc replay vs the recorded run": difference(wbc_tau, log.tau),
        "wbc osc compiled=False vs compiled": difference(torques["wbc osc (compiled=False)"], wbc_tau),
        "PlaCo vs wbc osc, all steps": difference(torques["PlaCo DynamicsSolver"], wbc_tau),
        "PlaCo vs wbc osc, steps no limit binds (wbc's closed form)": difference(
            torques["PlaCo DynamicsSolver"], wbc_tau, free),
        "PlaCo with wbc's task acceleration vs wbc osc, all steps": difference(
            torques["PlaCo, wbc's task acceleration"], wbc_tau),
        "PlaCo with wbc's task acceleration vs wbc osc, steps no limit binds": difference(
            torques["PlaCo, wbc's task acceleration"], wbc_tau, free),
        "PlaCo with wbc's task acceleration vs its closed form (strict task, Euclidean null-space posture), "
        "steps no limit binds": difference(torques["PlaCo, wbc's task acceleration"], closed, free),
        "PlaCo vs wbc osc, steps a limit binds (wbc's solver path)": difference(
            torques["PlaCo DynamicsSolver"], wbc_tau, ~free),
    }
    dt = float(robot.dt)
    startup = log.t < 0.2
    rates = {name: {"whole run": float(np.max(np.abs(np.diff(tau, axis=0)))) / dt,
                    "first 0.2 s": float(np.max(np.abs(np.diff(tau[startup], axis=0)))) / dt}
             for name, tau in (("wbc osc", wbc_tau), ("PlaCo", torques["PlaCo DynamicsSolver"]))}
    bound_t = log.t[~free]
    windows = [] if bound_t.size == 0 else _windows(bound_t, float(robot.dt))
    path_share = {p: float(np.mean(paths == p)) for p in np.unique(paths)}
    placo_failures = controllers["PlaCo DynamicsSolver"].failures
    if args.check_only:
        print(json.dumps({"model": model_diff, "paths": path_share, "windows": windows, "rates": rates,
                          "placo_failures": placo_failures, "check": check}, indent=1))
        return 0

    print(f"timing {len(controllers)} controllers on {len(log.t)} states, {args.passes} passes, interleaved ...",
          file=sys.stderr)
    times, _ = time_all(controllers, log, q0, v0, args.passes, args.order)
    jt = float(np.median(times["J^T law (jt)"]))
    rows = [
        {"controller": name, "p50_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99)),
         "ratio_to_jt": float(np.median(t)) / jt, "calls": int(t.size)}
        for name, t in times.items()
    ]
    command = "python benchmarks/bench_peers.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    result = {
        "command": command.strip(),
        "machine": machine_info(),
        "versions": {**library_versions(), "placo": importlib.metadata.version("placo")},
        "steps": len(log.t), "passes": args.passes, "warmup": WARMUP, "order": args.order,
        "placo_setup": {**g, "posture_weight": args.posture_weight, "torque_cost": args.torque_cost,
                        "frame": "panda_link8", "torque_limits": True, "joint_limits": False,
                        "velocity_limits": False},
        "wbc_osc_paths": path_share,
        "wbc_limit_windows_s": windows,
        "max_torque_rate_nm_per_s": rates,
        "placo_failures_in_check": placo_failures,
        "model_diff": model_diff,
        "check_tau_diff_nm": check,
        "rows": rows,
    }
    return _publish(args.out, "peers", result, to_markdown(result))


def _publish(out: Path, stem: str, result: dict[str, Any], md: str) -> int:
    """Write ``stem.json`` and ``stem.md`` into ``out``, print the tables; the exit code, 0."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / f"{stem}.md").write_text(md)
    print(md, end="")
    print(f"wrote {out / (stem + '.md')}, {out / (stem + '.json')}", file=sys.stderr)
    return 0


def to_markdown(r: dict[str, Any]) -> str:
    """The result as the table printed and written to peers.md."""
    s = r["placo_setup"]
    m, v = r["machine"], r["versions"]
    lines = [
        (f"`{r['command']}` — {r['steps']} recorded states of the osc push run (Kp {KP:g} N/m, 30 N push), "
        f"{r['passes']} interleaved passes ({r.get('order', 'rotating')} order), first {r['warmup']} steps of each left out; "
        f"{m['cpu']}, {m['cores']} cores, load {m.get('load_average_1min')}; wbc {v.get('wbc_commit')}, "
        f"placo {v['placo']}, pinocchio {v.get('pinocchio')}."),
        "",
        "| controller | p50 [µs] | p99 [µs] | p50 / J^T |",
        "| --- | ---: | ---: | ---: |",
    ]
    lines += [f"| {row['controller']} | {row['p50_us']:.1f} | {row['p99_us']:.1f} | {row['ratio_to_jt']:.2f} |"
              for row in r["rows"]]
    lines += [
        "",
        (f"PlaCo's set-up: position task on panda_link8, soft, weight 1, kp {s['kp']:.1f} 1/s² (= {KP:g} N/m "
        f"* mean eig Λ⁻¹ at the home; effective masses {', '.join(f'{x:.2f}' for x in s['effective_mass_kg'])} kg), "
        f"kd 2√kp; joints task toward the home, soft, weight {s['posture_weight']:g}, kp {s['posture_kp']:.2f}, "
        f"kd {s['posture_kd']:.2f}; torque limits (URDF), torque cost {s['torque_cost']:g}. "
        f"PlaCo failures on the check pass: {r['placo_failures_in_check']}."),
        "",
        "wbc osc's steps by path: " + ", ".join(f"{p} {100 * x:.1f} %" for p, x in r["wbc_osc_paths"].items())
        + "; a limit binds (the solver path) in the windows "
        + ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in r["wbc_limit_windows_s"]) + ". Largest torque rate "
        + "; ".join(f"{name}: {d['first 0.2 s']:.0f} N·m/s in the first 0.2 s, {d['whole run']:.0f} over the run"
                    for name, d in r["max_torque_rate_nm_per_s"].items()) + ".",
        "",
        "The same model: over 100 recorded states PlaCo's M, h and flange position differ from wbc's by at most "
        + ", ".join(f"{r['model_diff'][k]:.1e}" for k in ("M", "h", "flange_position_m")) + " (kg·m², N·m, m).",
        "",
        "| torque check, per-step max over joints of abs difference [N·m] | steps | p50 | p99 | max |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for name, d in r["check_tau_diff_nm"].items():
        if d.get("steps", 0) == 0:
            lines.append(f"| {name} | 0 | | | |")
        else:
            lines.append(f"| {name} | {d['steps']} | {d['p50']:.2e} | {d['p99']:.2e} | {d['max']:.2e} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
