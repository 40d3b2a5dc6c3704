"""The solvers on recorded QPs: the level problems of real control steps, solved again and again.

``--record`` runs the QP stacks (``impedance``, ``osc``, native proxsuite, no second opinion) on
the push scenario and saves, at chosen instants (the saturated start-up from the home, plain
tracking, the push, the recovery), every level QP the step solved, as
``qpsolvers.Problem`` (``wbc.solve.LevelQP.problem()``, ``G x <= h`` form) with
``Problem.save`` to ``benchmarks/problems/<stack>_t<ms>_<kind>.npz``, with an ``index.json``.

Then every solver solves every recorded problem ``--repeat`` times, cold (each solve its own):

- the qpsolvers back-ends (``daqp``, ``osqp``, ``proxqp``, ``quadprog``) through
  ``qpsolvers.solve_problem``, with the tolerances ``wbc.solve`` gives them; *build* and
  *solve* are qpsolvers' own ``Solution.build_time`` (converting the problem to the solver's
  format) and ``Solution.solve_time`` (the solver call);
- the native paths of ``wbc.solve``: ``proxsuite`` (proxsuite's dense proxqp; build =
  creating the solver and ``init``, which factorises and preconditions; solve = ``solve()``) and
  ``daqp-native`` (``daqp.solve`` on the two-sided rows; build = assembling its arrays).

Per solver: the success rate, a solve counting as a success when qpsolvers'
``Solution.is_optimal(1e-6)`` holds (primal residual, dual residual and duality gap all below
1e-6; the native paths' multipliers are mapped to the qpsolvers convention), and the median
and the shifted geometric mean of the per-problem median times. The shifted geometric mean is
qpbenchmark's summary, ``shgeom(t) = exp(mean(log(t_i + sh))) - sh``, here with ``sh = 10 µs``;
unlike qpbenchmark, a failed solve is charged its own time (the success rate says how often that
happened), and ``shgeom / best`` divides by the best solver's.

    python benchmarks/bench_qps.py [--record] [--repeat 25] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import qpsolvers
from proxsuite import proxqp

from wbc.apps.bench import json_safe, library_versions, machine_info, silence_native_stdout
from wbc.robots import panda
from wbc.apps.scenario import Push
from wbc.apps.sim import MujocoSim
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Circle

HERE = Path(__file__).resolve().parent
PROBLEMS = HERE / "problems"
RESULTS = HERE / "results"
#: Instants recorded [ms]: start-up (torques saturated), tracking, push (3-4 s), recovery.
PICKS_MS = (0, 5, 20, 40, 70, 500, 1500, 2500, 3050, 3500, 3950, 4200, 5000)
STACKS = {"impedance": impedance_controller, "osc": osc_controller}
#: The tolerances wbc.solve passes to each qpsolvers back-end.
TOLERANCES: dict[str, dict[str, Any]] = {
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
    "osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True, "max_iter": 20000},
    "daqp": {},
    "quadprog": {},
}
OPTIMALITY_EPS = 1e-6
SHIFT_US = 10.0


def shgeom(values: Any, shift: float = SHIFT_US) -> float:
    """Shifted geometric mean ``exp(mean(log(v + shift))) - shift`` of non-negative values."""
    v = np.asarray(values, dtype=float)
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


# --------------------------------------------------------------------------- recording


def record(out: Path = PROBLEMS) -> list[dict[str, Any]]:
    """Run the stacks on the push scenario and save the level QPs at :data:`PICKS_MS`."""
    robot = panda()
    circle = Circle()
    push = Push()
    dt = float(robot.dt)
    picks = {int(round(ms * 1e-3 / dt)) for ms in PICKS_MS}
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.npz"):
        old.unlink()
    index = []
    for stack, make in STACKS.items():
        controller = make(robot, circle, 1500.0, "proxsuite", second_opinion=None)
        sim = MujocoSim(robot)
        sim.set_push(push.force, robot.push_body, push.offset)
        for k in range(max(picks) + 1):
            t = k * dt
            q, v = sim.observe()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                tau = controller(q, v, t)
            sim.step(tau, push=push.active(t))
            if k not in picks:
                continue
            info = controller.qp.info
            for j, qp in enumerate(controller.qp.last_problems):
                kind = "eqfirst" if info.equality_first else f"level{j}"
                name = f"{stack}_t{round(t * 1000):04d}_{kind}"
                qp.problem().save(str(out / f"{name}.npz"))
                index.append({
                    "name": name, "stack": stack, "t_s": t, "kind": kind, "n": int(qp.H.shape[0]),
                    "m_eq": int(qp.E.shape[0]), "m_in": int(qp.C.shape[0]),
                    "controller_failed": bool(controller.failed),
                })
    (out / "index.json").write_text(json.dumps(index, indent=2) + "\n")
    return index


# --------------------------------------------------------------------------- native paths


def two_sided(problem: qpsolvers.Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Undo ``LevelQP.problem()``'s ``G = [C; -C]``: return ``(C, l, u)``, or None if G is not mirrored."""
    G, h = problem.G, problem.h
    if G is None or G.ndim != 2 or G.shape[0] == 0:
        return None
    m = G.shape[0] // 2
    if G.shape[0] % 2 or not np.array_equal(G[:m], -G[m:]):
        return None
    return G[:m], -h[m:], h[:m]


