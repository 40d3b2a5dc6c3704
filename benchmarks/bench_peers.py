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
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
MISSING = (
    "bench_peers.py needs PlaCo, the optional extra 'peers' of wbc: pip install 'wbc[peers]' "
    "(or pip install 'placo>=0.10'); it is not installed in this Python ({exe})."
)

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the modules beside this script
from peers_legged import LEGGED, main_legged
from peers_timing import ORDERS, WARMUP, check_table, difference, placo_robot, publish, time_all, time_windows

KP = 1500.0  # N/m, the osc stack's default
#: The Panda problem's second PlaCo row: its joint-position and velocity limits on as well.
PLACO_LIMITS = "PlaCo DynamicsSolver, joint and velocity limits"


class PlacoOSC:
    """PlaCo's ``DynamicsSolver`` on the Panda, set up as close to wbc's ``osc`` stack as its API allows.

    Args:
        robot: wbc's Panda (its URDF text, joint names, home and rotor inertia are taken).
        reference: The flange's reference (position, velocity, acceleration at ``t``).
        kp: The position task's gain [1/s²] (PlaCo's gains are accelerations).
        posture_kp, posture_kd: The joints task's gains [1/s², 1/s].
        posture_weight: The joints task's weight (the position task's is 1).
        torque_cost: PlaCo's torque regularisation weight (its default 1e-3).
        joint_limits: Whether PlaCo's joint-position and joint-velocity limits are on too (wbc's
            ``osc`` stack holds both).
        urdf: The arm's URDF file and the text wbc's model reads (default the Panda's, fingers fixed).
        flange: The link of the position task (where wbc's end-effector frame sits).
    """

    def __init__(self, robot: Any, reference: Any, kp: float, posture_kp: float, posture_kd: float,
                 posture_weight: float, torque_cost: float, joint_limits: bool = False,
                 urdf: tuple[Path, str] | None = None, flange: str = "panda_link8") -> None:
        import placo

        from wbc.robots.panda import panda_description_dir, panda_urdf

        path, text = urdf or (panda_description_dir() / "urdf" / "panda.urdf", panda_urdf())
        self.model = placo_robot(robot, path, text)
        self.solver = placo.DynamicsSolver(self.model)
        self.solver.dt = float(robot.dt)
        self.solver.mask_fbase(True)
        self.solver.enable_torque_limits(True)
        self.solver.enable_joint_limits(joint_limits)
        self.solver.enable_velocity_limits(joint_limits)
        self.solver.torque_cost = torque_cost
        self.task = self.solver.add_position_task(flange, np.zeros(3))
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
            return np.full(len(self._v), np.nan)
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", choices=("panda-osc", *LEGGED), default="panda-osc",
                        help="panda-osc: the Panda's osc step (peers.{md,json}); go2-stand, g1-stand: the Go2 or the "
                        "G1 standing on the contact QP (peers_go2.{md,json}, peers_g1.{md,json}) (default: panda-osc)")
    parser.add_argument("--steps", type=int, default=None,
                        help="steps of the recorded push run (default: 8000, 8 s; "
                        + "; ".join(f"{k} {v.steps}" for k, v in LEGGED.items()) + ")")
    parser.add_argument("--passes", type=int, default=3, help="timed passes over the recorded states (default: 3)")
    parser.add_argument("--runs", type=int, default=1,
                        help="panda-osc: timed runs (each --passes passes); p50 and p99 the median of the runs' (default: 1)")
    parser.add_argument("--order", choices=ORDERS, default="shuffled",
                        help="each step's order of the calls: shuffled afresh (default) or rotating by one")
    parser.add_argument("--posture-weight", type=float, default=1e-5,
                        help="PlaCo's joints-task weight, the position task's being 1 (default: 1e-5: near "
                        "the strict priority's closed form; 1e-7 is worse numerically)")
    parser.add_argument("--torque-cost", type=float, default=0.0,
                        help="PlaCo's torque regularisation (its default is 1e-3; wbc has none) (default: 0)")
    parser.add_argument("--push-force", type=float, default=None,
                        help="go2-stand, g1-stand: the lateral push on the base [N] (default: "
                        + "; ".join(f"{k} {v.push_n:g}" for k, v in LEGGED.items()) + ")")
    parser.add_argument("--level0-weight", type=float, default=1e7,
                        help="go2-stand, g1-stand: PlaCo's weight of wbc's level 0 (CoM, base orientation), the posture's "
                        "being 1 (default: 1e7: the nearest the strict priority of those tried, 1e3 to 1e7)")
    parser.add_argument("--level0-hard", action="store_true",
                        help="go2-stand, g1-stand: PlaCo's level 0 as hard tasks (fails where the push makes it infeasible)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for peers.md and peers.json")
    parser.add_argument("--check-only", action="store_true", help="print the torque check, time nothing, write nothing")
    args = parser.parse_args(argv)
    try:
        import placo  # noqa: F401
    except ImportError:
        print(MISSING.format(exe=sys.executable), file=sys.stderr)
        return 2
    if args.problem in LEGGED:
        return main_legged(args, argv)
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
        PLACO_LIMITS: PlacoOSC(robot, reference, *placo_args, joint_limits=True),
        "wbc osc (compiled)": stacks.osc_controller(robot, reference, KP),
        "wbc osc on daqp-native (compiled)": stacks.osc_controller(robot, reference, KP, solver="daqp-native"),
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
    windows = [] if bound_t.size == 0 else time_windows(bound_t, float(robot.dt))
    path_share = {p: float(np.mean(paths == p)) for p in np.unique(paths)}
    placo_failures = controllers["PlaCo DynamicsSolver"].failures
    placo_limits_failures = controllers[PLACO_LIMITS].failures
    if args.check_only:
        print(json.dumps({"model": model_diff, "paths": path_share, "windows": windows, "rates": rates,
                          "placo_failures": placo_failures, "check": check}, indent=1))
        return 0

    print(f"timing {len(controllers)} controllers on {len(log.t)} states, {args.passes} passes, interleaved ...",
          file=sys.stderr)
    runs = [time_all(controllers, log, q0, v0, args.passes, args.order)[0] for _ in range(args.runs)]
    p50 = {name: [float(np.median(r[name])) for r in runs] for name in controllers}
    p99 = {name: [float(np.percentile(r[name], 99)) for r in runs] for name in controllers}
    median = {name: (float(np.median(p50[name])), float(np.median(p99[name]))) for name in controllers}
    jt = median["J^T law (jt)"][0]
    placo, placo_limits = median["PlaCo DynamicsSolver"], median[PLACO_LIMITS]
    rows = [
        {"controller": name, "p50_us": median[name][0], "p99_us": median[name][1],
         "ratio_to_jt": median[name][0] / jt,
         "p50_over_placo": median[name][0] / placo[0], "p99_over_placo": median[name][1] / placo[1],
         "p50_over_placo_limits": median[name][0] / placo_limits[0],
         "p99_over_placo_limits": median[name][1] / placo_limits[1],
         "p50_us_runs": p50[name], "p99_us_runs": p99[name], "calls": int(runs[0][name].size)}
        for name in controllers
    ]
    command = "python benchmarks/bench_peers.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    result = {
        "command": command.strip(),
        "machine": machine_info(),
        "versions": {**library_versions(), "placo": importlib.metadata.version("placo")},
        "steps": len(log.t), "passes": args.passes, "runs": args.runs, "warmup": WARMUP, "order": args.order,
        "placo_setup": {**g, "posture_weight": args.posture_weight, "torque_cost": args.torque_cost,
                        "frame": "panda_link8", "torque_limits": True, "joint_limits": False,
                        "velocity_limits": False, "second_row": f"{PLACO_LIMITS}: joint and velocity limits on"},
        "wbc_osc_paths": path_share,
        "wbc_limit_windows_s": windows,
        "max_torque_rate_nm_per_s": rates,
        "placo_failures_in_check": placo_failures,
        "placo_limits_failures_in_check": placo_limits_failures,
        "model_diff": model_diff,
        "check_tau_diff_nm": check,
        "rows": rows,
    }
    return publish(args.out, "peers", result, to_markdown(result))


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
        (f"p50 and p99: the median over {r.get('runs', 1)} runs of each run's own. Ratios to PlaCo with torque limits "
         "only, and to PlaCo with its joint-position and velocity limits on too (wbc's stack holds both)."),
        "",
        "| controller | p50 [µs] | p99 [µs] | p50 / J^T | p50 / PlaCo | p99 / PlaCo | p50 / PlaCo+limits "
        "| p99 / PlaCo+limits |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    lines += [f"| {row['controller']} | {row['p50_us']:.1f} | {row['p99_us']:.1f} | {row['ratio_to_jt']:.2f} | "
              f"{row.get('p50_over_placo', float('nan')):.2f} | {row.get('p99_over_placo', float('nan')):.2f} | "
              f"{row.get('p50_over_placo_limits', float('nan')):.2f} | {row.get('p99_over_placo_limits', float('nan')):.2f} |"
              for row in r["rows"]]
    lines += [
        "",
        (f"PlaCo's set-up: position task on panda_link8, soft, weight 1, kp {s['kp']:.1f} 1/s² (= {KP:g} N/m "
        f"* mean eig Λ⁻¹ at the home; effective masses {', '.join(f'{x:.2f}' for x in s['effective_mass_kg'])} kg), "
        f"kd 2√kp; joints task toward the home, soft, weight {s['posture_weight']:g}, kp {s['posture_kp']:.2f}, "
        f"kd {s['posture_kd']:.2f}; torque limits (URDF), torque cost {s['torque_cost']:g}. "
        f"PlaCo failures on the check pass: {r['placo_failures_in_check']}; with its joint and velocity limits on: "
        f"{r.get('placo_limits_failures_in_check', 'not run')} (a failed solve is timed all the same)."),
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
        *check_table(r["check_tau_diff_nm"]),
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
