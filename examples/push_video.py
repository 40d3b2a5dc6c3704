# /// script
# requires-python = ">=3.10"
# dependencies = ["wbc"]
# ///
"""Stiff against compliant under the lab's push, side by side, as a GIF (or .mp4).

Runs the J^T law at a stiff and a compliant Kp through the lab's scenario (circle,
30 N along +x on the hand from 3 s for 1 s) and renders both runs offscreen with
:mod:`wbc.apps.video`; needs no display (EGL or OSMesa).

    python examples/push_video.py --out figures/stiff_vs_compliant.gif
"""

from __future__ import annotations

import argparse
import sys

from wbc.baselines import JTImpedance
from wbc.robots import panda
from wbc.apps.scenario import Push, Scenario, run
from wbc.trajectory import Circle
from wbc.apps.video import render_video


def main(argv: list[str] | None = None) -> int:
    """Render the two runs; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="figures/stiff_vs_compliant.gif", help="video file (.gif or .mp4)")
    parser.add_argument("--stiff", type=float, default=3000.0, help="stiff Kp [N/m] (default: 3000)")
    parser.add_argument("--compliant", type=float, default=300.0, help="compliant Kp [N/m] (default: 300)")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default: 5)")
    parser.add_argument("--fps", type=float, default=8.0, help="frames per second (default: 8)")
    parser.add_argument("--size", type=int, nargs=2, default=[320, 240], metavar=("W", "H"),
                        help="size of one tile [px] (default: 320 240)")
    parser.add_argument("--headless", action="store_true", help="accepted; rendering is always offscreen")
    args = parser.parse_args(argv)
    robot = panda()
    circle = Circle()  # the lab's: r = 0.10 m, 0.25 Hz, centre (0.4, 0, 0.5) m
    push = Push(force=(30.0, 0.0, 0.0), start=3.0, duration=1.0)  # [N], [s], [s]
    logs = [run(robot, JTImpedance(robot, circle, stiffness=kp), Scenario(push=push, duration=args.duration))
            for kp in (args.stiff, args.compliant)]
    n = render_video(robot, logs, args.out, fps=args.fps, width=args.size[0], height=args.size[1])
    for kp, log in zip((args.stiff, args.compliant), logs, strict=True):
        print(f"Kp = {kp:g} N/m: peak |x - x_d| in the push {1e3 * log.metrics()['peak_disp_m']:.1f} mm "
              f"(F/Kp = {30e3 / kp:.1f} mm)")
    print(f"wrote {args.out} ({n} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
