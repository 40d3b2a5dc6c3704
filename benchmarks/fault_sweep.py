"""The largest value of each plant fault at which each legged scenario still passes (docs/faults.md).

One fault at a time, the others off. Per fault and scenario: the run at the
sweep's largest value; if it fails, a bisection between the last value that
passed (0, no fault) and the first that failed, ``--steps`` times. Runs one
simulation at a time; every run's row is appended to ``--out`` (JSON lines)
as it ends, so an interrupted sweep keeps what ran, and a rerun skips the
rows it finds there.

"Passes": the robot did not fall (base under half its height or tilted past
60 degrees), and a walk's mean forward speed over its steady steps is within
0.1 m/s of the command. QP failures (fallback steps) are reported beside it.

    python benchmarks/fault_sweep.py --out benchmarks/results/faults/rows.jsonl --table docs/faults-table.md
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from wbc.apps.faults import Faults

#: The scenarios: name -> (robot, kind, settings).
SCENARIOS: dict[str, dict[str, Any]] = {
    "go2-stand-push": {"robot": "go2", "kind": "balance", "duration": 3.0, "push_force": 100.0,
                       "push_duration": 0.1, "push_start": 1.0},
    "go2-trot-0.5": {"robot": "go2", "kind": "walk", "duration": 5.0, "speed": 0.5},
    "g1-stand-push": {"robot": "g1", "kind": "balance", "duration": 3.0, "push_force": 60.0,
                      "push_duration": 0.1, "push_start": 1.0},
    "g1-walk-0.3": {"robot": "g1", "kind": "walk", "duration": 5.0, "speed": 0.3},
}

#: The faults: name -> (unit, largest value swept, integer?, the Faults of a value).
FAULTS: dict[str, tuple[str, float, bool, Any]] = {
    "encoder_noise": ("rad (and 10x in rad/s)", 0.05, False, lambda s: Faults(encoder_noise=(s, 10.0 * s))),
    "base_noise": ("rad (and 10x in rad/s, m/s)", 0.1, False, lambda s: Faults(base_noise=(s, 10.0 * s, 10.0 * s))),
    "base_delay": ("steps of 1 ms", 40, True, lambda s: Faults(base_delay=int(s))),
    "control_delay": ("steps of 1 ms", 40, True, lambda s: Faults(control_delay=int(s))),
    "torque_gain_loss": ("1 - gain", 0.8, False, lambda s: Faults(torque_gain=1.0 - s)),
    "motor_tau": ("s", 0.05, False, lambda s: Faults(motor_tau=s)),
    "payload": ("kg on the base's origin", 30.0, False, lambda s: Faults(payload=s)),
    "floor_mu_loss": ("0.6 - floor mu", 0.55, False, lambda s: Faults(floor_mu=0.6 - s)),
}

#: The issue's combined cases: name -> (scenario, faults): encoder noise 0.01 rad / 0.1 rad/s, a 2 ms control
#: delay, and for the trot a 2 kg payload the model does not know and the estimated base state.
COMBINED: dict[str, tuple[str, Faults]] = {
    "go2 trot 0.5 m/s: noise, 2 ms delay, 2 kg, estimator": (
        "go2-trot-0.5", Faults(encoder_noise=(0.01, 0.1), control_delay=2, payload=2.0, estimator=True)),
    "g1 stand 60 N x 0.1 s: noise, 2 ms delay": ("g1-stand-push", Faults(encoder_noise=(0.01, 0.1), control_delay=2)),
    "g1 stand 60 N x 0.1 s: noise, 2 ms delay, estimator": (
        "g1-stand-push", Faults(encoder_noise=(0.01, 0.1), control_delay=2, estimator=True)),
}

#: A walk's mean forward speed must be within this of the command [m/s].
SPEED_TOLERANCE = 0.1


def run(scenario: str, faults: Faults | None) -> dict[str, Any]:
    """One run of ``scenario`` with ``faults``; its figures and whether it passed."""
    s = SCENARIOS[scenario]
    if s["kind"] == "balance":
        from wbc.apps.balance import Scenario, run as balance_run

        figures, _ = balance_run(Scenario(robot=s["robot"], duration=s["duration"], push_force=s["push_force"],
                                          push_duration=s["push_duration"], push_start=s["push_start"],
                                          faults=faults))
        passed = not figures["fell"]
    elif s["robot"] == "go2":
        from wbc.apps.walk import Scenario as WalkScenario, run as walk_run

        figures, _ = walk_run(WalkScenario(robot="go2", gait="trot", speed=(s["speed"], 0.0), duration=s["duration"],
                                           faults=faults))
        passed = not figures["fell"] and abs(figures["mean_speed_mps"][0] - s["speed"]) <= SPEED_TOLERANCE
    else:
        from wbc.apps.biped_walk import BipedScenario, run as biped_run

        figures, _, _ = biped_run(BipedScenario(speed=(s["speed"], 0.0), duration=s["duration"], faults=faults))
        passed = not figures["fell"] and abs(figures["mean_speed_mps"][0] - s["speed"]) <= SPEED_TOLERANCE
    return {"passed": bool(passed), "fell": bool(figures["fell"]), "qp_failures": int(figures["qp_failures"]),
            "mean_speed_mps": figures.get("mean_speed_mps"), "max_abs_tau_nm": figures["max_abs_tau_nm"],
            "estimate_velocity_err_rms_mps": figures.get("estimate_velocity_err_rms_mps")}


def combined(out: Path) -> list[dict[str, Any]]:
    """The :data:`COMBINED` runs, one at a time, each row appended to ``out``."""
    rows = []
    out.parent.mkdir(parents=True, exist_ok=True)
    for name, (scenario, faults) in COMBINED.items():
        begin = time.perf_counter()
        row = {"case": name, "scenario": scenario, "faults": faults.as_dict(), **run(scenario, faults),
               "wall_s": time.perf_counter() - begin}
        with out.open("a", encoding="utf-8") as stream:
            stream.write(json.dumps(row) + "\n")
        print(f"{name}: {'pass' if row['passed'] else 'FAIL'} ({row['wall_s']:.0f} s)", file=sys.stderr, flush=True)
        rows.append(row)
    return rows


def sweep(scenarios: list[str], faults: list[str], steps: int, out: Path) -> list[dict[str, Any]]:
    """Every row of the sweep (those already in ``out`` read back, not run again)."""
    rows: list[dict[str, Any]] = []
    if out.exists():
        rows = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines() if line.strip()]
    done = {(r["scenario"], r["fault"], r["value"]): r for r in rows}
    out.parent.mkdir(parents=True, exist_ok=True)

    def trial(scenario: str, fault: str, value: float) -> bool:
        key = (scenario, fault, value)
        if key not in done:
            begin = time.perf_counter()
            faults_of = FAULTS[fault][3] if fault != "none" else (lambda _: None)
            row = {"scenario": scenario, "fault": fault, "value": value,
                   **run(scenario, faults_of(value)), "wall_s": time.perf_counter() - begin}
            with out.open("a", encoding="utf-8") as stream:
                stream.write(json.dumps(row) + "\n")
            done[key] = row
            rows.append(row)
            print(f"{scenario:16s} {fault:18s} {value:8.4g}: {'pass' if row['passed'] else 'FAIL'} "
                  f"({row['wall_s']:.0f} s)", file=sys.stderr, flush=True)
        return bool(done[key]["passed"])

    for scenario in scenarios:
        if not trial(scenario, "none", 0.0):
            print(f"{scenario}: fails with no fault; its faults are not swept", file=sys.stderr)
            continue
        for fault in faults:
            _, top, integral, _ = FAULTS[fault]
            if trial(scenario, fault, float(top)):
                continue
            good, bad = 0.0, float(top)
            for _ in range(steps):
                mid = (good + bad) / 2.0
                if integral:
                    mid = float(round(mid))
                    if mid in (good, bad):
                        break
                if trial(scenario, fault, mid):
                    good = mid
                else:
                    bad = mid
    return rows


def largest(rows: list[dict[str, Any]], scenario: str, fault: str) -> str:
    """The table's cell: the largest value that passed below the smallest that failed (``>= top`` if none failed).

    The fallback steps (QP failures) of the run at that value follow in brackets when there were any.
    """
    mine = [r for r in rows if r["scenario"] == scenario and r["fault"] == fault]
    if not mine:
        return "not run"
    failed = [r["value"] for r in mine if not r["passed"]]
    below = [r for r in mine if r["passed"] and (not failed or r["value"] < min(failed))]
    best = max(below, key=lambda r: r["value"], default=None)
    value = 0.0 if best is None else best["value"]
    text = f">= {value:g}" if not failed else f"{value:g} (fails at {min(failed):g})"
    if best is not None and best["qp_failures"]:
        text += f" [{best['qp_failures']} QP failures]"
    return text


def table(rows: list[dict[str, Any]], scenarios: list[str], faults: list[str]) -> str:
    """The Markdown table: a row per fault, a column per scenario."""
    lines = ["| fault (unit) | " + " | ".join(scenarios) + " |", "| --- |" + " --- |" * len(scenarios)]
    for fault in faults:
        unit = FAULTS[fault][0]
        lines.append(f"| {fault} ({unit}) | " + " | ".join(largest(rows, s, fault) for s in scenarios) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--faults", nargs="+", default=list(FAULTS), choices=list(FAULTS))
    parser.add_argument("--steps", type=int, default=3, help="bisection steps after a failing top (default: 3)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/faults/rows.jsonl"))
    parser.add_argument("--table", type=Path, default=None, help="write the Markdown table there too")
    parser.add_argument("--combined", type=Path, default=None, metavar="OUT.jsonl",
                        help="run the issue's combined cases instead (COMBINED), rows to OUT.jsonl")
    args = parser.parse_args(argv)
    if args.combined is not None:
        for row in combined(args.combined):
            print(json.dumps(row))
        return 0
    try:
        rows = sweep(args.scenarios, args.faults, args.steps, args.out)
    except KeyboardInterrupt:
        print("interrupted: the rows finished are in " + str(args.out), file=sys.stderr)
        rows = [json.loads(line) for line in args.out.read_text(encoding="utf-8").splitlines() if line.strip()]
    text = table(rows, list(SCENARIOS), args.faults)
    print(text)
    if args.table is not None:
        args.table.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
