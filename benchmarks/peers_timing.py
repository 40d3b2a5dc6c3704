"""The timing and the checks shared by the peers benchmarks (``bench_peers.py``, ``peers_legged.py``).

Every controller on every recorded state, interleaved in one process, the warm-up steps of each
pass left out; the per-step torque differences; the results written as JSON and Markdown.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

WARMUP = 50  # first steps of each pass left out of the timings, as wbc bench does

#: How the calls of one step are ordered (``--order``).
ORDERS = ("shuffled", "rotating")
#: The seed of the shuffled order.
ORDER_SEED = 0


def call_orders(names: list[str], steps: int, order: str) -> list[list[str]]:
    """Each step's order of the controllers' calls.

    ``shuffled``: a permutation drawn afresh each step (seeded), so each
    controller follows each other equally often. ``rotating``: the list
    rotated by one each step, so a controller nearly always follows the same
    one; the cache a heavy predecessor leaves cold then counts against it alone.
    """
    if order == "rotating":
        return [[names[(k + i) % len(names)] for i in range(len(names))] for k in range(steps)]
    rng = np.random.default_rng(ORDER_SEED)
    return [[names[i] for i in rng.permutation(len(names))] for _ in range(steps)]


def time_all(
    controllers: dict[str, Any], log: Any, q0: np.ndarray, v0: np.ndarray, passes: int, order: str = "shuffled",
    phases_of: str | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Interleaved timing: each step, every controller once, in :func:`call_orders`' order; µs per call, warm-up left out.

    Returns the times per controller, and the ``phase_us`` of each timed call of
    the controller ``phases_of`` (read after the timed call, outside it; empty
    when ``None``).
    """
    names = list(controllers)
    n = len(log.t)
    times: dict[str, list[int]] = {name: [] for name in names}
    phases: dict[str, list[float]] = {}
    orders = call_orders(names, n, order)
    for _ in range(passes):
        for c in controllers.values():
            if hasattr(c, "reset"):
                c.reset()
                c.start(q0, v0)
        for k in range(n):
            q, v, t = log.q[k], log.qd[k], float(log.t[k])
            for name in orders[k]:
                c = controllers[name]
                start = time.perf_counter_ns()
                c(q, v, t)
                elapsed = time.perf_counter_ns() - start
                if k >= WARMUP:
                    times[name].append(elapsed)
                    if name == phases_of:
                        for key, us in c.phase_us.items():
                            phases.setdefault(key, []).append(us)
    return {name: np.array(v) * 1e-3 for name, v in times.items()}, {key: np.array(v) for key, v in phases.items()}


def time_windows(t: np.ndarray, dt: float) -> list[list[float]]:
    """The time windows [start, end] of consecutive steps in ``t`` (gaps under 20 steps merged)."""
    out = [[float(t[0]), float(t[0])]]
    for x in t[1:]:
        if x - out[-1][1] > 20 * dt:
            out.append([float(x), float(x)])
        else:
            out[-1][1] = float(x)
    return [[round(a, 3), round(b, 3)] for a, b in out]


def difference(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """Per-step max |a - b| over the joints [N·m]: median, p99, max (over ``mask``'s steps)."""
    d = np.max(np.abs(a - b), axis=1)
    if mask is not None:
        d = d[mask]
    if d.size == 0:
        return {"steps": 0}
    return {"steps": int(d.size), "p50": float(np.median(d)), "p99": float(np.percentile(d, 99)), "max": float(d.max())}


def publish(out: Path, stem: str, result: dict[str, Any], md: str) -> int:
    """Write ``stem.json`` and ``stem.md`` into ``out``, print the tables; the exit code, 0."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / f"{stem}.md").write_text(md)
    print(md, end="")
    print(f"wrote {out / (stem + '.md')}, {out / (stem + '.json')}", file=sys.stderr)
    return 0


def placo_robot(robot: Any, urdf: Path, text: str) -> Any:
    """PlaCo's model of ``robot`` from the URDF text wbc's Pinocchio model reads: the same joints, the same rotor inertia.

    Raises:
        RuntimeError: PlaCo's joints are not wbc's, in order.
    """
    import placo

    model = placo.RobotWrapper(str(urdf), placo.Flags.ignore_collisions, text)
    names = [model.model.names[j] for j in range(2, model.model.njoints)]
    if names != list(robot.joint_names):
        msg = f"PlaCo's joints {names} differ from wbc's {list(robot.joint_names)}"
        raise RuntimeError(msg)
    pm = robot.pin_model
    for joint in robot.joint_names:
        model.set_rotor_inertia(joint, float(pm.armature[pm.joints[pm.getJointId(joint)].idx_v]))
    return model


def check_table(check: dict[str, dict[str, float]]) -> list[str]:
    """The Markdown table of the torque checks: per-step max over joints of the difference."""
    lines = ["| torque check, per-step max over joints of abs difference [N·m] | steps | p50 | p99 | max |",
             "| --- | ---: | ---: | ---: | ---: |"]
    for name, d in check.items():
        if d.get("steps", 0) == 0:
            lines.append(f"| {name} | 0 | | | |")
        else:
            lines.append(f"| {name} | {d['steps']} | {d['p50']:.2e} | {d['p99']:.2e} | {d['max']:.2e} |")
    return lines
