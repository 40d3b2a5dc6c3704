"""``wbc balance --step-recovery``: the G1 stands and steps when pushed past its soles (:mod:`wbc.apps.step_recovery`)."""

from __future__ import annotations

import json
import sys
from typing import Any

from wbc.apps.cli._common import json_safe


def cmd_step_recovery(args: Any, direction: Any) -> int:
    """``wbc balance --step-recovery`` (one run, or ``--sweep``)."""
    import numpy as np

    from wbc.apps.balance import Scenario, lip_impulse_bound, load
    from wbc.apps.step_recovery import (SWEEP_DIRECTIONS, largest_survived, run_stepping, sweep_stepping,
                                        write_stepping_sweep)
    from wbc.exceptions import TaskDefinitionError

    def fail(message: str) -> int:
        print(f"wbc balance: error: {message}", file=sys.stderr)
        return 2

    if args.robot == "go2" and args.sweep is not None:
        return fail("--sweep with --step-recovery is the G1's: the Go2's recovery runs one push at a time")
    for option, value in (("--task", args.task), ("--log", args.log), ("--figure", args.figure),
                          ("--push-body", args.push_body)):
        if value is not None:
            return fail(f"{option} is not available with --step-recovery")
    if args.sweep is not None:
        rows = sweep_stepping(list(args.sweep_forces), list(args.sweep_durations), args.duration, args.push_start)
        paths = write_stepping_sweep(rows, args.sweep)
        robot = load("g1")
        summary = {name: {"lip_impulse_bound_ns": lip_impulse_bound(robot, np.array(d))[0],
                          "largest_survived_standing_ns": largest_survived(rows, name, False),
                          "largest_survived_stepping_ns": largest_survived(rows, name, True)}
                   for name, d in SWEEP_DIRECTIONS.items()}
        if args.json:
            print(json.dumps(json_safe({"directions": summary, "rows": rows}), allow_nan=False))
        else:
            for name, figures in summary.items():
                print(f"  {name:9s} " + ", ".join(f"{k} {v:.1f}" for k, v in figures.items()))
        print(f"wrote {paths[0]} and {paths[1]}", file=sys.stderr)
        return 0
    scenario = Scenario(robot=args.robot, duration=args.duration, push_force=args.push_force,
                        push_direction=tuple(float(x) for x in direction), push_start=args.push_start,
                        push_duration=args.push_duration)
    try:
        if args.robot == "go2":
            from wbc.apps.go2_step_recovery import run_go2_stepping

            figures, _ = run_go2_stepping(scenario, video=args.video, fps=args.video_fps)
        else:
            figures, _ = run_stepping(scenario, video=args.video, fps=args.video_fps)
    except TaskDefinitionError as error:
        return fail(str(error))
    if args.json:
        print(json.dumps(json_safe(figures), allow_nan=False))
        return 0
    for key, value in figures.items():
        print(f"  {key:26s} {value}")
    return 0
