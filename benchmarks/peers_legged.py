"""``bench_peers.py --problem go2-stand|g1-stand``: PlaCo beside wbc's contact QP on a pushed legged robot's recorded states.

1. **Record** one run of the registry's stand stack (``go2-stand``: four point feet; ``g1-stand``:
   two rectangular soles with their contact wrench cones) in MuJoCo, a lateral push on the base.
2. **Set PlaCo's problem to wbc's** (:class:`PlacoLegged`), every gain read from wbc's own tasks and
   contacts.
3. **Check** the torques (and the contact forces) against wbc's on every recorded state.
4. **Time** both, interleaved in one process, with the closed form (wbc's
   :class:`~wbc.ContactInverseDynamics`) as the floor.

Usage::

    python benchmarks/bench_peers.py --problem g1-stand [--steps 2500] [--passes 3] [--push-force 100]
"""

from __future__ import annotations

import importlib.metadata
import json
import re
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from peers_timing import WARMUP, check_table, difference, placo_robot, publish, time_all, time_windows

from wbc.robots.legged import G1_URDF, GO2_URDF


@dataclass(frozen=True)
class Problem:
    """One legged problem: its robot, its stand stack, its recorded run's push and length, its output files."""

    robot: str
    urdf: str
    stack: str
    push_n: float
    steps: int
    stem: str
    push_start_s: float = 1.0
    push_s: float = 0.1


#: The legged problems: the Go2 on four point feet, the G1 on two soles (its 100 N push is the one
#: ``wbc balance`` shows it standing through).
LEGGED = {
    "go2-stand": Problem("go2", GO2_URDF, "go2-stand", 150.0, 2500, "peers_go2"),
    "g1-stand": Problem("g1", G1_URDF, "g1-stand", 100.0, 2500, "peers_g1"),
}


def urdf_text(urdf: Path, contacts: list[Any]) -> str:
    """The robot's URDF (example-robot-data's, as wbc reads it) for PlaCo, with a frame at each contact.

    wbc's contact acts at an offset in the foot link (a point foot's lowest point, a sole's centre);
    PlaCo's contact is a task on a frame, so each gets a massless link on a fixed joint there (a
    frame, no body in the dynamics). The meshes are dropped: PlaCo's dynamics take the inertials only.
    """
    text = urdf.read_text(encoding="utf-8")
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.DOTALL)
    extra = "".join(
        f'<link name="{c.name}_contact"/><joint name="{c.name}_contact_joint" type="fixed">'
        f'<parent link="{c.frame}"/><child link="{c.name}_contact"/>'
        f'<origin xyz="{float(c.offset[0])!r} {float(c.offset[1])!r} {float(c.offset[2])!r}" rpy="0 0 0"/></joint>'
        for c in contacts
    )
    return text.replace("</robot>", extra + "</robot>")


