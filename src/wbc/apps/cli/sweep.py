"""``wbc sweep``: the push scenario over a grid of stiffnesses, dampings and pushes, in parallel."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wbc.apps.cli._common import add_robot_options, integer, json_safe, nonnegative, robot_from_args

if TYPE_CHECKING:
    import argparse

RANGE_HELP = "a number or START:STOP:POINTS (ends included; add :log for geometric spacing)"


def add_parser(sub: Any) -> None:
    """Add ``wbc sweep`` to the subcommands."""
    from wbc.apps.sweep import PUSH_POINTS
    from wbc.stacks import names

    CONTROLLERS = names("push")  # noqa: N806 - the registry's push controllers

    p = sub.add_parser(
        "sweep",
        help="run the push scenario over a grid of Kp (and damping, push force, push length) in parallel",
        description="Run the lab's push scenario at every point of a grid, in local processes or on a Ray "
        "cluster; write sweep.csv (one row per point, failures included) and sweep.png (displacement "
        "against the spring's F/Kp, commanded force and tracking error, against Kp) into --out.",
    )
    p.add_argument("--stiffness", "--kp", dest="kp", default="100:3000:25",
                   help=f"the Cartesian stiffness [N/m] (--kp, its older name, still works): {RANGE_HELP} (default: 100:3000:25)")
    p.add_argument("--damping-ratio", default="1", help=f"damping ratio ζ: {RANGE_HELP} (default: 1)")
    p.add_argument("--push-force", default="30", help=f"push along +x [N]: {RANGE_HELP} (default: 30)")
    p.add_argument("--push-duration", default="1", help=f"push length [s]: {RANGE_HELP} (default: 1)")
    p.add_argument("--push-start", type=nonnegative, default=3.0, help="push start [s]; each run ends with "
                   "its push (default: 3)")
    p.add_argument("--push-at", choices=PUSH_POINTS, default="com", help="where the push acts on the hand: "
                   "its centre of mass (the lab's) or the flange, the controlled point (default: com)")
    p.add_argument("--controller", nargs="+", default=["jt"], choices=CONTROLLERS, metavar="NAME",
                   help=f"one or more of {', '.join(CONTROLLERS)} (default: jt)")
    p.add_argument("--solver", default="proxsuite", help="QP solver for impedance/osc (default: proxsuite)")
    add_robot_options(p)
    p.add_argument("--out", default="sweep", help="output folder for sweep.csv and sweep.png (default: sweep)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace sweep.csv and sweep.png in --out; without it an earlier sweep there is kept "
                   "and this one is written to sweep-2.csv and sweep-2.png (or the next free number)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local processes, or a Ray cluster (pip install 'wbc[ray]') (default: local)")
    p.add_argument("--address", help="Ray cluster address (auto, ray://HOST:10001); default a local Ray instance")
    p.add_argument("--workers", type=integer(1), help="local processes, or a local Ray instance's CPUs "
                   "(default: the machine's CPU count)")
    p.add_argument("--json", action="store_true", help="print one JSON object (summary and rows) on stdout")
    p.set_defaults(func=cmd_sweep)


def output_paths(out: Path, overwrite: bool = False) -> tuple[Path, Path]:
    """The files a sweep writes into ``out``, keeping an earlier sweep's.

    ``sweep.csv`` and ``sweep.png``; if either is there already and not
    ``overwrite``, ``sweep-N.csv`` and ``sweep-N.png`` with the first N >= 2
    free for both.
    """
    stem, n = "sweep", 1
    while not overwrite and ((out / f"{stem}.csv").exists() or (out / f"{stem}.png").exists()):
        n += 1
        stem = f"sweep-{n}"
    return out / f"{stem}.csv", out / f"{stem}.png"


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run ``wbc sweep``; exit 0 if every point ran, 1 if some failed (their rows say why)."""
    from wbc.solvers.registry import check_solver
    from wbc.apps.sweep import Progress, SweepError, grid, parse_range, plot, run_sweep, summary, write_csv

    kp = parse_range("--stiffness/--kp", args.kp, minimum=0.0, strict=True)
    zeta = parse_range("--damping-ratio", args.damping_ratio, minimum=0.0)
    force = parse_range("--push-force", args.push_force)
    length = parse_range("--push-duration", args.push_duration, minimum=0.0, strict=True)
    if any(c in ("impedance", "osc") for c in args.controller):
        check_solver(args.solver)
    if args.address is not None and args.backend != "ray":
        msg = "--address is for --backend ray"
        raise SweepError(msg)
    from wbc.apps.checks import check_output_folder

    check_output_folder("--out", args.out)
    robot_from_args(args)  # an unknown robot or frame fails here, not in every point
    points = grid(kp, zeta, force, length, args.controller, args.push_start, args.push_at, args.solver,
                  args.robot, args.ee_frame)
    from wbc.apps.cli._common import INTERRUPTED, interruptible
    from wbc.apps.runner import StopRequest

    progress = Progress(len(points), sys.stderr)
    stop = StopRequest()
    with interruptible(stop.request):  # Ctrl-C: the points under way finish, no other starts
        rows = run_sweep(points, args.backend, args.workers, args.address, on_row=progress.update,
                         stop=lambda: stop.requested)
    if stop.requested and not rows:
        print(f"wbc sweep: interrupted before the first of {len(points)} points finished; nothing written",
              file=sys.stderr)
        return INTERRUPTED
    csv_path, png_path = output_paths(Path(args.out), args.overwrite)
    csv_path = write_csv(rows, csv_path)
    png_path = plot(rows, png_path)
    counts = summary(rows)
    of = f" of {len(points)}, interrupted" if stop.requested else ""
    if args.json:
        report = {**counts, "csv": str(csv_path), "figure": str(png_path), "rows": rows}
        if stop.requested:
            report["interrupted"] = True
            report["planned_points"] = len(points)
        print(json.dumps(json_safe(report), allow_nan=False))
    else:
        print(f"{counts['points']} points{of}, {counts['failed']} failed; wrote {csv_path} and {png_path}")
        print(f"{'controller':>15} {'Kp':>8} {'ζ':>5} {'F':>6} {'T':>5}  {'F/Kp':>8} {'static':>8} "
              f"{'peak':>8} {'err':>7}  [N/m, -, N, s, mm]")
        for row in rows:
            if row["error"]:
                print(f"{row['controller']:>15} {row['kp']:8.1f} {row['damping_ratio']:5.2f} "
                      f"{row['push_force']:6.1f} {row['push_duration']:5.2f}  failed: {row['error']}")
                continue
            print(f"{row['controller']:>15} {row['kp']:8.1f} {row['damping_ratio']:5.2f} "
                  f"{row['push_force']:6.1f} {row['push_duration']:5.2f}  {1e3 * row['static_pred_m']:8.2f} "
                  f"{1e3 * row['static_disp_m']:8.2f} {1e3 * row['push_peak_disp_m']:8.2f} "
                  f"{1e3 * row['mean_err_m']:7.2f}")
    if stop.requested:
        print(f"wbc sweep: interrupted after {counts['points']} of {len(points)} points "
              f"({counts['failed']} failed); wrote {csv_path} and {png_path}", file=sys.stderr)
        return INTERRUPTED
    if counts["failed"]:
        print(f"wbc sweep: {counts['failed']} of {counts['points']} points failed; first: {counts['first_error']}",
              file=sys.stderr)
        return 1
    return 0
