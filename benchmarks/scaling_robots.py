"""How the control step's time grows with the robot: p50 and p99 per step against nv, wbc beside PlaCo and the dynamics floor.

Robots: the Panda (nv 7), the UR5 (6), the xArm7 (7) on the ``osc`` stack (the flange's OSC task,
the posture below, torque limits), the Go2 (18) and the G1 (35) on their registry stand stacks, and
Talos from example-robot-data, reduced (38) and full (50), on the same stand stack on its two soles.
Per robot, one run in MuJoCo is recorded (the arm's lab circle with its 30 N push; a legged robot's
lateral push on the base), then on those states, interleaved in one process:

- **wbc**: the stack's ``QPController`` (its default back-end and compiled step);
- **PlaCo**: its ``DynamicsSolver`` set to the same problem (``bench_peers.py``'s set-ups: a position
  task and a joints task with torque limits on an arm; CoM, trunk, joints tasks and the feet's
  contacts on a legged robot), where PlaCo is installed;
- **floor**: what any controller of the stack must compute, in Pinocchio from Python: ``crba``,
  ``nonLinearEffects`` and the frame Jacobians the stack reads (the flange's; the feet's, the
  base's and the CoM's), one call each.

Writes ``benchmarks/results/scaling.{json,md,png}`` (``--out``) and prints the ratio of wbc to the
floor and to PlaCo per robot. One command regenerates the figure::

    python benchmarks/scaling_robots.py [--steps 2000] [--passes 2] [--robots panda go2 talos]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import json
import re
import shlex
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the modules beside this script
from peers_legged import PlacoLegged, Problem
from peers_legged import record as record_legged
from peers_timing import time_all

from wbc.robots.legged import G1_URDF, GO2_URDF, TALOS_FULL_URDF, TALOS_URDF

RESULTS = Path(__file__).resolve().parent / "results"
ARMS = ("panda", "ur5", "xarm7")
#: The legged robots and their recorded runs (a lateral push scaled with the robot's weight).
LEGGED = {
    "go2": Problem("go2", GO2_URDF, "go2-stand", 150.0, 2000, "scaling"),
    "g1": Problem("g1", G1_URDF, "g1-stand", 100.0, 2000, "scaling"),
    "talos": Problem("talos", TALOS_URDF, "", 250.0, 2000, "scaling"),
    "talos-full": Problem("talos-full", TALOS_FULL_URDF, "", 250.0, 2000, "scaling"),
}
#: Each arm's PlaCo position-task frame: the URDF link where wbc's end-effector frame sits.
ARM_FLANGE = {"panda": "panda_link8", "ur5": "tool0", "xarm7": "link_eef"}
KP = 1500.0  # N/m, the osc stack's default


def load(name: str) -> Any:
    """wbc's robot by name (Talos from :func:`wbc.robots.legged.talos`)."""
    import wbc
    from wbc.robots import legged

    if name.startswith("talos"):
        return legged.talos(full=name == "talos-full")
    return getattr(wbc, name)()


def arm_urdf(name: str) -> tuple[Path, str]:
    """The file and the text wbc's Pinocchio model of the arm reads (the Panda's with its fingers fixed)."""
    from wbc.robots.meshes import example_robot_data_urdf
    from wbc.robots.panda import panda_description_dir, panda_urdf
    from wbc.robots.ur5 import UR5_URDF
    from wbc.robots.xarm7 import XARM7_URDF

    if name == "panda":
        return panda_description_dir() / "urdf" / "panda.urdf", panda_urdf()
    path = example_robot_data_urdf({"ur5": UR5_URDF, "xarm7": XARM7_URDF}[name])
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", path.read_text(encoding="utf-8"), flags=re.DOTALL)
    return path, text


def placo_arm(robot: Any, name: str) -> Any:
    """PlaCo on an arm as ``bench_peers.py`` sets it for the Panda: the flange's position task over a joints task."""
    from bench_peers import PlacoOSC, gains

    g = gains(robot)
    return PlacoOSC(robot, robot.circle, g["kp"], g["posture_kp"], g["posture_kd"], 1e-5, 0.0,
                    urdf=arm_urdf(name), flange=ARM_FLANGE[name])


