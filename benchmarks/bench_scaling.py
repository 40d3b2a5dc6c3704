"""How the control step's time grows with the stack: Cartesian tasks, joint limits, priority levels.

Two studies on the push scenario (the lab's circle, 30 N push from 3 s for 1 s), each with
and without the joint-limit constraints (``torque``: the torque limits only; ``torque+joint``:
torque, viable joint position and joint velocity limits, ``wbc.limits.default_limits``):

- **tasks**: 1, 2, 4 or 8 Cartesian OSC tasks (``wbc.tasks.OSCTask``, Kp 1500 N/m, critical
  damping) in level 0, on different frames of the Panda: the flange (``attachment_site``,
  following the circle, weight 1) and, with weight 0.1, in this order ``panda_link5`` (the
  wrist centre), ``panda_link7``, ``panda_hand_tcp``, ``panda_link6``, ``panda_hand``,
  ``panda_leftfinger``, ``panda_rightfinger``; each extra frame follows the circle shifted by
  its home offset from the flange (the arm's distal part translating with the flange, so the
  tasks agree to first order); a ``PostureTask`` in level 1. (``panda_link1`` to
  ``panda_link4`` are left out: their origins' position Jacobians are rank-deficient at the
  home, ``panda_link4``'s included, so an OSC task on them has no task-space inertia.)
- **levels**: three tasks (flange OSC, wrist OSC on ``panda_link5``, posture) in 1, 2 or 3
  priority levels: ``[flange, wrist, posture]``, ``[flange] > [wrist, posture]``,
  ``[flange] > [wrist] > [posture]``.

Every configuration runs on every solver asked (default the native proxsuite path and
daqp-native) with ``second_opinion=None``. Writes ``benchmarks/results/stack_scaling.json``,
``stack_scaling.md`` (the table) and ``stack_scaling.png``. (How the step grows with the robot's
size is ``scaling_robots.py``'s ``scaling.{json,md,png}``.)

    python benchmarks/bench_scaling.py [--steps 3000] [--solvers proxsuite daqp-native] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from wbc.apps.bench import Configuration, ProgressBar, json_safe, library_versions, machine_info, time_controller
from wbc.limits import TorqueLimit, default_limits
from wbc.qp_controller import QPController
from wbc.robots import panda
from wbc.apps.scenario import Scenario
from wbc.solve import check_solver
from wbc.tasks import OSCTask, PostureTask
from wbc.trajectory import Circle

RESULTS = Path(__file__).resolve().parent / "results"
FRAMES = ("attachment_site", "panda_link5", "panda_link7", "panda_hand_tcp",
          "panda_link6", "panda_hand", "panda_leftfinger", "panda_rightfinger")
WRIST = "panda_link5"
TASK_COUNTS = (1, 2, 4, 8)
LEVEL_COUNTS = (1, 2, 3)
LIMITS = ("torque", "torque+joint")
KP = 1500.0  # N/m
EXTRA_WEIGHT = 0.1


def home_positions(robot) -> dict[str, np.ndarray]:
    ids = [robot.frame(f) for f in FRAMES]
    state = robot.compute_state(robot.home, np.zeros(robot.nv), ids, mass_matrix=False)
    return {f: np.array(state.frame(i).position) for f, i in zip(FRAMES, ids)}


@dataclass(frozen=True)
class Shifted:
    """A reference translated by a constant offset [m]."""

    reference: Circle
    offset: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xd, xdd = self.reference(t)
        return x + self.offset, xd, xdd


def cartesian(robot, circle, frame: str, home: dict[str, np.ndarray], priority: int) -> OSCTask:
    if frame == "attachment_site":
        return OSCTask(robot, KP, reference=circle, priority=priority)
    reference = Shifted(circle, home[frame] - home["attachment_site"])
    return OSCTask(robot, KP, frame=frame, reference=reference, weight=EXTRA_WEIGHT, priority=priority)


def limits_of(robot, name: str) -> list[Any]:
    return [TorqueLimit(robot)] if name == "torque" else default_limits(robot)


def task_stack(robot, circle, home, n_tasks: int) -> list[Any]:
    tasks = [cartesian(robot, circle, frame, home, 0) for frame in FRAMES[:n_tasks]]
    return [*tasks, PostureTask(robot, priority=1)]


def level_stack(robot, circle, home, n_levels: int) -> list[Any]:
    priorities = {1: (0, 0, 0), 2: (0, 1, 1), 3: (0, 1, 2)}[n_levels]
    flange = cartesian(robot, circle, "attachment_site", home, priorities[0])
    wrist = cartesian(robot, circle, WRIST, home, priorities[1])
    weight = EXTRA_WEIGHT if priorities[2] == 0 else 1.0  # within level 0 the posture is a light pull
    return [flange, wrist, PostureTask(robot, weight=weight, priority=priorities[2])]


def cases() -> list[tuple[str, int, str]]:
    return [("tasks", n, lim) for lim in LIMITS for n in TASK_COUNTS] + [
        ("levels", n, lim) for lim in LIMITS for n in LEVEL_COUNTS
    ]


def run(steps: int, warmup: int, solvers: list[str], progress: bool, budget_s: float) -> dict[str, Any]:
    robot = panda()
    circle = Circle()
    home = home_positions(robot)
    dt = float(robot.dt)
    scenario = Scenario(reference=circle, duration=steps * dt)
    todo = [(study, n, lim, solver) for study, n, lim in cases() for solver in solvers]
    bar = ProgressBar(len(todo) * steps) if progress else None
    rows = []
    machine = machine_info()
    for study, n, lim, solver in todo:
        build = task_stack if study == "tasks" else level_stack
        tasks = build(robot, circle, home, n)
        controller = QPController(robot, tasks, limits_of(robot, lim), solver, second_opinion=None,
                                  name=f"{study}-{n}")
        config = Configuration(f"{study}={n}, {lim}", solver, solver == "proxsuite")
        row, _ = time_controller(robot, controller, scenario, config, warmup, progress=bar, budget_s=budget_s)
        if bar is not None:
            bar.row_done(config.label)
        s = row.summary(None)
        rows.append({
            "study": study, "n": n, "limits": lim, "solver": solver,
            "qp_rows": _qp_size(controller),
            "p50_us": s["p50_us"], "p99_us": s["p99_us"], "max_us": s["max_us"],
            "deadline_miss_1khz": s["deadline_miss_1khz"], "phase_p50_us": s["phase_p50_us"],
            "iterations_p50": s["iterations_p50"], "failures": s["failures"],
            "degraded": int(row.degraded.sum()), "brake": int(row.brake.sum()), "unrun": row.unrun,
            "mean_err_m": s["mean_err_m"],
        })
    if bar is not None:
        bar.close()
    return json_safe({"machine": machine, "versions": library_versions(),
                       "settings": {"steps": steps, "warmup": warmup, "kp": KP, "budget_s": budget_s},
                       "rows": rows})


def _qp_size(controller: QPController) -> str:
    """Task rows per level and inequality rows of the last step's QP."""
    levels = [sum(getattr(t, "dim", 7) for t in level) for level in controller.qp.levels]
    # From the limits themselves: a step the compiled step took leaves no QP behind.
    robot = controller.robot
    state = robot.compute_state(robot.home, np.zeros(robot.nv), mass_matrix_inverse=True)
    m_in = controller.qp.inequalities(state, controller.dt)[0].shape[0]
    return "+".join(str(k) for k in levels) + f" task rows, {m_in} inequality rows"


