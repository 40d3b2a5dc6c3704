"""``wbc walk``: the Go2 walks on a velocity command on the contact QP in MuJoCo, and reports (:mod:`wbc.apps.walk`)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from wbc.apps.cli._common import finite, json_safe, nonnegative, positive
from wbc.exceptions import WbcError

GAIT_NAMES = ["stand", "trot", "walk", "pace", "bound"]


def add_parser(sub: Any) -> None:
    """Register ``wbc walk``."""
    p = sub.add_parser(
        "walk",
        help="the Go2 walks (trots) on a velocity command with the contact QP in MuJoCo; report the figures",
        description="Walk a quadruped with the one whole-body contact QP: a gait schedule, contact events from "
        "MuJoCo's measured foot forces, Raibert footholds, swing-foot tasks and force ramps at lift-off.",
    )
    p.add_argument("--robot", default="go2", choices=["go2", "g1"],
                   help="the robot (default: go2); the g1 walks on a DCM plan over footsteps (--gait walk)")
    p.add_argument("--gait", default=None,
                   help=f"one of {', '.join(GAIT_NAMES)} (default: trot; the g1's: walk). Measured: the trot, the walk and the pace "
                   "(0.24 s cycle) hold; the bound falls at its first swing (on the rear feet alone the QP keeps "
                   "the trunk level by giving up its height: it needs a pitch plan, which this layer does not make)")
    p.add_argument("--speed", type=finite, nargs=2, default=[0.0, 0.0], metavar=("VX", "VY"),
                   help="forward and leftward speed in the heading frame [m/s] (default: 0 0)")
    p.add_argument("--yaw-rate", type=finite, default=0.0, metavar="W", help="yaw rate [rad/s] (default: 0)")
    p.add_argument("--duration", type=positive, default=10.0, metavar="S", help="simulated time [s] (default: 10)")
    p.add_argument("--push-force", type=nonnegative, default=0.0, metavar="N", help="push on the base [N] (default: 0)")
    p.add_argument("--push-start", type=nonnegative, default=2.0, metavar="S", help="start of the push [s] (default: 2)")
    p.add_argument("--push-duration", type=nonnegative, default=0.1, metavar="S", help="length of the push [s]")
    p.add_argument("--push-direction", type=finite, nargs=3, default=[0.0, 1.0, 0.0], metavar=("X", "Y", "Z"),
                   help="direction of the push in the world (default: 0 1 0)")
    p.add_argument("--command", metavar="FILE", default=None,
                   help="CSV rows time, vx, vy, yaw_rate, gait: the command from each row's time on")
    p.add_argument("--footsteps", metavar="FILE", default=None,
                   help="the G1 only: CSV side,x,y,yaw of the soles to step on (the starting stance's frame)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument("--log", metavar="FILE.npz", help="write the run's per-step log (numpy .npz)")
    p.add_argument("--video", metavar="FILE.mp4", help="render the run offscreen to a video")
    p.add_argument("--figure", metavar="FILE.png", help="the gait diagram (planned against measured) and the speeds")
    from wbc.apps.cli.faults import add_fault_options

    add_fault_options(p)
    p.set_defaults(func=cmd_walk)


def _fail(message: str) -> int:
    print(f"wbc walk: error: {message}", file=sys.stderr)
    return 2


def cmd_walk(args: argparse.Namespace) -> int:
    """Run ``wbc walk``."""
    import numpy as np

    from wbc.apps.checks import check_output
    from wbc.apps.walk import MAX_VX, MAX_VY, MAX_YAW_RATE, Scenario, read_commands, run

    if args.gait is None:
        args.gait = "walk" if args.robot == "g1" else "trot"
    if args.gait not in GAIT_NAMES:
        return _fail(f"--gait must be one of {', '.join(GAIT_NAMES)}, got {args.gait!r}")

    def outside(vx: float, vy: float, wz: float) -> str:
        if abs(vx) > MAX_VX or abs(vy) > MAX_VY or abs(wz) > MAX_YAW_RATE:
            return (f"(vx {vx:g}, vy {vy:g} m/s, yaw rate {wz:g} rad/s) is outside the measured envelope "
                    f"|vx| <= {MAX_VX:g}, |vy| <= {MAX_VY:g} m/s, |yaw rate| <= {MAX_YAW_RATE:g} rad/s")
        return ""

    reason = outside(args.speed[0], args.speed[1], args.yaw_rate)
    if reason:
        return _fail(f"--speed/--yaw-rate {reason}")
    direction = np.array(args.push_direction, dtype=float)
    if args.push_force > 0.0 and not np.linalg.norm(direction) > 0.0:
        return _fail("--push-direction must be a non-zero vector when --push-force is given")
    for option, value, ends in (("--log", args.log, (".npz",)), ("--figure", args.figure, (".png", ".svg", ".pdf")),
                                ("--video", args.video, (".mp4", ".gif"))):
        if value is not None and not str(value).endswith(ends):
            return _fail(f"{option} must name a {' or '.join(ends)} file, got {value!r}")
    commands: tuple[Any, ...] = ()
    try:
        for option, value in (("--log", args.log), ("--figure", args.figure), ("--video", args.video)):
            check_output(option, value)
        if args.command is not None:
            commands = read_commands(args.command)
    except (WbcError, OSError) as error:
        return _fail(str(error))
    for row in commands:
        reason = outside(row[1], row[2], row[3])
        if reason:
            return _fail(f"--command: the row at {row[0]:g} s {reason}")
    from wbc.apps.cli.faults import faults_from_args

    try:
        faults = faults_from_args(args)
    except WbcError as error:
        return _fail(str(error))
    if args.robot == "g1":
        return _walk_biped(args, direction, faults)
    if args.footsteps is not None:
        return _fail("--footsteps is for the biped: give --robot g1")
    scenario = Scenario(robot=args.robot, gait=args.gait, speed=(args.speed[0], args.speed[1]), yaw_rate=args.yaw_rate,
                        duration=args.duration, push_force=args.push_force, push_start=args.push_start,
                        push_duration=args.push_duration, push_direction=tuple(float(x) for x in direction),
                        commands=commands, faults=faults)
    figures, _ = run(scenario, log=args.log, figure=args.figure, video=args.video)
    if args.json:
        print(json.dumps(json_safe(figures), allow_nan=False))
        return 0
    for key, value in figures.items():
        print(f"  {key:26s} {value}")
    return 0


def _walk_biped(args: argparse.Namespace, direction: Any, faults: Any = None) -> int:
    """``wbc walk --robot g1``: the biped walker (:mod:`wbc.apps.biped_walk`)."""
    from wbc.apps.biped_walk import MAX_YAW_RATE_G1, BipedScenario, run

    if args.gait != "walk":
        return _fail(f"--gait for the g1 must be walk (a biped walk; --speed 0 0 steps in place), got {args.gait!r}")
    if args.command is not None:
        return _fail("--command is the Go2's: the g1 walks on --speed, --yaw-rate or --footsteps")
    if abs(args.yaw_rate) > MAX_YAW_RATE_G1:
        return _fail(f"--yaw-rate for the g1 must be within +-{MAX_YAW_RATE_G1:g} rad/s (its steps' yaw limit), "
                     f"got {args.yaw_rate:g}")
    speed = (args.speed[0], args.speed[1])
    scenario = BipedScenario(speed=speed, yaw_rate=args.yaw_rate, duration=args.duration, footsteps=args.footsteps,
                             push_force=args.push_force, push_start=args.push_start,
                             push_duration=args.push_duration, push_direction=tuple(float(x) for x in direction),
                             faults=faults)
    try:
        figures, _, _ = run(scenario, log=args.log, figure=args.figure, video=args.video)
    except (WbcError, OSError) as error:
        return _fail(str(error))
    if args.json:
        print(json.dumps(json_safe(figures), allow_nan=False))
        return 0
    for key, value in figures.items():
        print(f"  {key:26s} {value}")
    return 0
