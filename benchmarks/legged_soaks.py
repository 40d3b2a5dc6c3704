"""The legged soaks of the reliability issue: ``wbc soak --robot go2 --gait trot`` and ``--robot g1 --gait walk``
over seeds, each run's JSON and figure kept, and one table of them all.

    python benchmarks/legged_soaks.py --out DIR                       # seeds 0-9, 300 s, both robots, 2 at a time
    python benchmarks/legged_soaks.py --out DIR --robots go2 --seeds 0 1 --duration 60
    python benchmarks/legged_soaks.py --out DIR --table               # the table of the runs in DIR, nothing run

Each run is its own process (``wbc soak ... --json --figure DIR/ROBOT-GAIT-seedN.png``), its JSON in
``DIR/ROBOT-GAIT-seedN.json`` and its stderr beside it (``.err``); a run whose JSON is there is not run
again, so an interrupted sweep goes on where it stopped. The table (``DIR/table.md``, also printed) gives
per run the checks the issue asks of every seed: NaN steps, torque over its limit, the friction ratio, the
least normal force, the QP failures and their rungs, the pushes, the falls and those within the
envelope, the largest push survived, and the first failure.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

GAITS = {"go2": "trot", "g1": "walk"}


def run_name(robot: str, seed: int) -> str:
    return f"{robot}-{GAITS[robot]}-seed{seed}"


def run_one(out: Path, robot: str, seed: int, duration: float, nice: int) -> str:
    """Run one soak unless its JSON is there; return a line saying what happened."""
    name = run_name(robot, seed)
    target = out / f"{name}.json"
    if target.exists():
        return f"{name}: kept"
    command = [sys.executable, "-m", "wbc.apps.cli", "soak", "--robot", robot, "--gait", GAITS[robot],
               "--duration", f"{duration:g}", "--seed", str(seed), "--json", "--figure", str(out / f"{name}.png")]
    if nice:
        command = ["nice", "-n", str(nice), *command]
    start = time.monotonic()
    with open(out / f"{name}.err", "w", encoding="utf-8") as err:
        done = subprocess.run(command, stdout=subprocess.PIPE, stderr=err, text=True, check=False)
    wall = time.monotonic() - start
    if done.returncode != 0:
        return f"{name}: exit {done.returncode} after {wall:.0f} s (see {name}.err)"
    figures = json.loads(done.stdout)
    figures["wall_s"] = wall
    target.write_text(json.dumps(figures, indent=1))
    return f"{name}: {wall:.0f} s wall"


def _number(value: float | None) -> str:
    return "none" if value is None else f"{value:.3g}"


def table(out: Path) -> str:
    """The markdown table of every soak JSON in ``out``."""
    head = ("| run | simulated [s] | NaN steps | torque over [N·m] | friction ratio - 1 | min normal [N] | "
            "QP failures (rungs) | pushes (in swing) | falls (in envelope) | largest survived [N·s] | "
            "joint over range [rad] | first failure |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for path in sorted(out.glob("*-seed*.json"), key=lambda p: (p.name.split("-seed")[0],
                                                                 int(p.stem.split("seed")[1]))):
        f = json.loads(path.read_text())
        rungs = ", ".join(f"{k} {v}" for k, v in sorted((f.get("fallbacks") or {}).items()) if v) or "none"
        first = f.get("first_failure")
        first_text = "none" if not first else f"{first.get('check')} at {first.get('t', float('nan')):.3f} s"
        lines.append(
            f"| {path.stem} | {f.get('simulated_s')} | {f['nan_steps']} | "
            f"{f['max_tau_over_limit_nm']:.3g} | {f['max_friction_ratio'] - 1.0:.2g} | "
            f"{f['min_normal_force_n']:.3g} | {f['qp_failures']} ({rungs}) | "
            f"{f['pushes']} ({f.get('pushes_during_swing', '?')}) | {f['falls']} ({f['falls_within_envelope']}) | "
            f"{_number(f['largest_push_survived_ns'])} | {f['max_joint_over_range_rad']:.3g} | {first_text} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the runs' JSON, figures and table")
    parser.add_argument("--robots", nargs="+", choices=sorted(GAITS), default=["go2", "g1"])
    parser.add_argument("--seeds", nargs="+", type=int, default=list(range(10)))
    parser.add_argument("--duration", type=float, default=300.0, help="simulated time of each run [s]")
    parser.add_argument("--jobs", type=int, default=2, help="runs at once")
    parser.add_argument("--nice", type=int, default=0, help="run each soak under nice -n N")
    parser.add_argument("--table", action="store_true", help="only write the table of the runs in --out")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.table:
        todo = [(robot, seed) for seed in args.seeds for robot in args.robots]
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            for line in pool.map(lambda job: run_one(args.out, *job, args.duration, args.nice), todo):
                print(line, flush=True)
    text = table(args.out)
    (args.out / "table.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
