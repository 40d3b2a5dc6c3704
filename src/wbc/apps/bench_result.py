"""What ``wbc bench`` measured: a row per configuration, the machine, the table, the JSON and the chart."""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import math
import os
import platform
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._io import json_safe
from wbc.apps.bench_stacks import (
    CLOSED_FORM,
    DEADLINE_US,
    LIBRARIES,
    PHASES,
    REFERENCE_STACK,
    VIOLATION_TOLERANCE,
    Configuration,
)
from wbc.apps.checks import make_folder
from wbc.solvers.registry import NOT_REALTIME_REASON, realtime

if TYPE_CHECKING:
    from wbc.apps.scenario import RunLog


@dataclass
class Row:
    """The measurements of one configuration (pooled over repeats).

    Attributes:
        config: The configuration.
        total_us: Measured call time of every timed step, shape ``(T,)`` [µs].
        phase_us: Phases of every timed step, each ``(T,)`` [µs] (NaN if unknown).
        iterations: Solver iterations per step, summed over the step's level
            QPs that report them, ``(T,)`` (NaN when none does: DAQP through
            qpsolvers, and a failed solve, report no count).
        brake: Steps whose first level failed (brake torque), ``(T,)``.
        degraded: Steps on which a lower level failed, ``(T,)``.
        violation: Largest constraint violation of the returned solution, ``(T,)``.
        mean_err_m: Mean tracking error of each run [m] (see :func:`mean_tracking_error`;
            NaN for a run stopped by its budget).
        steps: Steps per run; ``warmup`` of them are left out of the timings.
        unrun: Steps not run because the row's time budget was spent (they
            count as failures: the controller did not deliver them).
    """

    config: Configuration
    total_us: np.ndarray
    phase_us: dict[str, np.ndarray]
    iterations: np.ndarray
    brake: np.ndarray
    degraded: np.ndarray
    violation: np.ndarray
    mean_err_m: list[float] = field(default_factory=list)
    steps: int = 0
    warmup: int = 0
    unrun: int = 0
    cpu_us: np.ndarray = field(default_factory=lambda: np.zeros(0))
    paths: list[str] = field(default_factory=list)
    jt_us: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: The user task's own ``compute_residual`` on each step's state [µs] (NaN: none; ``osc-custom``).
    user_us: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: The same call again right after each step, on its state (warm caches) [µs].
    user_warm_us: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def path_share(self) -> dict[str, float]:
        """Share of the timed steps taken by each path (:attr:`wbc.StepResult.path`), largest first."""
        if not self.paths:
            return {}
        names, counts = np.unique(np.array(self.paths), return_counts=True)
        order = np.argsort(-counts)
        return {str(names[i]): float(counts[i] / len(self.paths)) for i in order}

    def cpu_p99(self) -> float:
        """99th percentile of the controller's CPU time per step (its thread) [µs]."""
        values = self.cpu_us[np.isfinite(self.cpu_us)]
        return float(np.percentile(values, 99)) if values.size else float("nan")

    @property
    def violating(self) -> np.ndarray:
        """Steps whose returned solution violates a constraint by more than the tolerance."""
        return ~(self.violation <= VIOLATION_TOLERANCE)

    @property
    def failure_steps(self) -> np.ndarray:
        """Steps that count as failures (brake, degraded or violating)."""
        return self.brake | self.degraded | self.violating

    def percentile(self, q: float) -> float:
        """Percentile ``q`` of the step time [µs]."""
        return float(np.percentile(self.total_us, q))

    def phase_p50(self) -> dict[str, float | None]:
        """Median of each phase [µs] (``None`` when not measured)."""
        out: dict[str, float | None] = {}
        for phase in PHASES:
            values = self.phase_us[phase]
            out[phase] = float(np.median(values)) if np.all(np.isfinite(values)) and values.size else None
        return out

    def iterations_p50(self) -> float | None:
        """Median solver iterations per step, over the steps that report them (``None`` if none does)."""
        its = self.iterations[np.isfinite(self.iterations)]
        return float(np.median(its)) if its.size else None

    def summary(self, jt_p50: float | None) -> dict[str, Any]:
        """Return the row in the issue's shape (keys :data:`ROW_KEYS`)."""
        p50 = self.percentile(50)
        return {
            "stack": self.config.stack,
            "solver": self.config.solver,
            "warm_start": self.config.warm_start,
            "p50_us": p50,
            "p99_us": self.percentile(99),
            "max_us": float(np.max(self.total_us)),
            "deadline_miss_1khz": float(np.mean(self.total_us > DEADLINE_US)),
            "phase_p50_us": self.phase_p50(),
            "iterations_p50": self.iterations_p50(),
            "failures": int(np.sum(self.failure_steps)) + self.unrun,
            "mean_err_m": float(np.mean(self.mean_err_m)) if self.mean_err_m else float("nan"),
            "ratio_to_jt": p50 / jt_p50 if jt_p50 else None,
            "cpu_p99_us": self.cpu_p99(),
            "path_share": self.path_share(),
            "jt_same_states_p50_us": self.jt_same_states_p50(),
            "ratio_to_jt_same_states": p50 / jt_same if (jt_same := self.jt_same_states_p50()) else None,
            # The qpsolvers back-ends are measured but exempt from the 1 ms target (wbc.solvers.registry).
            "realtime": self.config.solver == CLOSED_FORM or realtime(self.config.solver),
            "user_task_us": self.user_task_p50(),
            "user_task_warm_us": self.user_task_p50(warm=True),
        }

    def user_task_p50(self, warm: bool = False) -> float | None:
        """Median time of the user task's own ``compute_residual`` on this row's states [µs] (``None``: none).

        As it ran inside each step (the hybrid step times it); ``warm``: called again right after the step.
        """
        values = self.user_warm_us if warm else self.user_us
        values = values[np.isfinite(values)]
        return float(np.median(values)) if values.size else None

    def jt_same_states_p50(self) -> float | None:
        """Median time of the J^T law on this row's states, in its loop [µs] (``None`` if not timed)."""
        values = self.jt_us[np.isfinite(self.jt_us)]
        return float(np.median(values)) if values.size else None