def table(result: dict[str, Any]) -> str:
    lines = [
        "| study | n | limits | solver | QP size | p50 [µs] | p99 [µs] | > 1 ms | dynamics | assembly | solve "
        "| iters p50 | failures (brake / degraded / not run) | mean err [mm] |",
        "| --- | ---: | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in result["rows"]:
        ph = r["phase_p50_us"]
        its = "-" if r["iterations_p50"] is None else f"{r['iterations_p50']:g}"
        err = "-" if r["mean_err_m"] is None else f"{r['mean_err_m'] * 1000:.3f}"
        lines.append(
            f"| {r['study']} | {r['n']} | {r['limits']} | {r['solver']} | {r['qp_rows']} | {r['p50_us']:.0f} "
            f"| {r['p99_us']:.0f} | {r['deadline_miss_1khz'] * 100:.1f} % | {ph['dynamics']:.0f} "
            f"| {ph['assembly']:.0f} | {ph['solve']:.0f} | {its} "
            f"| {r['failures']} ({r['brake']} / {r['degraded']} / {r['unrun']}) "
            f"| {err} |"
        )
    return "\n".join(lines) + "\n"


def plot(result: dict[str, Any], path: Path) -> None:
    fig = Figure(figsize=(12, 4.8), layout="constrained")
    ax_t, ax_l = fig.subplots(1, 2)
    solvers = list(dict.fromkeys(r["solver"] for r in result["rows"]))
    styles = {"torque": "-", "torque+joint": "--"}
    for ax, study, counts, xlabel in (
        (ax_t, "tasks", TASK_COUNTS, "Cartesian tasks in level 0 (different frames)"),
        (ax_l, "levels", LEVEL_COUNTS, "priority levels (flange OSC, wrist OSC, posture)"),
    ):
        for i, solver in enumerate(solvers):
            for lim in LIMITS:
                rows = [r for r in result["rows"] if r["study"] == study and r["solver"] == solver
                        and r["limits"] == lim]
                rows.sort(key=lambda r: r["n"])
                n = [r["n"] for r in rows]
                ax.plot(n, [r["p50_us"] for r in rows], marker="o", color=f"C{i}", ls=styles[lim],
                        label=f"{solver}, {lim} limits: p50")
                ax.plot(n, [r["phase_p50_us"]["solve"] for r in rows], marker=".", color=f"C{i}",
                        ls=styles[lim], alpha=0.45, label=f"{solver}, {lim}: solve phase p50")
        ax.axhline(1000.0, color="C3", ls=":", label="1 kHz deadline (1 ms)")
        ax.set_yscale("log")
        ax.set_xticks(counts)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("control step time [µs], log scale")
        ax.grid(alpha=0.3, which="both")
    handles, labels = ax_t.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=8)
    m = result["machine"]
    fig.suptitle(f"Step time against the stack's size (push scenario, {result['settings']['steps']} steps; "
                 f"{m['cpu']}, {m['cores']} cores)", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Step time against tasks, limits and priority levels.")
    parser.add_argument("--steps", type=int, default=3000, help="control steps per run (default: 3000)")
    parser.add_argument("--warmup", type=int, default=50, help="untimed first steps (default: 50)")
    parser.add_argument("--solvers", nargs="+", default=["proxsuite", "daqp-native"], help="solvers")
    parser.add_argument("--out", type=Path, default=RESULTS, help="output folder (default: benchmarks/results)")
    parser.add_argument("--budget", type=float, default=60.0,
                        help="controller time per run after which it stops [s] (default: 60)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.steps <= args.warmup or args.warmup < 0:
        parser.error("--steps must exceed --warmup >= 0")
    for solver in args.solvers:
        check_solver(solver)
    result = run(args.steps, args.warmup, args.solvers, not args.no_progress, args.budget)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "stack_scaling.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    (args.out / "stack_scaling.md").write_text(table(result))
    plot(result, args.out / "stack_scaling.png")
    print(table(result), end="")
    print(f"wrote {args.out / 'stack_scaling.json'}, stack_scaling.md, stack_scaling.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
