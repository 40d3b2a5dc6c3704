"""Apply small deliberate bugs to a copy of the repository, one at a time, and see which tests catch them.

Each mutation is a one-line change a real bug could make (a sign flipped, a
bias term dropped, a bound off by one step, a constant times ten), with the
tests that ought to fail. The script copies the working tree (uncommitted
changes included, ``.git`` and caches left out) into a temporary folder,
checks that the tests pass there unmutated, then for each mutation edits the
copy, runs its tests with ``PYTHONPATH`` on the copy, and puts the file back.
The real tree is never written to. A mutation of a file numba compiles
into the cached kernels (``wbc/kernels/``, and the
modules whose constants they read) runs on an empty numba cache, since numba
would keep serving a kernel compiled from the unmutated callee; the unmutated
cache (and the file's timestamp) is put back afterwards.

A mutation whose text no longer matches (the code moved) is an ``error`` row,
never skipped: update its ``old`` text (each target is one exact line, easy
to find again). Each mutation names its unit tests and, where a
scenario should show the bug too, its end-to-end tests; each group runs
until its first failure. A mutation is ``caught`` when a test of either group
fails, ``survived`` when they all pass.

Not part of the default test run (it takes minutes). Usage::

    python benchmarks/mutations.py                     # every mutation, a Markdown table
    python benchmarks/mutations.py --list              # names and targets only
    python benchmarks/mutations.py --only osc-damping-sign-general h-dropped-compiled
    python benchmarks/mutations.py --json results.json # the rows as JSON too
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: numba's cache in the copy (``NUMBA_CACHE_DIR`` of every test run there).
NUMBA_CACHE = ".numba-cache"
#: The folder holding the package (a mutation's ``file`` is relative to it: ``wbc/...``).
SOURCE = "src"

#: The push scenario per controller (through the compiled step, as ``wbc push`` builds the stacks)
#: and per path (the general path's KKT shortcut and the solver), end to end.
SCENARIOS = ("tests/test_scenarios.py",)
#: The same scenario on the general path and the solver only (``compiled=False``).
SCENARIO_PATHS = ("tests/test_scenarios.py::test_every_path_gives_the_push_figures",)
#: The 10 N hybrid wipe's figures and its limits, end to end.
WIPE = (
    "tests/test_wipe.py::test_hybrid_holds_the_force_and_the_path[10.0]",
    "tests/test_wipe.py::test_limits_sensor_and_contacts[hybrid10]",
)
#: Unit tests: the QP against the closed forms with no limit (the compiled step, the KKT
#: shortcut and every solver, each case asserting which path it reached).
CLOSED_FORM_OSC = "tests/test_closed_form.py::test_osc_qp_is_closed_form_osc_without_limits"
CLOSED_FORM_IMPEDANCE = "tests/test_closed_form.py::test_impedance_qp_is_the_jt_law_without_limits"
#: Unit tests: the compiled step against the reference path, step by step.
COMPILED = "tests/test_compiled_step.py"
#: The legs' unit tests: the contact QP against its closed forms (ABA, the centroidal momentum),
#: the compiled contact step against the reference path, the friction pyramid against the cone.
CONTACT_QP = "tests/test_contact_qp.py"
COMPILED_CONTACT = "tests/test_compiled_contact.py"
CONE = "tests/test_friction_cone.py"
#: The legs end to end: the Go2 standing on forces MuJoCo agrees with, the G1 pushed.
STAND = (
    "tests/test_balance.py::test_the_go2_stands_still_for_five_seconds_on_forces_mujoco_agrees_with",
    "tests/test_balance.py::test_the_g1_in_double_support_takes_a_100_newton_push_on_the_pelvis",
)
#: The Go2's trot end to end.
TROT = ("tests/test_walk_cli.py",)


@dataclass(frozen=True)
class Mutation:
    """One deliberate bug.

    Attributes:
        name: Short name (the table's first column).
        file: Path of the file to edit, relative to :data:`SOURCE` (``wbc/...``).
        old: The exact text to replace; it must occur exactly once.
        new: Its replacement.
        unit: pytest node ids (files, or ``file::test``) of the unit tests that ought to catch it.
        scenario: node ids of the end-to-end tests that ought to catch it too (may be empty).
        why: What the bug is, in a few words.
    """

    name: str
    file: str
    old: str
    new: str
    unit: tuple[str, ...]
    scenario: tuple[str, ...]
    why: str


MUTATIONS = [
    # --- the eight of the issue ------------------------------------------------------------
    Mutation(
        "osc-damping-sign-general", "wbc/tasks/osc_task.py",
        "J, self.jacobian_dot_v(ee), state.M_inv, e, ed, xdd_d, self.stiffness, self.damping_ratio,",
        "J, self.jacobian_dot_v(ee), state.M_inv, e, ed, xdd_d, self.stiffness, -self.damping_ratio,",
        (CLOSED_FORM_OSC,), (*SCENARIO_PATHS,),
        "OSC task-space damping with its sign flipped on the reference path (OSCTask.compute_residual)",
    ),
    Mutation(
        "osc-damping-sign-compiled", "wbc/kernels/assembly.py",
        "            osc_terms_into(J, jdv[:dim], Minv, e, ed, xdd, K, params[p + CARTESIAN_RATIO], D_fixed, b[row:row + dim], F, Lam,\n",
        "            osc_terms_into(J, jdv[:dim], Minv, e, ed, xdd, K, -params[p + CARTESIAN_RATIO], D_fixed, b[row:row + dim], F, Lam,\n",
        (CLOSED_FORM_OSC, COMPILED), (*SCENARIOS,),
        "OSC task-space damping with its sign flipped in the compiled step (assemble_step)",
    ),
    Mutation(
        "osc-damping-sign-kernel", "wbc/kernels/task_terms.py",
        "        F[i] = K[i] * e[i] + Ded[i]\n", "        F[i] = K[i] * e[i] - Ded[i]\n",
        (CLOSED_FORM_OSC,), (*SCENARIOS,),
        "OSC task-space damping with its sign flipped in osc_terms (both paths)",
    ),
    Mutation(
        "h-dropped-compiled", "wbc/kernels/assembly.py",
        "                tau[i] += h[i]\n", "                tau[i] += 0.0\n",
        (CLOSED_FORM_OSC, CLOSED_FORM_IMPEDANCE, COMPILED), (*SCENARIOS,),
        "the bias h (gravity, Coriolis) left out of the compiled step's torque (assemble_step)",
    ),
    Mutation(
        "h-dropped-general", "wbc/formulation.py",
        "                return ddq, state.M @ ddq + state.h, (), ()  # type: ignore[union-attr, operator]\n",
        "                return ddq, state.M @ ddq, (), ()  # type: ignore[union-attr, operator]\n",
        (CLOSED_FORM_OSC, CLOSED_FORM_IMPEDANCE), (*SCENARIOS, *WIPE),
        "the bias h left out of the reference path's torque, tau = M ddq + h (FixedBase.solve)",
    ),
    Mutation(
        "viable-bound-off-by-one", "wbc/kernels/limits.py",
        "            disc = a * (a * dt2 * dt2 - 4.0 * dt2 * dt * vel + 8.0 * dt2 * gap)\n",
        "            disc = a * (a * dt2 * dt2 - 4.0 * dt2 * dt * vel + 8.0 * dt2 * (gap + dt * vel))\n",
        ("tests/test_limits.py", "tests/test_outside_limits.py"), (),
        "the viability bound taken one step early (the gap one step of travel too large)",
    ),
    Mutation(
        "rate-clip-box-general", "wbc/limits/torque_limit.py",
        "        banded = self.rate is not None and self.previous is not None\n        return clip_to_band(",
        "        banded = False\n        return clip_to_band(",
        ("tests/test_torque_rate.py", "tests/test_properties_fallback.py", "tests/test_fallback.py"), (),
        "the last-line torque clip reduced to the box, no torque-rate band (TorqueLimit.clip)",
    ),
    Mutation(
        "rate-band-box-compiled", "wbc/limits/torque_limit.py",
        "        out[2 * n] = 0.0 if self.rate is None else 1.0\n",
        "        out[2 * n] = 0.0\n",
        (COMPILED, "tests/test_torque_rate.py"), (*SCENARIOS,),
        "the compiled step's torque-rate band reduced to the box (its rows and its clip read this flag)",
    ),
    Mutation(
        "hybrid-p-term-sign", "wbc/tasks/hybrid_force_task.py",
        "self.force_target + self.force_kp * error", "self.force_target - self.force_kp * error",
        ("tests/test_hybrid_force.py",), (*WIPE,),
        "the hybrid force law's proportional term with its sign flipped",
    ),
    Mutation(
        "mean-error-window", "wbc/apps/log.py",
        "before = self.window(min(1.0, self.push.start), self.push.start)",
        "before = self.window(0.0, self.push.start)",
        (), (*SCENARIOS,),
        "the mean tracking error taken from t = 0 (start-up included) instead of 1 s",
    ),
    Mutation(
        "deceleration-x10", "wbc/robots/panda.py",
        "np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])", "np.array([15.0, 75.0, 10.0, 12.5, 15.0, 20.0, 20.0])",
        ("tests/test_robot_constants.py",), (),
        "the datasheet deceleration of joint 2, 7.5 -> 75 rad/s²",
    ),
    # --- more ------------------------------------------------------------------------------
    Mutation(
        "impedance-damping-sign-compiled", "wbc/kernels/assembly.py",
        "                F[i] = K[i] * e[i] + params[p + CARTESIAN_DAMPING + i] * ed[i]\n",
        "                F[i] = K[i] * e[i] - params[p + CARTESIAN_DAMPING + i] * ed[i]\n",
        (CLOSED_FORM_IMPEDANCE, COMPILED), (*SCENARIOS,),
        "the impedance task's Cartesian damping with its sign flipped in the compiled step",
    ),
    Mutation(
        "jt-joint-damping-sign", "wbc/baselines/jt_impedance.py",
        "        return J.T @ F - self.joint_damping * v + h\n",
        "        return J.T @ F + self.joint_damping * v + h\n",
        ("tests/test_jt_impedance.py",), (*SCENARIOS,),
        "the lab's law (wbc push --controller jt) with its joint damping pushing instead of damping",
    ),
    Mutation(
        "jt-null-space-joint-damping-sign", "wbc/baselines/jt_impedance.py",
        "        tau = J.T @ F - self.joint_damping * v + state.h\n",
        "        tau = J.T @ F + self.joint_damping * v + state.h\n",
        ("tests/test_jt_impedance.py",), (),
        "the same sign flip in the lab's law with a null-space posture (JTImpedance.compute)",
    ),
    Mutation(
        "osc-critical-damping-halved", "wbc/kernels/task_terms.py",
        "            gain = 2.0 * zeta * math.sqrt(K[0])\n",
        "            gain = 1.0 * zeta * math.sqrt(K[0])\n",
        (CLOSED_FORM_OSC,), (*SCENARIOS,),
        "critical damping 2 zeta sqrt(K) halved in osc_terms (both paths)",
    ),
    Mutation(
        "feed-forward-sign", "wbc/trajectory.py",
        "        xdd = np.array([-r * omega * omega * c, -r * omega * omega * s, 0.0])\n",
        "        xdd = np.array([r * omega * omega * c, r * omega * omega * s, 0.0])\n",
        (), (*SCENARIOS,),
        "the circle's centripetal acceleration (OSC feed-forward) pointing outward",
    ),
    Mutation(
        "hybrid-force-damping-sign", "wbc/tasks/hybrid_force_task.py",
        "            - self.force_damping[self.axes] * velocity\n", "            + self.force_damping[self.axes] * velocity\n",
        ("tests/test_hybrid_force.py",), (*WIPE,),
        "the hybrid force law's damping along the normal with its sign flipped",
    ),
    Mutation(
        "armature-x10", "wbc/robots/panda.py",
        "DEFAULT_ARMATURE = 0.1\n", "DEFAULT_ARMATURE = 1.0\n",
        ("tests/test_robot_constants.py",), (),
        "the rotor inertia at every joint ten times Menagerie's",
    ),
    # --- the legs (issue 31, item 5) ---------------------------------------------------------
    Mutation(
        "friction-pyramid-wide", "wbc/contacts.py",
        "        return self.mu / math.sqrt(2.0)\n", "        return self.mu\n",
        (CONE, CONTACT_QP), (*STAND,),
        "the friction pyramid's edges at mu instead of mu/sqrt(2): corners outside the stated cone",
    ),
    Mutation(
        "contact-force-sign-base-compiled", "wbc/kernels/contact.py",
        "            A0[i, nv + f] = -Jc[f, i]\n", "            A0[i, nv + f] = Jc[f, i]\n",
        (CONTACT_QP, COMPILED_CONTACT), (*STAND,),
        "the contact force entering the base's Newton-Euler rows with its sign flipped (compiled step)",
    ),
    Mutation(
        "contact-force-sign-base-general", "wbc/contact_qp.py",
        "        A[:6, nv:] = -state.Jc[:, :6].T\n", "        A[:6, nv:] = state.Jc[:, :6].T\n",
        (CONTACT_QP,), (),
        "the contact force entering the base's Newton-Euler rows with its sign flipped (reference path)",
    ),
    Mutation(
        "contact-drift-dropped-compiled", "wbc/kernels/contact.py",
        "            rhs[f0 + i] = -drift[i] - kp * (position - params[p + CONTACT_ANCHOR + i]) - kd * Jv\n",
        "            rhs[f0 + i] = - kp * (position - params[p + CONTACT_ANCHOR + i]) - kd * Jv\n",
        (CONTACT_QP, COMPILED_CONTACT), (*STAND,),
        "Jdot v dropped from a contact point's constraint (compiled step)",
    ),
    Mutation(
        "contact-drift-dropped-general", "wbc/contacts.py",
        "        error = position - self.anchor[0]\n        rhs = -drift - self.kp * error - self.kd * (J @ v)\n",
        "        error = position - self.anchor[0]\n        rhs = - self.kp * error - self.kd * (J @ v)\n",
        (CONTACT_QP, "tests/test_contact_inverse_dynamics.py"), (),
        "Jdot v dropped from a point contact's constraint (reference path)",
    ),
    Mutation(
        "quaternion-order-to-mujoco", "wbc/robot.py",
        "        qpos = np.concatenate([q[:3], [q[6], q[3], q[4], q[5]], q[7:]])\n",
        "        qpos = np.concatenate([q[:3], [q[3], q[4], q[5], q[6]], q[7:]])\n",
        ("tests/test_legged_models.py",), (*STAND,),
        "Pinocchio's (x, y, z, w) handed to MuJoCo unreordered",
    ),
    Mutation(
        "quaternion-order-from-mujoco", "wbc/robot.py",
        "        w, x, y, z = qpos[3:7]\n", "        x, y, z, w = qpos[3:7]\n",
        ("tests/test_legged_models.py",), (*STAND,),
        "MuJoCo's (w, x, y, z) read as Pinocchio's (x, y, z, w)",
    ),
    Mutation(
        "com-jacobian-base-frame-compiled", "wbc/kernels/contact.py",
        "                    Ax[i, j] = Jcom[i, j]\n",
        "                    Ax[i, j] = Rb[0, i] * Jcom[0, j] + Rb[1, i] * Jcom[1, j] + Rb[2, i] * Jcom[2, j]\n",
        (COMPILED_CONTACT, CONTACT_QP), (*STAND,),
        "the CoM task's Jacobian expressed in the base's frame, not the world's (compiled step)",
    ),
    Mutation(
        "com-jacobian-base-frame-general", "wbc/floating_state.py",
        "        self.com_jacobian = pin.jacobianCenterOfMass(model, data, False).copy()\n",
        "        self.com_jacobian = (data.oMi[1].rotation.T @ pin.jacobianCenterOfMass(model, data, False)).copy()\n",
        (CONTACT_QP, "tests/test_com_task_oracle.py"), (),
        "the CoM Jacobian expressed in the base's frame, not the world's (reference path)",
    ),
    Mutation(
        "swing-target-base-frame", "wbc/walker.py",
        "        return self.raibert(hip, velocity, np.asarray(command, dtype=float) * np.ones(2), gait.stance_duration,\n",
        "        return -base + self.raibert(hip, velocity, np.asarray(command, dtype=float) * np.ones(2), gait.stance_duration,\n",
        ("tests/test_walk_walker.py", "tests/test_walk_swing_task.py"), (*TROT,),
        "a swing foot's touchdown target in the base's frame (relative to it), not the world's",
    ),
    Mutation(
        "touchdown-one-step-late", "wbc/locomotion/contact_events.py",
        "        contact = [f > self._force or (h <= self._height and abs(w) <= self._speed) for f, h, w in zip(force, z, zd)]\n",
        "        contact, self._seen = getattr(self, '_seen', [False] * len(force)), "
        "[f > self._force or (h <= self._height and abs(w) <= self._speed) for f, h, w in zip(force, z, zd)]\n",
        ("tests/test_locomotion_contact_events.py", "tests/test_walk_walker.py"), (*TROT,),
        "a measured touchdown taken one control step after the step that measured it",
    ),
]


def copy_tree(destination: Path) -> None:
    """Copy the working tree to ``destination``, without Git data, virtual environments or caches."""
    shutil.copytree(
        ROOT, destination,
        ignore=shutil.ignore_patterns(".git", ".venv", "__pycache__", ".hypothesis", ".pytest_cache", "*.egg-info"),
    )


def run_tests(tree: Path, nodes: tuple[str, ...] | list[str], timeout: float) -> tuple[int, list[str], str]:
    """Run pytest on ``tree`` (stopping at the first failure); return its exit code, the failing tests, its output's tail."""
    env = {**os.environ, "PYTHONPATH": str(tree / SOURCE), "NUMBA_CACHE_DIR": str(tree / NUMBA_CACHE)}
    command = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-rf", *nodes]
    try:
        done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return -1, [], f"timed out after {timeout:.0f} s"
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", done.stdout, re.MULTILINE)
    return done.returncode, failed, done.stdout[-2000:]


def apply(tree: Path, mutation: Mutation) -> str | None:
    """Edit the copy; return the original text (to restore), or ``None`` if ``old`` does not occur exactly once."""
    path = tree / SOURCE / mutation.file
    if not path.is_file():
        return None
    text = path.read_text()
    if text.count(mutation.old) != 1:
        return None
    path.write_text(text.replace(mutation.old, mutation.new))
    return text


def compiled_sources(tree: Path) -> set[str]:
    """Files whose code ends up in numba's cached kernels: the modules with ``@njit`` and the ``wbc`` modules they import.

    numba checks a cached kernel against its own file only (its timestamp and
    size), not against the files of the kernels and constants it calls: a
    mutation of ``wbc/kernels/task_terms.py`` would leave the cached
    ``wbc/kernels/assembly.py`` kernels unmutated. A mutation of one of these
    files therefore runs on an empty cache (numba compiles the kernels again,
    about a minute).
    """
    found: set[str] = set()
    for path in (tree / SOURCE / "wbc").rglob("*.py"):
        text = path.read_text()
        if "@njit" not in text:
            continue
        found.add(path.relative_to(tree / SOURCE).as_posix())
        for module in re.findall(r"^from (wbc[\w.]*) import", text, re.MULTILINE):
            stem = module.replace(".", "/")
            found.add(f"{stem}/__init__.py" if (tree / SOURCE / stem).is_dir() else f"{stem}.py")
    return found


def covered(nodes: set[str]) -> list[str]:
    """``nodes`` without those another one already selects (a file and a test in it), sorted."""
    return sorted(
        n for n in nodes
        if not any(m != n and n.startswith((m + "::", m + "[")) for m in nodes)
    )


def verdict(code: int, failed: list[str], tail: str) -> str:
    """One cell of the table: what a group of tests did with a mutation."""
    if code == 0:
        return "survived"
    if code == 1:
        return "caught by " + ", ".join(f.split("::")[-1] for f in failed[:1])
    last = tail.strip().splitlines()[-1] if tail.strip() else ""
    return f"error (pytest exit {code}: {last})"


def run(mutations: list[Mutation], timeout: float, baseline: bool = True) -> list[dict]:
    """Run every mutation on a fresh copy; return one row per mutation."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="wbc-mutations-") as tmp:
        tree = Path(tmp) / "repo"
        copy_tree(tree)
        cache = tree / NUMBA_CACHE
        pristine = Path(tmp) / "numba-cache-unmutated"
        kernels = compiled_sources(tree)
        if baseline:
            union = covered({node for m in mutations for node in (*m.unit, *m.scenario)})
            start = time.perf_counter()
            code, failed, tail = run_tests(tree, union, timeout * 4)
            if code != 0:
                print(f"the tests fail on the unmutated copy (exit {code}): {failed}\n{tail}", file=sys.stderr)
                raise SystemExit(1)
            print(f"baseline: {len(union)} test groups pass unmutated ({time.perf_counter() - start:.0f} s)",
                  file=sys.stderr)
            if cache.is_dir():
                shutil.copytree(cache, pristine)
        for mutation in mutations:
            start = time.perf_counter()
            row = {"name": mutation.name, "file": mutation.file, "unit": "-", "scenario": "-"}
            path = tree / SOURCE / mutation.file
            stat = path.stat() if path.is_file() else None
            original = apply(tree, mutation)
            if original is None:
                row.update(result="error", unit="text not found exactly once: update the mutation", seconds=0.0)
                rows.append(row)
                continue
            compiled = mutation.file in kernels
            if compiled:
                shutil.rmtree(cache, ignore_errors=True)
            try:
                for group in ("unit", "scenario"):
                    nodes = getattr(mutation, group)
                    if nodes:
                        row[group] = verdict(*run_tests(tree, nodes, timeout))
            finally:
                path.write_text(original)
                # The original timestamp too, so that the unmutated cache is valid again.
                os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
                if compiled:
                    shutil.rmtree(cache, ignore_errors=True)
                    if pristine.is_dir():
                        shutil.copytree(pristine, cache)
            cells = [row[g] for g in ("unit", "scenario") if row[g] != "-"]
            if any(c.startswith("error") for c in cells):
                row["result"] = "error"
            elif any(c.startswith("caught") for c in cells):
                row["result"] = "caught"
            else:
                row["result"] = "survived"
            row["seconds"] = round(time.perf_counter() - start, 1)
            rows.append(row)
            print(f"{mutation.name}: {row['result']} ({row['seconds']} s): {row['unit']} | {row['scenario']}",
                  file=sys.stderr, flush=True)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| mutation | file | result | unit tests | scenario tests | time [s] |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(
            f"| `{row['name']}` | `{row['file']}` | {row['result']} | {row['unit']} | {row['scenario']} "
            f"| {row['seconds']:.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run these mutations only")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    parser.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    parser.add_argument("--timeout", type=float, default=900.0, help="time limit of one pytest run [s]")
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of the tests")
    args = parser.parse_args(argv)
    chosen = MUTATIONS
    if args.only:
        unknown = sorted(set(args.only) - {m.name for m in MUTATIONS})
        if unknown:
            parser.error(f"unknown mutation(s) {unknown}; known: {[m.name for m in MUTATIONS]}")
        chosen = [m for m in MUTATIONS if m.name in args.only]
    if args.list:
        for m in chosen:
            path = ROOT / m.file
            found = path.read_text().count(m.old) if path.is_file() else 0
            state = "ok" if found == 1 else f"TEXT FOUND {found} TIMES"
            print(f"{m.name:30s} {m.file:32s} {state:5s} {m.why}")
        return 0
    rows = run(chosen, args.timeout, baseline=not args.no_baseline)
    print(table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0 if all(row["result"] == "caught" for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