class Floor:
    """The dynamics any controller of the stack needs, one Pinocchio call each: ``crba``, ``nonLinearEffects``,
    the frames' kinematics and Jacobians it reads (and the CoM's Jacobian on a floating base)."""

    def __init__(self, robot: Any, frames: list[str], com: bool) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.frames = [self.model.getFrameId(f) for f in frames]
        self.com = com
        self.J = np.zeros((6, robot.nv), order="F")

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        pin, model, data = self.pin, self.model, self.data
        pin.computeJointJacobians(model, data, q)  # the joints' placements and Jacobians, once
        pin.updateFramePlacements(model, data)
        for fid in self.frames:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        if self.com:
            pin.jacobianCenterOfMass(model, data, q, False)
        pin.crba(model, data, q)
        return pin.nonLinearEffects(model, data, q, v)


def legged_controller(robot: Any, problem: Problem) -> Any:
    """The robot's stand stack: the registry's (Go2, G1), or the same balance stack built for Talos."""
    from wbc import stacks
    from wbc.balance_stack import balance_controller

    return stacks.controller(problem.stack, robot) if problem.stack else balance_controller(robot)


def measure(name: str, steps: int, passes: int, with_placo: bool) -> dict[str, Any]:
    """One robot: record its run, check PlaCo solves it, time wbc, PlaCo and the floor interleaved."""
    from wbc import stacks
    from wbc.apps.scenario import Scenario, run
    from wbc.robots.meshes import example_robot_data_urdf

    robot = load(name)
    if name in ARMS:
        controller = stacks.osc_controller(robot, robot.circle, KP)
        log = run(robot, controller, Scenario(reference=robot.circle, duration=steps * robot.dt))
        log = SimpleNamespace(q=np.asarray(log.q), qd=np.asarray(log.qd), t=np.asarray(log.t))
        wbc_ctrl = stacks.osc_controller(robot, robot.circle, KP)
        floor = Floor(robot, [robot.ee_frame], com=False)
        peer = placo_arm(robot, name) if with_placo else None
    else:
        problem = LEGGED[name]
        log = record_legged(robot, legged_controller(robot, problem), problem, steps, problem.push_n)
        wbc_ctrl = legged_controller(robot, problem)
        floor = Floor(robot, [c.frame for c in wbc_ctrl.contacts] + [robot.base_frame], com=True)
        peer = (PlacoLegged(robot, example_robot_data_urdf(problem.urdf), wbc_ctrl, log.q[0], 1e7, False, 0.0, False)
                if with_placo else None)
    controllers = {"wbc": wbc_ctrl, "floor": floor, **({"placo": peer} if peer is not None else {})}
    times, _ = time_all(controllers, log, log.q[0], log.qd[0], passes)
    row: dict[str, Any] = {"robot": name, "nv": int(robot.nv), "steps": len(log.t), "passes": passes}
    for key, t in times.items():
        row[f"{key}_p50_us"] = float(np.median(t))
        row[f"{key}_p99_us"] = float(np.percentile(t, 99))
    row["wbc_over_floor_p50"] = row["wbc_p50_us"] / row["floor_p50_us"]
    if peer is not None:
        row["wbc_over_placo_p50"] = row["wbc_p50_us"] / row["placo_p50_us"]
        row["wbc_over_placo_p99"] = row["wbc_p99_us"] / row["placo_p99_us"]
        row["placo_failures"] = int(peer.failures)
    row["wbc_qp_failures"] = int(wbc_ctrl.qp_failures)
    row["wbc_paths"] = paths(wbc_ctrl, log)
    return row


def paths(controller: Any, log: Any) -> dict[str, float]:
    """The share of the recorded states on which each path of wbc's step ran (one untimed pass)."""
    controller.reset()
    controller.start(log.q[0], log.qd[0])
    seen: dict[str, int] = {}
    for q, v, t in zip(log.q, log.qd, log.t, strict=True):
        controller(q, v, float(t))
        seen[controller.last_path] = seen.get(controller.last_path, 0) + 1
    return {k: n / len(log.t) for k, n in sorted(seen.items())}