class PlacoLegged:
    """PlaCo's ``DynamicsSolver`` on a standing legged robot, set up from wbc's stand stack's own tasks and contacts.

    Every gain is read from wbc's objects: the CoM's K [N/m] and D [N·s/m] become PlaCo's kp = K/m,
    kd = D/m (the same acceleration), its integral term (K_i, clamped) integrated here the same way
    and fed as the CoM task's target acceleration; the base orientation's and the posture's gains are
    accelerations already. wbc's level 0 (CoM, base orientation) is strict above level 1 (posture,
    least-norm forces); PlaCo has hard tasks or weights, so level 0 is soft with ``level0_weight``
    (or ``hard``), the posture's weight 1, the forces' (and a sole's moments') ``weight_forces`` wbc's
    ContactForceTask weight.

    A point foot: a hard position task on its frame toward where it is at the first state, with
    wbc's stabilisation kp/kd, and a unilateral point contact (world z) with PlaCo's pyramid
    |f_x|, |f_y| <= mu' f_z at wbc's inscribed pyramid mu' = mu/sqrt(2). A sole: a hard frame task on
    the sole's centre toward its first pose, and PlaCo's planar contact (Contact6D): f_z >= 0, the ZMP
    in the sole's rectangle, the same pyramid on the resultant, in the sole's own axes. wbc's sole
    also bounds the yaw torque (Caron et al.'s wrench cone), which PlaCo's has not. PlaCo's contact
    has f_z >= 0, not wbc's minimum normal force; with ``min_normal`` it is emulated by a fixed force
    pre-applied at each contact (``extra_force = -sum J_z^T f_min``). Torque limits: the URDF's.
    """

    def __init__(self, robot: Any, urdf: Path, controller: Any, q0: np.ndarray, level0_weight: float, hard: bool,
                 torque_cost: float, min_normal: bool) -> None:
        import pinocchio as pin
        import placo

        from wbc.contacts import SoleContact
        from wbc.tasks.base_orientation_task import BaseOrientationTask
        from wbc.tasks.com_task import CoMTask
        from wbc.tasks.contact_force_task import ContactForceTask
        from wbc.tasks.joint_posture_task import JointPostureTask

        self.robot = robot
        contacts = list(controller.contacts)
        self.model = placo_robot(robot, urdf, urdf_text(urdf, contacts))
        pm = robot.pin_model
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
        self.base.kp, self.base.kd = float(base.kp), float(base.kd)
        kp, kd = np.asarray(posture.kp), np.asarray(posture.kd)
        if np.ptp(kp) > 0 or np.ptp(kd) > 0:
            msg = "PlaCo's joints task has one kp and one kd: wbc's posture gains differ per joint"
            raise RuntimeError(msg)
        self.posture = s.add_joints_task()
        self.posture.set_joints({n: float(x) for n, x in zip(robot.joint_names, posture.target[7:], strict=True)})
        self.posture.configure("posture", "soft", float(posture.weight))
        self.posture.kp, self.posture.kd = float(kp[0]), float(kd[0])
        self.contacts, self.frames, self.soles = [], [], []
        self._q, self._v = self.model.state.q, self.model.state.qd  # the same coordinates as Pinocchio's
        self._q[:] = q0
        self.model.update_kinematics()
        for c in contacts:
            frame = f"{c.name}_contact"
            if isinstance(c, SoleContact):
                task = s.add_frame_task(frame, self.model.get_T_world_frame(frame).copy())
                task.configure(frame, "hard", 1.0, 1.0)
                task.position().kp, task.position().kd = float(c.kp), float(c.kd)
                task.orientation().kp, task.orientation().kd = float(c.kp), float(c.kd)
                contact = s.add_planar_contact(task)
                contact.length, contact.width = 2.0 * float(c.half_length), 2.0 * float(c.half_width)
                contact.weight_moments = float(forces.weight)
            else:
                task = s.add_position_task(frame, self.model.get_T_world_frame(frame)[:3, 3].copy())
                task.configure(frame, "hard", 1.0)
                task.kp, task.kd = float(c.kp), float(c.kd)
                contact = s.add_unilateral_point_contact(task)
            contact.mu = float(c.friction)  # wbc's pyramid coefficient along each tangent, mu / sqrt(2)
            contact.weight_forces = float(forces.weight)
            self.contacts.append(contact)
            self.frames.append(frame)
            self.soles.append(isinstance(c, SoleContact))
        self.size = 6 if any(self.soles) else 3
        self.min_normal = [float(c.min_normal_force) for c in contacts] if min_normal else None
        self.setup = {
            "level0": priority, "level0_weight": level0_weight, "com_kp": self.com.kp, "com_kd": self.com.kd,
            "com_integral_per_mass": self.integral_gain / self.mass, "base_kp": self.base.kp,
            "base_kd": self.base.kd, "posture_kp": self.posture.kp, "posture_kd": self.posture.kd,
            "posture_weight": float(posture.weight), "weight_forces": float(forces.weight),
            "contacts": ["sole (planar)" if sole else "point" for sole in self.soles],
            "contact_kp": [float(c.kp) for c in contacts], "contact_kd": [float(c.kd) for c in contacts],
            "placo_mu": [float(c.friction) for c in contacts], "wbc_mu": [float(c.mu) for c in contacts],
            "sole_size_m": [[2.0 * float(c.half_length), 2.0 * float(c.half_width)] for c in contacts
                            if isinstance(c, SoleContact)],
            "min_normal_force_n": self.min_normal if min_normal else 0.0,
            "wbc_min_normal_force_n": [float(c.min_normal_force) for c in contacts],
            "torque_cost": torque_cost, "torque_limits": True, "joint_limits": False,
            "contact_offsets_m": [[float(x) for x in c.offset] for c in contacts],
        }
        self.failures = 0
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
        """The last solve's contact wrenches in world axes, ``(contacts, size)`` [N, N·m] (the minimum added back).

        A planar contact's wrench is PlaCo's in the sole's own axes, rotated to the world's (about the
        sole's centre, as wbc's).
        """
        out = np.zeros((len(self.contacts), self.size))
        for i, (contact, frame, sole) in enumerate(zip(self.contacts, self.frames, self.soles, strict=True)):
            w = np.asarray(contact.wrench).ravel()
            if sole:
                R = self.model.get_T_world_frame(frame)[:3, :3]
                out[i, :3], out[i, 3:6] = R @ w[:3], R @ w[3:6]
            else:
                out[i, :3] = w[:3]
            if self.min_normal is not None:
                out[i, 2] += self.min_normal[i]
        return out


