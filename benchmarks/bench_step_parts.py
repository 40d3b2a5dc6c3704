"""The small costs inside one control step, each timed alone in a loop (medians, µs).

What docs/performance.md's "fourth" to "seventh round" quote: Pinocchio's passes (``computeAllTerms``
against ``computeJointJacobiansTimeVariation`` + ``crba`` + ``nonLinearEffects``), the frames'
placements (all at once against one call per frame, with and without a ``.homogeneous`` copy), an
attribute read of Pinocchio's data, the numpy checks of a state, the J^T law's call and numba's
dispatch of calls with 5, 9 and 19 array arguments (the compiled step's kernel takes 4 and the time) beside the
Panda osc call, and the Go2 balance controller's whole call on one stance state (its compiled
contact step). With ``NUMBA_NRT_STATS=1`` it also counts the numba allocations of one compiled osc
step. Machine-dependent figures: compare them within one run. ::

    python benchmarks/bench_step_parts.py [--repeats N]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numba import njit

import wbc
from wbc.apps import balance


def median_us(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls [µs] (after 100 untimed ones)."""
    for _ in range(100):
        fn()
    clock = time.perf_counter_ns
    times = np.empty(repeats)
    for k in range(repeats):
        start = clock()
        fn()
        times[k] = clock() - start
    return float(np.median(times)) * 1e-3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5000, help="timed calls per row (default 5000)")
    repeats = parser.parse_args().repeats

    rows: list[tuple[str, float]] = []
    panda = wbc.panda()
    m, d = panda.pin_model, panda.pin_model.createData()
    q, v = panda.home + 0.1, np.full(panda.nv, 0.2)

    def three() -> None:
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        pin.crba(m, d, q)
        pin.nonLinearEffects(m, d, q, v)

    rows += [
        ("Panda: computeAllTerms", median_us(lambda: pin.computeAllTerms(m, d, q, v), repeats)),
        ("Panda: computeJointJacobiansTimeVariation + crba + nonLinearEffects", median_us(three, repeats)),
    ]

    # The Panda's osc controller on one state its compiled closed form takes: the whole call, its compiled
    # step (Pinocchio's passes, then the kernel, which makes the frame's pose), and those passes alone.
    from wbc import stacks

    qh, vh = panda.home.copy(), np.zeros(panda.nv)
    pin.framesForwardKinematics(m, d, qh)
    at_home = d.oMf[panda.frame(panda.ee_frame)].translation.copy()
    osc = stacks.osc_controller(panda, wbc.trajectory.Fixed(at_home + [0.01, 0.0, 0.0]), 1500.0)
    osc(qh, vh, 0.0)
    step = osc.compiled_step

    def pinocchio_pass() -> None:
        pin.computeJointJacobiansTimeVariation(m, d, qh, vh)
        pin.crba(m, d, qh)
        pin.nonLinearEffects(m, d, qh, vh)

    jt = stacks.controller("jt", panda, wbc.trajectory.Fixed(at_home + np.array([0.01, 0.0, 0.0])))

    @njit(cache=False)
    def five(a, b, c, d, e):
        return 0

    @njit(cache=False)
    def nine(a, b, c, d, e, f, g, h, i):
        return 0

    @njit(cache=False)
    def nineteen(a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p, q, r, s):
        return 0

    five(*([qh] * 5))
    nine(*([qh] * 9))
    nineteen(*([qh] * 19))
    rows += [
        ("Panda: the J^T law's call (jt) at the home", median_us(lambda: jt(qh, vh, 0.0), repeats)),
        ("numba: a compiled call with 5 array arguments that does nothing", median_us(lambda: five(*([qh] * 5)), repeats)),
        ("numba: a compiled call with 9 array arguments that does nothing", median_us(lambda: nine(*([qh] * 9)), repeats)),
        ("numba: a compiled call with 19 array arguments that does nothing",
         median_us(lambda: nineteen(*([qh] * 19)), repeats)),
        (f"Panda osc: the controller's call at the home ({osc.last_path})", median_us(lambda: osc(qh, vh, 0.0), repeats)),
        ("Panda osc: its compiled step (Pinocchio, then the kernel with the flange's pose)",
         median_us(lambda: step(qh, vh, 0.0, True), repeats)),
        ("Panda osc: its step's Pinocchio passes at the home (the three above)", median_us(pinocchio_pass, repeats)),
    ]

    # A lower level of the level-by-level solve on the Panda's size (7 joints, 3 rows above it, 7 torque rows,
    # the box): the compiled null-space level and its KKT check against their numpy and scipy references.
    from wbc import solve

    rng = np.random.default_rng(0)
    A = rng.normal(size=(7, 7))
    H, c, x = A @ A.T + np.eye(7), rng.normal(size=7), rng.normal(size=7)
    E, C = rng.normal(size=(3, 7)), rng.normal(size=(7, 7))
    Cx = C @ x
    lower, upper, lb, ub = Cx - 1.0, Cx.copy(), x - 1.0, x + 1.0  # every torque row's upper bound active at x
    level, _ = solve.null_space_level(H, c, E, x, C, lower, upper, lb, ub)

    def reference_level() -> None:
        N = solve.reference_null_space_basis(E)
        solve.reference_optimal_at_start(solve.reference_null_space_level(H, c, N, x, C, lower, upper, lb, ub))

    rows += [
        ("Lower level: compiled null-space level (QR of E^T, N^T H N, the rows on z)",
         median_us(lambda: solve.null_space_level(H, c, E, x, C, lower, upper, lb, ub), repeats)),
        ("Lower level: compiled KKT check at z = 0 (Lawson-Hanson NNLS)", median_us(lambda: solve.optimal_at_start(level),
                                                                                    repeats)),
        ("Lower level: the same with numpy's svd and products and scipy's nnls", median_us(reference_level, repeats)),
    ]

    go2 = wbc.robots.go2()
    gm, gd = go2.pin_model, go2.pin_model.createData()
    stance = balance.stance(go2)
    gv = np.zeros(go2.nv)
    pin.computeAllTerms(gm, gd, stance, gv)
    fids = [gm.getFrameId(name) for name in ("FL_foot", "FR_foot", "RL_foot", "RR_foot", "base")]

    def per_frame() -> None:
        for fid in fids:
            pin.updateFramePlacement(gm, gd, fid)

    def per_frame_copied() -> None:
        for fid in fids:
            pin.updateFramePlacement(gm, gd, fid).homogeneous  # noqa: B018 - the copy is what is timed

    def state_checks() -> bool:
        x, y, z, w = float(stance[3]), float(stance[4]), float(stance[5]), float(stance[6])
        return (math.isfinite(float(stance @ stance) + float(gv @ gv))
                and abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) < 1e-6)

    controller = balance.balance_controller(go2)
    controller(stance, gv, 0.0)
    controller(stance, gv, 0.001)
    rows += [
        (f"Go2: updateFramePlacements (all {gm.nframes} frames)", median_us(lambda: pin.updateFramePlacements(gm, gd),
                                                                           repeats)),
        (f"Go2: updateFramePlacement, one call per frame ({len(fids)})", median_us(per_frame, repeats)),
        (f"Go2: the same with a .homogeneous copy each ({len(fids)})", median_us(per_frame_copied, repeats)),
        ("Go2: one attribute read of Pinocchio's data (data.M)", median_us(lambda: gd.M, repeats)),
        ("Go2: numpy checks of a state (q @ q, v @ v, the quaternion's norm)", median_us(state_checks, repeats)),
        (f"Go2: the balance controller's call on a stance state ({controller.last_path})",
         median_us(lambda: controller(stance, gv, 0.001), repeats)),
    ]
    from numba.core.runtime import rtsys

    if os.environ.get("NUMBA_NRT_STATS") == "1":
        before = rtsys.get_allocation_stats().alloc
        for _ in range(100):
            step(qh, vh, 0.0, True)
        allocations = (rtsys.get_allocation_stats().alloc - before) / 100
        print(f"Panda osc: numba allocations in one compiled step: {allocations:.0f}")
    else:
        print("(NUMBA_NRT_STATS=1 also counts the numba allocations of one compiled step)")
    width = max(len(name) for name, _ in rows)
    print(f"{'what':{width}s}  median [µs]  ({repeats} calls each)")
    for name, us in rows:
        print(f"{name:{width}s}  {us:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