def mean_tracking_error(log: RunLog) -> float:
    """Mean ``|x - x_d|`` over ``[min(1 s, T/2), min(t_push, T))`` [m].

    On a run that reaches the push this is ``RunLog.metrics()["mean_err_m"]``
    (from 1 s, after the start-up from the home, to the push start); a
    shorter run (a quick check) averages its second half before any push.
    """
    duration = float(log.t[-1]) + (float(log.t[1] - log.t[0]) if log.t.size > 1 else 0.0)
    start = min(1.0, duration / 2.0)
    end = min(log.push.start, duration)
    mask = log.window(start, end)
    return float(np.mean(log.error[mask])) if mask.any() else float("nan")


def machine_info() -> dict[str, Any]:
    """Return the CPU model, core count, OS and architecture (and the load when it ran)."""
    cpu = platform.processor() or ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    if not cpu and sys.platform == "darwin":
        import subprocess

        with contextlib.suppress(OSError, subprocess.SubprocessError):
            cpu = subprocess.run(
                ["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True, text=True, check=False
            ).stdout.strip()
    info: dict[str, Any] = {
        "cpu": cpu or "unknown",
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "arch": platform.machine(),
    }
    with contextlib.suppress(OSError, AttributeError):
        info["load_average_1min"] = round(os.getloadavg()[0], 2)
    return info


def library_versions() -> dict[str, str | None]:
    """Return the versions of the libraries on the hot path, and Python's."""
    versions: dict[str, str | None] = {}
    for dist, label in LIBRARIES:
        try:
            versions[label] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            versions[label] = None
    versions["python"] = platform.python_version()
    versions["wbc_commit"] = _git_commit()
    return versions


def _git_commit() -> str | None:
    """The commit of the wbc checkout (``+dirty`` with local changes), or ``None`` outside git."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


@dataclass
class BenchResult:
    """What :func:`run_benchmark` measured.

    Attributes:
        machine: :func:`machine_info`.
        versions: :func:`library_versions`.
        rows: One :class:`Row` per configuration, in run order.
        settings: Steps, warm-up, repeats, stiffness of the run.
    """

    machine: dict[str, Any]
    versions: dict[str, str | None]
    rows: list[Row]
    settings: dict[str, Any] = field(default_factory=dict)

    def jt_p50(self) -> float | None:
        """The J^T law's median step time [µs]."""
        for row in self.rows:
            if row.config.stack == REFERENCE_STACK:
                return row.percentile(50)
        return None

    def summaries(self) -> list[dict[str, Any]]:
        """Every row in the issue's shape."""
        jt = self.jt_p50()
        return [row.summary(jt) for row in self.rows]

    def to_json(self) -> dict[str, Any]:
        """Return ``{"machine", "versions", "rows"}`` (NaN and inf as ``None``), and ``interrupted``
        (``runs_done``, ``runs_planned``) for a run stopped by Ctrl-C."""
        report = {"machine": self.machine, "versions": self.versions, "rows": self.summaries()}
        if self.settings.get("interrupted"):
            report["interrupted"] = {k: self.settings[k] for k in ("runs_done", "runs_planned")}
        return json_safe(report)

    def to_markdown(self, command: str | None = None) -> str:
        """Return the table as Markdown, with the machine, the versions and the failure split."""
        lines = []
        s = self.settings
        lines.append(
            f"Push scenario on the {s.get('robot', 'panda')}, Kp = {s.get('kp', float('nan')):g} N/m, "
            f"{s.get('steps')} steps of 1 ms per run "
            f"(first {s.get('warmup')} left out of the timings), {s.get('repeat', 1)} run(s) per row. "
            f"Machine: {self.machine.get('cpu')}, {self.machine.get('cores')} cores, {self.machine.get('os')}"
            + (f" (1-min load {self.machine['load_average_1min']} at start)" if "load_average_1min" in self.machine else "")
            + "."
        )
        lines.append("")
        lines.append("Versions: " + ", ".join(f"{k} {v}" for k, v in self.versions.items() if v) + ".")
        if command:
            lines += ["", f"Command: `{command}`"]
        if s.get("interrupted"):
            lines += ["", f"Interrupted (Ctrl-C) after {s.get('runs_done')} of {s.get('runs_planned')} runs: "
                      "the table holds the configurations that ran."]
        lines += [
            "",
            "| stack | solver | warm | p50 [µs] | p99 [µs] | max [µs] | > 1 ms | dynamics p50 | assembly p50 "
            "| solve p50 | iters p50 | failures (brake / degraded / violating) | mean err [mm] | ratio to jt "
            "| ratio to jt, same states | CPU p99 [µs] | steps by path |",
            "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
            "| ---: | --- |",
        ]
        jt = self.jt_p50()
        for row in self.rows:
            r = row.summary(jt)
            ph = r["phase_p50_us"]
            warm = "-" if r["solver"] == CLOSED_FORM else ("warm" if r["warm_start"] else "cold")
            its = "-" if r["iterations_p50"] is None else f"{r['iterations_p50']:g}"
            fail = (
                f"{r['failures']} ({int(row.brake.sum())} / {int(row.degraded.sum())} / {int(row.violating.sum())}"
                + (f" / {row.unrun} not run: budget spent" if row.unrun else "") + ")"
            )
            solver = r["solver"] if r["realtime"] else f"{r['solver']} (not real-time)"
            lines.append(
                f"| `{r['stack']}` | {solver} | {warm} | {r['p50_us']:.0f} | {r['p99_us']:.0f} "
                f"| {r['max_us']:.0f} | {r['deadline_miss_1khz'] * 100:.1f} % | {_fmt(ph['dynamics'])} "
                f"| {_fmt(ph['assembly'])} | {_fmt(ph['solve'])} | {its} | {fail} "
                f"| {_fmt(r['mean_err_m'] * 1000, '.3f')} | {_fmt(r['ratio_to_jt'], '.2f')} "
                f"| {_fmt(r['ratio_to_jt_same_states'], '.2f')} | {_fmt(r['cpu_p99_us'], '.0f')} | "
                + ", ".join(f"{name} {share * 100:.1f} %" for name, share in r["path_share"].items()) + " |"
            )
        lines += [
            "",
            "Times are the controller call per control step [µs]; phases are medians of "
            "`QPController.phase_us` (closed-form rows: their Pinocchio call timed again, the rest is "
            "assembly). `> 1 ms`: share of steps over the 1 kHz deadline. Failures are steps on which "
            "the solver failed on the first level (brake torque), on a lower level (levels above kept), "
            f"or returned a point violating a constraint by more than {VIOLATION_TOLERANCE:g}; no second "
            "solver rescues a level; counted over all runs of the row (warm-up steps included). "
            "`mean err`: mean |x - x_d| from 1 s to the push start. `ratio to jt`: p50 over the `jt` "
            "row's; `ratio to jt, same states`: p50 over the J^T law's timed on this row's states in its "
            "own loop, right after each step (the same load; the machine's speed drifts between rows). "
            "`CPU p99`: the controller thread's "
            "CPU time per step (the wall time less what other processes took). `steps by path`: "
            "`compiled` (the compiled step's closed form, no solver), `hybrid` (that closed form with a "
            "user's Python task's rows in it: `osc-custom`, whose `user_task_us` in the JSON is that task's "
            "`compute_residual` timed inside the step), `kkt` (the reference path's closed "
            "form), `equality-first` (one QP, the levels above as equalities), `levels` (level by level), "
            "or a fallback rung. `(not real-time)`: a back-end reached through qpsolvers, measured but "
            "exempt from the 1 ms target (JSON `realtime: false`): "
            + "; ".join(f"{name}: {why}" for name, why in NOT_REALTIME_REASON.items()) + ".",
        ]
        return "\n".join(lines) + "\n"

    def plot(self, path: str | Path) -> Path:
        """Write the bar chart: median step time per row, p99 whisker, log scale, the 1 ms line."""
        from matplotlib.figure import Figure  # no pyplot: no GUI backend, never a window

        path = Path(path)
        summaries = self.summaries()
        n = len(summaries)
        fig = Figure(figsize=(max(7.0, 0.75 * n + 2.5), 5.2), layout="constrained")
        ax = fig.subplots()
        stacks = list(dict.fromkeys(r["stack"] for r in summaries))
        colors = {name: f"C{i}" for i, name in enumerate(stacks)}
        x = np.arange(n)
        p50 = np.array([r["p50_us"] for r in summaries])
        p99 = np.array([r["p99_us"] for r in summaries])
        ax.bar(x, p50, color=[colors[r["stack"]] for r in summaries], width=0.7, zorder=2)
        ax.vlines(x, p50, np.maximum(p99, p50), color="k", lw=1, zorder=3)
        ax.scatter(x, p99, marker="_", s=120, color="k", zorder=3, label="p99")
        for i, r in enumerate(summaries):
            if r["failures"]:
                ax.annotate(f"{r['failures']}\nfailed", (i, p99[i]), textcoords="offset points", xytext=(0, 4),
                            ha="center", fontsize=7, color="C3")
        ax.axhline(DEADLINE_US, color="C3", ls="--", lw=1.2, label="1 kHz deadline (1 ms)", zorder=1)
        ax.set_yscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels(
            ["closed\nform" if r["solver"] == CLOSED_FORM
             else f"{r['solver']}\n{'warm' if r['warm_start'] else 'cold'}" for r in summaries],
            fontsize=8,
        )
        ax.set_xlabel("solver and warm start (bars coloured by stack)")
        ax.set_ylabel("controller step time [µs], log scale (bar: p50, tick: p99)")
        handles = [_patch(colors[name], name) for name in stacks]
        legend1 = ax.legend(handles=handles, title="stack", loc="upper left", fontsize=8)
        ax.add_artist(legend1)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(axis="y", which="both", alpha=0.3, zorder=0)
        top = max(float(np.nanmax(p99)), DEADLINE_US) * 3.0
        ax.set_ylim(max(1.0, float(np.nanmin(p50)) / 3.0), top)
        ax.set_title(
            f"Control step time per stack and solver, push scenario ({self.settings.get('steps')} steps; "
            f"{self.machine.get('cpu')}, {self.machine.get('cores')} cores)", fontsize=9,
        )
        make_folder(path.parent)
        fig.savefig(path, dpi=120)
        return path

    def write(self, out_dir: str | Path, command: str | None = None) -> dict[str, Path]:
        """Write ``bench.md``, ``bench.json`` and ``bench.png`` into ``out_dir``; return their paths."""
        out = Path(out_dir)
        make_folder(out)
        paths = {"md": out / "bench.md", "json": out / "bench.json", "png": out / "bench.png"}
        paths["md"].write_text(self.to_markdown(command))
        paths["json"].write_text(json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n")
        self.plot(paths["png"])
        return paths


def _patch(color: str, label: str) -> Any:
    from matplotlib.patches import Patch

    return Patch(color=color, label=label)


def _fmt(value: float | None, spec: str = ".0f") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