def record(robot: Any, controller: Any, problem: Problem, steps: int, push_n: float) -> Any:
    """One run of the stand stack in MuJoCo, pushed on the base along y: the per-step ``q, qd, t, tau``."""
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

    recorder = Recorder()
    push = balance.Push(np.array([0.0, push_n, 0.0]), robot.base_frame, problem.push_start_s, problem.push_s)
    runner = Runner(robot, controller, [push, recorder], sim=balance.LeggedSim(robot))  # type: ignore[arg-type]
    runner.run(steps)
    return SimpleNamespace(q=np.array(recorder.q), qd=np.array(recorder.qd), t=np.array(recorder.t),
                           tau=np.array(recorder.tau), qp_failures=int(controller.qp_failures))


def replay(controllers: dict[str, Any], log: Any, wbc_name: str, placo_names: tuple[str, ...],
           size: int) -> dict[str, Any]:
    """Every controller on every recorded state, untimed: torques, wbc's path and contact wrenches, PlaCo's."""
    q0, v0 = log.q[0], log.qd[0]
    for c in controllers.values():
        if hasattr(c, "reset"):
            c.reset()
            c.start(q0, v0)
    n = len(log.t)
    out: dict[str, Any] = {name: np.zeros((n, len(q0) - 7)) for name in controllers}
    wbc = controllers[wbc_name]
    paths, wbc_f = [], np.zeros((n, len(wbc.contacts), size))
    placo_f = {name: np.zeros((n, len(wbc.contacts), size)) for name in placo_names}
    for k in range(n):
        q, v, t = log.q[k], log.qd[k], float(log.t[k])
        for name, c in controllers.items():
            out[name][k] = c(q, v, t)
            if name in placo_f:
                placo_f[name][k] = c.forces()
        paths.append(wbc.last_path)
        wbc_f[k] = [wbc.forces[c.name][:size] for c in wbc.contacts]
    out["_path"] = np.array(paths)
    out["_wbc_forces"] = wbc_f
    out["_placo_forces"] = placo_f
    return out


