"""What the G1 did before a fall in ``wbc soak --robot g1 --gait walk``: one line per interval of a soak's window.

    python benchmarks/soak_trace.py --seed 3 --from 15.9 --to 16.3              # every 10 ms of soak time
    python benchmarks/soak_trace.py --seed 3 --from 15.9 --to 16.3 --posture-prior 1e-3
    python benchmarks/soak_trace.py --seed 3 --duration 60 --posture-prior 1e-3   # the soak's counts, no trace

Runs the soak (the same schedule as ``wbc soak --robot g1 --gait walk --seed N``) up to ``--to`` and prints,
for the soak time in ``[--from, --to]``, every ``--every`` seconds: the fallback rung of the step, the base's
tilt [deg], the largest joint speed of the legs, the waist and the arms [rad/s], both knees [rad], each
sole's contact state and the largest torque's share of its limit. ``--posture-prior W`` adds at level 0 of the
walker's stack a copy of its level-1 posture at weight W (the experiment of docs/legged_soak.md, "A fall with
no push"; the shipped walker has none). With ``--duration`` instead of a window it prints the soak's falls
(those within the envelope), QP failures per rung and each fall's time and push, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from wbc.apps.legged_soak import legged_soak
from wbc.apps.runner import Hook, StopRequest


def add_posture_prior(prior: float) -> None:
    """Make every stack that gets a level-1 ``JointPostureTask`` get its copy at level 0, at weight ``prior``."""
    import wbc.stack as stack_module
    from wbc.tasks import JointPostureTask

    add = stack_module.Stack.add

    def add_with_prior(self, task, priority=0, weight=1.0):
        out = add(self, task, priority, weight)
        if isinstance(task, JointPostureTask) and priority == 1:
            add(self, JointPostureTask(self.robot, kp=50.0, target=task.target), 0, prior)
        return out

    stack_module.Stack.add = add_with_prior


class Trace(Hook):
    """Prints a line every ``every`` s of soak time in ``[start, end]``; stops the soak after ``end``."""

    def __init__(self, start: float, end: float, every: float, stop: StopRequest) -> None:
        self.t_start, self.t_end, self.every, self.stop_request = start, end, every, stop
        self.offset, self.last_t, self.next = 0.0, -1.0, start

    def after(self, runner, k, t, q, v, tau, compute_us):
        if t < self.last_t:  # a reset after a fall: the runner's clock starts again
            self.offset += self.last_t
        self.last_t = t
        now = self.offset + t
        if now > self.t_end:
            self.stop_request.request()
            return
        if now + 1e-9 < self.next:
            return
        self.next = now + self.every
        robot = runner.robot
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(robot.base_rotation(q)[2, 2])))))
        qd = np.abs(v[6:])
        last = runner.controller.last
        states = "-" if last is None else "/".join(s.name.lower() for s in last.events.state)
        rung = runner.result.rung.value if runner.result is not None else "-"
        share = float(np.max(np.abs(tau) / robot.tau_max))
        print(f"{now:8.3f} s  {rung:8s} tilt {tilt:5.1f} deg  |qd| legs {qd[:12].max():6.1f} waist {qd[12:15].max():6.1f} "
              f"arms {qd[15:].max():6.1f} rad/s  knees {q[10]:6.3f} {q[16]:6.3f} rad  {states:20s} max|tau|/limit {share:.2f}",
              flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--from", dest="start", type=float, default=0.0, help="soak time to start printing [s]")
    parser.add_argument("--to", dest="end", type=float, help="soak time to stop [s]")
    parser.add_argument("--duration", type=float, help="run the whole soak this long and print its counts [s]")
    parser.add_argument("--every", type=float, default=0.01, help="interval between lines [s]")
    parser.add_argument("--posture-prior", type=float, default=0.0, help="weight of a level-0 posture copy (0: none)")
    args = parser.parse_args()
    if (args.end is None) == (args.duration is None):
        parser.error("give a window (--from, --to) or --duration, not both")
    if args.posture_prior < 0.0:
        parser.error("--posture-prior must be >= 0")
    if args.posture_prior > 0.0:
        add_posture_prior(args.posture_prior)
    if args.duration is not None:
        log = legged_soak("g1", "walk", args.duration, args.seed)
        m = log.metrics()
        falls = [[round(f["t_s"], 2), None if f["push"] is None else round(f["push"].impulse, 1)] for f in log.checks.falls]
        print(json.dumps({"seed": args.seed, "posture_prior": args.posture_prior, "falls": m["falls"],
                          "falls_within_envelope": m["falls_within_envelope"], "fallbacks": m["fallbacks"],
                          "pushes": m["pushes"], "falls_t_s_push_ns": falls}))
        return
    if not (0.0 <= args.start < args.end and args.every > 0.0):
        parser.error("need 0 <= --from < --to and --every > 0")
    stop = StopRequest()
    legged_soak("g1", "walk", args.end + 0.01, args.seed, hooks=[stop, Trace(args.start, args.end, args.every, stop)])


if __name__ == "__main__":
    main()