def figure(rows: list[dict[str, Any]], path: Path, caption: str) -> None:
    """p50 and p99 per step against nv: wbc, PlaCo, the floor; each point named by its robot."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 5.5))
    ax = fig.add_subplot()
    nv = np.array([r["nv"] for r in rows])
    styles = {"wbc": ("tab:blue", "o"), "placo": ("tab:orange", "s"), "floor": ("tab:gray", "^")}
    labels = {"wbc": "wbc QPController", "placo": "PlaCo DynamicsSolver", "floor": "dynamics floor (Pinocchio)"}
    for key, (colour, marker) in styles.items():
        have = [r for r in rows if f"{key}_p50_us" in r]
        if not have:
            continue
        x = np.array([r["nv"] for r in have])
        ax.plot(x, [r[f"{key}_p50_us"] for r in have], marker, color=colour, label=f"{labels[key]}, p50")
        ax.plot(x, [r[f"{key}_p99_us"] for r in have], marker, color=colour, mfc="none", label=f"{labels[key]}, p99")
    same_nv: dict[int, int] = {}
    for r in rows:  # robots of one nv (the Panda's and the xArm7's 7) labelled one under the other
        k = same_nv[r["nv"]] = same_nv.get(r["nv"], -1) + 1
        ax.annotate(r["robot"], (r["nv"], r["wbc_p50_us"]), textcoords="offset points", xytext=(5, -12 - 10 * k),
                    fontsize=8)
    ax.set_yscale("log")
    ax.set_xlim(0, max(nv) + 5)
    ax.set_xlabel("nv, degrees of freedom of the model [-]")
    ax.set_ylabel("time per control step [µs]")
    ax.set_title("Control step against robot size: wbc, PlaCo and the dynamics floor (p50 filled, p99 open)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(caption, 170)), fontsize=7)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=120)


def to_markdown(rows: list[dict[str, Any]], header: str) -> str:
    lines = [header, "", "| robot | nv | wbc p50 [µs] | wbc p99 [µs] | PlaCo p50 | PlaCo p99 | floor p50 | floor p99 "
             "| wbc / floor p50 | wbc / PlaCo p50 | wbc / PlaCo p99 |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: "
             "| ---: | ---: | ---: | ---: |"]

    def cell(r: dict[str, Any], key: str, fmt: str = ".1f") -> str:
        return format(r[key], fmt) if key in r else "—"

    for r in rows:
        lines.append(f"| {r['robot']} | {r['nv']} | {cell(r, 'wbc_p50_us')} | {cell(r, 'wbc_p99_us')} | "
                     f"{cell(r, 'placo_p50_us')} | {cell(r, 'placo_p99_us')} | {cell(r, 'floor_p50_us')} | "
                     f"{cell(r, 'floor_p99_us')} | {cell(r, 'wbc_over_floor_p50', '.2f')} | "
                     f"{cell(r, 'wbc_over_placo_p50', '.2f')} | {cell(r, 'wbc_over_placo_p99', '.2f')} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", choices=(*ARMS, *LEGGED), default=[*ARMS, *LEGGED],
                        help="the robots (default: all seven)")
    parser.add_argument("--steps", type=int, default=2000, help="recorded steps per robot (default: 2000)")
    parser.add_argument("--passes", type=int, default=2, help="timed passes over the states (default: 2)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for scaling.{json,md,png}")
    args = parser.parse_args(argv)
    if args.steps < 200 or args.passes < 1:
        parser.error("--steps must be at least 200 and --passes at least 1")
    from wbc.apps.bench import library_versions, machine_info

    with_placo = importlib.util.find_spec("placo") is not None
    if not with_placo:
        print("PlaCo is not installed (pip install 'wbc[peers]' in a venv of its own): its rows are left out",
              file=sys.stderr)
    rows = []
    for name in args.robots:
        print(f"{name}: recording {args.steps} steps, timing {args.passes} passes ...", file=sys.stderr)
        rows.append(measure(name, args.steps, args.passes, with_placo))
        r = rows[-1]
        print(f"  nv {r['nv']}: wbc p50 {r['wbc_p50_us']:.1f} µs, floor {r['floor_p50_us']:.1f} µs "
              f"(wbc / floor {r['wbc_over_floor_p50']:.2f})"
              + (f", PlaCo {r['placo_p50_us']:.1f} µs (wbc / PlaCo {r['wbc_over_placo_p50']:.2f})" if with_placo else ""),
              file=sys.stderr)
    machine, versions = machine_info(), library_versions()
    command = "python benchmarks/scaling_robots.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    header = (f"`{command.strip()}` — {machine['cpu']}, {machine['cores']} cores, load "
              f"{machine.get('load_average_1min')}; wbc {versions.get('wbc_commit')}, pinocchio {versions.get('pinocchio')}"
              + (f", placo {importlib.metadata.version('placo')}" if with_placo else "") + ".")
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"command": command.strip(), "machine": machine, "versions": versions, "rows": rows}
    (args.out / "scaling.json").write_text(json.dumps(result, indent=2) + "\n")
    md = to_markdown(rows, header)
    (args.out / "scaling.md").write_text(md)
    figure(rows, args.out / "scaling.png", header.replace("`", ""))
    print(md, end="")
    print(f"wrote {args.out / 'scaling.json'}, scaling.md, scaling.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