def main_legged(args: Any, argv: list[str] | None) -> int:
    """``--problem go2-stand|g1-stand``: check PlaCo's torques and forces against wbc's, then time both."""
    from wbc import ContactInverseDynamics, stacks
    from wbc.apps.bench import library_versions, machine_info
    from wbc.robots import legged
    from wbc.robots.meshes import example_robot_data_urdf
    from wbc.solve import REGULARIZATION

    problem = LEGGED[args.problem]
    robot = getattr(legged, problem.robot)()
    urdf = example_robot_data_urdf(problem.urdf)
    steps = problem.steps if args.steps is None else args.steps
    push_n = problem.push_n if args.push_force is None else args.push_force
    print(f"recording {problem.stack}, {steps} steps, a {push_n:g} N lateral push at {problem.push_start_s:g} s "
          f"for {problem.push_s:g} s ...", file=sys.stderr)
    log = record(robot, stacks.controller(problem.stack, robot), problem, steps, push_n)
    wbc_name, closed_name = "wbc QPController", "wbc ContactInverseDynamics (closed form)"
    placo_name, placo_min = "PlaCo DynamicsSolver", "PlaCo, minimum normal force emulated"
    wbc_ctrl = stacks.controller(problem.stack, robot)
    q0 = log.q[0]
    level0 = (args.level0_weight, args.level0_hard, args.torque_cost)
    placo = PlacoLegged(robot, urdf, wbc_ctrl, q0, *level0, min_normal=False)
    controllers = {
        placo_name: placo,
        wbc_name: wbc_ctrl,
        closed_name: ContactInverseDynamics(robot, target=legged.stance(robot)),
        placo_min: PlacoLegged(robot, urdf, wbc_ctrl, q0, *level0, min_normal=True),
    }
    # Checked, not timed: PlaCo with level 0 as hard tasks, the nearest to the strict priority where it is feasible.
    placo_hard = "PlaCo, level 0 hard"
    checked = {**controllers, placo_hard: PlacoLegged(robot, urdf, wbc_ctrl, q0, 1.0, True, args.torque_cost, False)}
    torques = replay(checked, log, wbc_name, (placo_name, placo_min), placo.size)
    paths = torques.pop("_path")
    wbc_f = torques.pop("_wbc_forces")
    placo_f = torques.pop("_placo_forces")
    wbc_tau = torques[wbc_name]
    free = np.isin(paths, ("kkt", "compiled-kkt"))  # the closed form decided: no inequality binds
    push = (log.t >= problem.push_start_s) & (log.t < problem.push_start_s + problem.push_s)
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
    windows = [] if bound_t.size == 0 else time_windows(bound_t, float(robot.dt))
    setup = placo.setup
    unmatched = [
        "wbc's level 0 (CoM, base orientation) is strict over level 1 (posture, forces): PlaCo's level 0 is "
        + ("hard (equalities: infeasible when a push makes it so)" if args.level0_hard
           else f"soft with weight {args.level0_weight:g} against the posture's 1"),
        (f"wbc's minimum normal force {setup['wbc_min_normal_force_n'][0]:g} N: PlaCo's unilateral contact has f_z >= 0 "
         "(the second PlaCo emulates it with a pre-applied force, its friction rows then on f_z - f_min)"),
        (f"wbc's joint-position rows ({wbc_ctrl.joint_limit_horizon:g} s horizon): PlaCo's joint limits are another "
         f"law, left off (the closest joint stays {margin:.3f} rad from its limit on this run)"),
        f"wbc's null-space regularisation ({REGULARIZATION:g} of each level's scale) and PlaCo's QP regularisation",
    ]
    if any(placo.soles):
        unmatched.append("wbc's sole wrench cone bounds the yaw torque too (Caron et al. 2015); PlaCo's planar "
                         "contact has the ZMP and the pyramid on the resultant only")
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
    placo_p50 = float(np.median(times[placo_name]))
    placo_p99 = float(np.percentile(times[placo_name], 99))
    free_timed = np.tile(free[WARMUP:], args.passes)  # the timed steps in time_all's order: wbc's closed form
    rows = [
        {"controller": name, "p50_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99)),
         "ratio_to_closed_form": float(np.median(t)) / closed, "ratio_to_placo": float(np.median(t)) / placo_p50,
         "p50_us_steps_no_inequality_binds": float(np.median(t[free_timed])),
         "p50_us_steps_an_inequality_binds": float(np.median(t[~free_timed])) if (~free_timed).any() else None,
         "calls": int(t.size)}
        for name, t in times.items()
    ]
    wbc_p50, wbc_p99 = float(np.median(times[wbc_name])), float(np.percentile(times[wbc_name], 99))
    command = "python benchmarks/bench_peers.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    result = {
        "command": command.strip(),
        "problem": args.problem,
        "machine": machine_info(),
        "versions": {**library_versions(), "placo": importlib.metadata.version("placo")},
        "steps": len(log.t), "passes": args.passes, "warmup": WARMUP, "order": args.order,
        "push": {"force_n": push_n, "direction": [0.0, 1.0, 0.0], "start_s": problem.push_start_s,
                 "duration_s": problem.push_s, "body": robot.base_frame},
        "recorded_run_qp_failures": log.qp_failures,
        "placo_setup": setup,
        "not_matched": unmatched,
        "wbc_paths": path_share,
        "wbc_inequality_windows_s": windows,
        "placo_failures_in_check": failures,
        "check_tau_diff_nm": check,
        "check_force_diff_n": force_check,
        "rows": rows,
        "wbc_p50_over_placo_p50": wbc_p50 / placo_p50,
        "wbc_p99_over_placo_p99": wbc_p99 / placo_p99,
        "wbc_p50_at_most_placo_p50": bool(wbc_p50 <= placo_p50),
        "wbc_p99_at_most_placo_p99": bool(wbc_p99 <= placo_p99),
        "wbc_phase_p50_us": {key: float(np.median(v)) for key, v in phases.items()},
    }
    return publish(args.out, problem.stem, result, to_markdown(result))


