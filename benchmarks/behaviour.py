"""Record, or compare against a record, what the shipped commands print and the torques the shipped stacks give.

A refactor that claims "behaviour unchanged" runs this on the tree before and after::

    python benchmarks/behaviour.py record OUT_DIR          # JSON of each command + torque digests
    python benchmarks/behaviour.py compare OLD_DIR NEW_DIR # every number within 1e-6 relative

``record`` runs short versions of ``wbc push``, ``wbc balance`` (Go2 and G1, pushed, each task
variant), ``wbc wipe``, ``wbc soak`` and ``wbc walk`` (Go2 and G1) with ``--json``, and the torques
of every registry stack on fixed states. Timing keys (``*_us*``, ``*_s`` wall times, ``*time*``)
are skipped in the comparison: they are measurements of the machine, not of the controller.
Run it with the tree to test first on ``sys.path`` (from that tree's root, or ``PYTHONPATH``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

COMMANDS: dict[str, list[str]] = {
    "push-osc": ["push", "--controller", "osc", "--json"],
    "push-impedance": ["push", "--controller", "impedance", "--json"],
    "balance-go2": ["balance", "--robot", "go2", "--duration", "2", "--push-force", "60", "--json"],
    "balance-g1": ["balance", "--robot", "g1", "--duration", "2", "--push-force", "60", "--json"],
    "balance-g1-reach": ["balance", "--robot", "g1", "--duration", "1.5", "--task", "reach", "--json"],
    "balance-go2-momentum": ["balance", "--robot", "go2", "--duration", "1.5", "--task", "momentum",
                             "--push-force", "40", "--json"],
    "wipe": ["wipe", "--json"],
    "soak": ["soak", "--duration", "5", "--seed", "1", "--json"],
    "walk-go2": ["walk", "--robot", "go2", "--gait", "trot", "--speed", "0.5", "0", "--duration", "3", "--json"],
    "walk-g1": ["walk", "--robot", "g1", "--speed", "0.3", "0", "--duration", "4", "--json"],
}

#: Keys that measure the machine (times), not the controller.
TIMING_MARKERS = ("_us", "time", "wall", "elapsed", "seconds_per", "rate_hz")


def _is_timing(key: str) -> bool:
    return any(marker in key for marker in TIMING_MARKERS)


def _torque_digest() -> dict[str, list[float]]:
    """The first torques of every registry stack on six fixed random states (four steps each)."""
    import numpy as np

    import wbc
    from wbc import stacks

    out: dict[str, list[float]] = {}
    rng = np.random.default_rng(7)
    for name in stacks.names():
        entry = stacks.entry(name)
        robot = wbc.go2() if getattr(entry, "robot", None) == "go2" else (
            wbc.g1() if getattr(entry, "robot", None) == "g1" else wbc.panda())
        ctl = stacks.controller(name, robot)
        home = robot.home if not robot.floating else wbc.robots.legged.stance(robot)
        taus: list[float] = []
        for k in range(3):
            q = home.copy()
            v = 0.05 * rng.standard_normal(robot.nv)
            if not robot.floating:
                q = q + 0.1 * rng.standard_normal(robot.nq)
            ctl.reset()
            ctl.start(q, v)
            for i in range(4):
                taus.extend(float(x) for x in ctl(q, v, (k * 4 + i) * robot.dt))
        out[name] = taus
    return out


def record(folder: Path, only: list[str] | None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    source = os.path.join(os.getcwd(), "src")  # the tree's package (src layout), else the tree itself
    env = dict(os.environ, PYTHONPATH=(source if os.path.isdir(source) else os.getcwd()) + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    for name, args in COMMANDS.items():
        if only and name not in only:
            continue
        cli = "import sys; from wbc.apps.cli import main; sys.exit(main())"
        run = subprocess.run([sys.executable, "-c", cli, *args], capture_output=True, text=True, env=env, check=False)
        if run.returncode != 0:
            print(f"{name}: exit {run.returncode}\n{run.stderr[-2000:]}", file=sys.stderr)
            (folder / f"{name}.json").write_text(json.dumps({"exit": run.returncode}))
            continue
        (folder / f"{name}.json").write_text(run.stdout)
        print(f"{name}: recorded", file=sys.stderr)
    if not only or "torques" in only:
        (folder / "torques.json").write_text(json.dumps(_torque_digest()))
        print("torques: recorded", file=sys.stderr)


def _compare(a: object, b: object, path: str, tolerance: float, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if _is_timing(key):
                continue
            if key not in a or key not in b:
                out.append(f"{path}.{key}: only in {'new' if key not in a else 'old'}")
                continue
            _compare(a[key], b[key], f"{path}.{key}", tolerance, out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} -> {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{path}[{i}]", tolerance, out)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if math.isnan(a) and math.isnan(b):
            return
        if abs(a - b) > tolerance * max(abs(a), abs(b), 1e-9):
            out.append(f"{path}: {a!r} -> {b!r}")
    elif a != b:
        out.append(f"{path}: {a!r} -> {b!r}")


def compare(old: Path, new: Path, tolerance: float) -> int:
    moved = 0
    for file in sorted(old.glob("*.json")):
        other = new / file.name
        if not other.exists():
            print(f"{file.stem}: missing in {new}")
            moved += 1
            continue
        differences: list[str] = []
        _compare(json.loads(file.read_text()), json.loads(other.read_text()), file.stem, tolerance, differences)
        print(f"{file.stem}: {'same' if not differences else f'{len(differences)} moved'}")
        for line in differences[:20]:
            print("   ", line)
        moved += bool(differences)
    return 1 if moved else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="run the commands and keep their JSON")
    rec.add_argument("folder", type=Path)
    rec.add_argument("--only", nargs="+", choices=[*COMMANDS, "torques"], help="record only these")
    cmp = sub.add_parser("compare", help="compare two records")
    cmp.add_argument("old", type=Path)
    cmp.add_argument("new", type=Path)
    cmp.add_argument("--tolerance", type=float, default=1e-6, help="relative (default: 1e-6)")
    args = parser.parse_args()
    if args.command == "record":
        record(args.folder, args.only)
        return 0
    return compare(args.old, args.new, args.tolerance)


if __name__ == "__main__":
    sys.exit(main())