def _mirror_z(z_in: np.ndarray, mirrored: bool) -> np.ndarray:
    """Two-sided multipliers (+ upper, - lower) to qpsolvers' ``z >= 0`` for ``G = [C; -C]``."""
    return np.concatenate([np.maximum(z_in, 0.0), np.maximum(-z_in, 0.0)]) if mirrored else np.maximum(z_in, 0.0)


def _rows(problem: qpsolvers.Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    n = problem.P.shape[0]
    split = two_sided(problem)
    if split is not None:
        C, lo, up = split
        return C, lo, up, True
    if problem.G is None:
        return np.zeros((0, n)), np.zeros(0), np.zeros(0), False
    return problem.G, np.full(problem.h.shape, -1e20), problem.h, False


def solve_proxsuite(problem: qpsolvers.Problem) -> tuple[qpsolvers.Solution, float, float]:
    """proxsuite's dense proxqp as ``wbc.solve``'s native path sets it up (cold)."""
    P, q, A, b, lb, ub = problem.P, problem.q, problem.A, problem.b, problem.lb, problem.ub
    C, lo, up, mirrored = _rows(problem)
    n, m_eq = P.shape[0], 0 if A is None else A.shape[0]
    start = time.perf_counter_ns()
    solver = proxqp.dense.QP(n, m_eq, C.shape[0], True)
    solver.settings.eps_abs = 1e-9
    solver.settings.eps_rel = 0.0
    solver.settings.verbose = False
    solver.init(P, q, A, b, C if C.shape[0] else None, lo if C.shape[0] else None,
                up if C.shape[0] else None, lb, ub)
    built = time.perf_counter_ns()
    solver.solve()
    done = time.perf_counter_ns()
    res = solver.results
    sol = qpsolvers.Solution(problem)
    sol.found = res.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
    if sol.found:
        m_in = C.shape[0]
        sol.x = np.array(res.x)
        sol.y = np.array(res.y) if m_eq else None
        sol.z = _mirror_z(np.array(res.z[:m_in]), mirrored) if problem.G is not None else None
        sol.z_box = np.array(res.z[m_in:])
    return sol, (built - start) * 1e-3, (done - built) * 1e-3


def solve_daqp_native(problem: qpsolvers.Problem) -> tuple[qpsolvers.Solution, float, float]:
    """``daqp.solve`` on bounds, equalities and two-sided rows, as ``wbc.solve``'s daqp-native path."""
    import daqp

    P, q, A, b, lb, ub = problem.P, problem.q, problem.A, problem.b, problem.lb, problem.ub
    start = time.perf_counter_ns()
    C, lo, up, mirrored = _rows(problem)
    n, m_eq, m_in = P.shape[0], 0 if A is None else A.shape[0], C.shape[0]
    rows = np.vstack([A, C]) if m_eq else C
    upper = np.concatenate([ub, b if m_eq else np.zeros(0), up])
    lower = np.concatenate([lb, b if m_eq else np.zeros(0), lo])
    sense = np.zeros(n + m_eq + m_in, dtype=np.int32)
    sense[n : n + m_eq] = 5
    H, f = np.array(P), np.array(q)
    built = time.perf_counter_ns()
    x, _, exitflag, info = daqp.solve(H, f, np.ascontiguousarray(rows), upper, lower, sense)
    done = time.perf_counter_ns()
    sol = qpsolvers.Solution(problem)
    sol.found = exitflag > 0
    if sol.found:
        lam = np.asarray(info["lam"])
        sol.x = np.asarray(x)
        sol.z_box = lam[:n]
        sol.y = lam[n : n + m_eq] if m_eq else None
        sol.z = _mirror_z(lam[n + m_eq :], mirrored) if problem.G is not None else None
    return sol, (built - start) * 1e-3, (done - built) * 1e-3


def solve_qpsolvers(name: str, problem: qpsolvers.Problem) -> tuple[qpsolvers.Solution, float, float]:
    """A qpsolvers back-end; build and solve times are qpsolvers' own."""
    sol = qpsolvers.solve_problem(problem, solver=name, **TOLERANCES.get(name, {}))
    build = (sol.build_time or 0.0) * 1e6
    solve = (sol.solve_time or 0.0) * 1e6
    return sol, build, solve


SOLVERS = {
    "proxsuite": solve_proxsuite,
    "daqp-native": solve_daqp_native,
    **{name: (lambda p, name=name: solve_qpsolvers(name, p)) for name in sorted(qpsolvers.available_solvers)},
}


# --------------------------------------------------------------------------- timing


def time_solvers(problems: dict[str, qpsolvers.Problem], repeat: int) -> dict[str, Any]:
    """Solve every problem ``repeat`` times with every solver; return per-solver summaries."""
    out: dict[str, Any] = {}
    for name, solve in SOLVERS.items():
        build, solve_t, total, success = [], [], [], []
        for problem in problems.values():
            b_runs, s_runs = [], []
            ok = False
            for _ in range(repeat):
                with warnings.catch_warnings(), silence_native_stdout():
                    warnings.simplefilter("ignore")
                    sol, b, s = solve(problem)
                b_runs.append(b)
                s_runs.append(s)
                ok = bool(sol.found) and sol.x is not None and sol.is_optimal(OPTIMALITY_EPS)
            build.append(float(np.median(b_runs)))
            solve_t.append(float(np.median(s_runs)))
            total.append(float(np.median(np.add(b_runs, s_runs))))
            success.append(ok)
        out[name] = {
            "success_rate": float(np.mean(success)),
            "build_us_median": float(np.median(build)),
            "solve_us_median": float(np.median(solve_t)),
            "total_us_median": float(np.median(total)),
            "total_us_shgeom": shgeom(total),
            "solve_us_shgeom": shgeom(solve_t),
            "failed": [p for p, ok in zip(problems, success) if not ok],
        }
    best = min(v["total_us_shgeom"] for v in out.values())
    for v in out.values():
        v["shgeom_over_best"] = v["total_us_shgeom"] / best
    return out


def table(summary: dict[str, Any], n_problems: int) -> str:
    lines = [
        f"| solver | success (is_optimal 1e-6), {n_problems} QPs | build p50 [µs] | solve p50 [µs] "
        "| total p50 [µs] | total shgeom [µs] | shgeom / best |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, s in sorted(summary.items(), key=lambda kv: kv[1]["total_us_shgeom"]):
        lines.append(
            f"| {name} | {s['success_rate'] * 100:.0f} % | {s['build_us_median']:.1f} | {s['solve_us_median']:.1f} "
            f"| {s['total_us_median']:.1f} | {s['total_us_shgeom']:.1f} | {s['shgeom_over_best']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Time the solvers on recorded QPs of real control steps.")
    parser.add_argument("--record", action="store_true", help="record the QPs first (benchmarks/problems/)")
    parser.add_argument("--problems", type=Path, default=PROBLEMS, help="folder of the .npz problems")
    parser.add_argument("--repeat", type=int, default=25, help="solves per problem and solver (default: 25)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="output folder (default: benchmarks/results)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    if args.record:
        index = record(args.problems)
        print(f"recorded {len(index)} QPs into {args.problems}", file=sys.stderr)
    files = sorted(args.problems.glob("*.npz"))
    if not files:
        parser.error(f"no .npz problems in {args.problems}; run with --record")
    problems = {f.stem: qpsolvers.Problem.load(str(f)) for f in files}
    summary = time_solvers(problems, args.repeat)
    result = json_safe({"machine": machine_info(), "versions": library_versions(),
                        "settings": {"repeat": args.repeat, "optimality_eps": OPTIMALITY_EPS, "shift_us": SHIFT_US,
                                     "problems": len(problems)},
                        "solvers": summary})
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "qps.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    text = table(summary, len(problems))
    (args.out / "qps.md").write_text(text)
    print(text, end="")
    for name, s in summary.items():
        if s["failed"]:
            print(f"{name}: not optimal on {', '.join(s['failed'])}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