def to_markdown(r: dict[str, Any]) -> str:
    """The result as the tables printed and written to ``peers_<robot>.md``."""
    s, m, v, p = r["placo_setup"], r["machine"], r["versions"], r["push"]
    lines = [
        (f"`{r['command']}` — {r['steps']} recorded states of `{r['problem']}` (the registry's stand stack in "
         f"MuJoCo, a {p['force_n']:g} N lateral push on the base at {p['start_s']:g} s for {p['duration_s']:g} s), "
         f"{r['passes']} interleaved passes ({r.get('order', 'rotating')} order), first {r['warmup']} steps of each "
         f"left out; {m['cpu']}, {m['cores']} cores, load {m.get('load_average_1min')}; wbc {v.get('wbc_commit')}, "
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
        (f"wbc over PlaCo: p50 {r['wbc_p50_over_placo_p50']:.2f}, p99 {r['wbc_p99_over_placo_p99']:.2f} (the target "
         "is at most 1 on both: " + ("p50 met" if r["wbc_p50_at_most_placo_p50"] else "p50 not met") + ", "
         + ("p99 met" if r["wbc_p99_at_most_placo_p99"] else "p99 not met") + "). The contact QP's own phases, p50: "
         + ", ".join(f"{k} {x:.1f} µs" for k, x in r["wbc_phase_p50_us"].items()) + "."),
        "",
        (f"PlaCo's set-up (from wbc's stand stack): CoM task kp {s['com_kp']:.1f} 1/s², kd {s['com_kd']:.1f} "
         f"1/s (wbc's K/m, D/m), integral {s['com_integral_per_mass']:.1f} 1/s³ fed as its target acceleration; "
         f"base orientation kp {s['base_kp']:g}, kd {s['base_kd']:g}; both {s['level0']}"
         + (f" (weight {s['level0_weight']:g})" if s["level0"] == "soft" else "")
         + f"; joints task kp {s['posture_kp']:g}, kd {s['posture_kd']:g}, weight {s['posture_weight']:g}; "
         f"contacts {', '.join(s['contacts'])} with hard tasks kp {s['contact_kp'][0]:g}, kd {s['contact_kd'][0]:g}, "
         f"PlaCo mu {s['placo_mu'][0]:.4f} (wbc's mu {s['wbc_mu'][0]:g} / √2)"
         + (f", soles {' and '.join(f'{a:.3f} x {b:.3f} m' for a, b in s['sole_size_m'])}" if s["sole_size_m"] else "")
         + f", weight_forces {s['weight_forces']:g}; torque limits (URDF), torque cost {s['torque_cost']:g}. "
         f"PlaCo failures on the check pass: {r['placo_failures_in_check']}."),
        "",
        "Not matched: " + "; ".join(r["not_matched"]) + ".",
        "",
        "wbc's steps by path: " + ", ".join(f"{k} {100 * x:.1f} %" for k, x in r["wbc_paths"].items())
        + "; an inequality binds in " + (", ".join(f"{a:.3f}-{b:.3f} s" for a, b in r["wbc_inequality_windows_s"])
                                         or "no window") + ".",
        "",
        *check_table(r["check_tau_diff_nm"]),
    ]
    lines += ["", ("| contact wrenches against wbc's, per-step max over contacts and axes [N, N·m] | steps | p50 "
                   "| p99 | max |"), "| --- | ---: | ---: | ---: | ---: |"]
    for name, parts in r["check_force_diff_n"].items():
        for part, d in parts.items():
            if d.get("steps", 0):
                lines.append(f"| {name}, {part} | {d['steps']} | {d['p50']:.2e} | {d['p99']:.2e} | {d['max']:.2e} |")
    return "\n".join(lines) + "\n"
