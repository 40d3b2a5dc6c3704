r"""Checks a command runs before its first step: outputs, time windows, reach, memory, gains.

Each check raises :class:`wbc.WbcError` with one line naming the option at
fault, so a run that cannot give a useful answer stops before it simulates
(``wbc push --log /proc/run.npz`` is refused at once, not after the run).

The stiffness bound (:func:`stiffness_bound`)
----------------------------------------------
Along an eigenvector of the task-space inertia :math:`\Lambda` (eigenvalue
:math:`m`, a mass [kg]) the Cartesian laws of :mod:`wbc.stacks` with an
isotropic stiffness :math:`K` and damping :math:`D` are a mass-spring-damper,
:math:`m\ddot e + D\dot e + K e = 0`. The controller reads the state at
:math:`t_k = k h` and its torque is held for the period :math:`h`; MuJoCo's
semi-implicit Euler step then gives, with :math:`a = \omega h`,
:math:`\omega = \sqrt{K/m}`, :math:`b = D h / m`,

.. math::

    v_{k+1} = v_k - h\,(\omega^2 e_k + (D/m) v_k), \qquad e_{k+1} = e_k + h\,v_{k+1},

    A = \begin{bmatrix} 1 - a^2 & h(1 - b) \\ -a^2/h & 1 - b \end{bmatrix},
    \qquad \operatorname{tr} A = 2 - a^2 - b, \qquad \det A = 1 - b.

By Jury's test both eigenvalues of :math:`A` lie inside the unit circle iff
:math:`|\det A| < 1` (:math:`0 < b < 2`), :math:`1 - \operatorname{tr} A +
\det A = a^2 > 0` and :math:`1 + \operatorname{tr} A + \det A = 4 - a^2 - 2b >
0`. With the damping ratio :math:`\zeta_m = D / (2\sqrt{K m})` of the mode,
:math:`b = 2\zeta_m a` and the last condition is :math:`a^2 + 4\zeta_m a < 4`:

.. math::

    \omega h < a^\ast(\zeta_m) = 2\left(\sqrt{1 + \zeta_m^2} - \zeta_m\right),
    \qquad K < K^\ast = m \left(\frac{a^\ast}{h}\right)^2,

which also implies :math:`b < 2`. Critically damped (:math:`\zeta_m = 1`),
:math:`a^\ast = 2(\sqrt 2 - 1) \approx 0.83`. The impedance laws (``jt``,
``impedance``) damp with :math:`D = 2\zeta\sqrt K` (unit mass), so
:math:`\zeta_m = \zeta/\sqrt m`; OSC damps every mode at :math:`\zeta`. The
binding mode is the lightest, :math:`m = \lambda_{\min}(\Lambda)`, at the start
pose. Near :math:`K^\ast` the loop is stable but rings (a pole of :math:`A`
tends to :math:`z = -1`, a two-step oscillation), so :data:`STIFFNESS_MARGIN`
keeps the stiffness a run accepts below :math:`K^\ast / 4` (:math:`\omega h`
below half of :math:`a^\ast`, where the discrete poles keep a damping ratio
above about half the continuous one). The arm is not one mass (the other modes
are heavier, hence slower) and the motors clip the torque, so the bound is
the linear loop's about the start pose, checked against real runs in
``tests/test_preflight.py``.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from wbc.robot import Robot

#: The accepted stiffness is at most this fraction of the stability bound :math:`K^\ast`.
STIFFNESS_MARGIN = 0.25


def check_output(option: str, path: str | Path | None) -> None:
    """Refuse an output file whose folder cannot be created or written, before any work.

    Nothing is created: the nearest existing folder on the path must be a
    folder in which a file can be made (probed with a temporary file, removed
    at once), and the path itself must not be a folder. A folder on the path
    that does not exist yet is made when the file is written (:func:`make_folder`
    says so then).

    Raises:
        WbcError: The path cannot be written (the message names ``option``).
    """
    if path is None:
        return
    target = Path(path)
    if target.is_dir():
        msg = f"{option} {str(path)!r} is a folder, not a file"
        raise WbcError(msg)
    parent = target.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        msg = f"{option} {str(path)!r} cannot be written: {str(parent)!r} is a file, not a folder"
        raise WbcError(msg)
    try:
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".wbc-probe-"):
            pass
    except OSError as error:
        msg = f"{option} {str(path)!r} cannot be written: {error.strerror or error} in {str(parent)!r}"
        raise WbcError(msg) from None
    if target.exists() and not os.access(target, os.W_OK):
        msg = f"{option} {str(path)!r} exists and is not writable"
        raise WbcError(msg)


def make_folder(folder: str | Path) -> None:
    """Make ``folder`` (and its parents) if it does not exist, and say so once on stderr.

    Every output of the applications is written through it: a ``--log`` or
    ``--video`` into a folder that does not exist yet makes that folder, in
    the open.
    """
    folder = Path(folder)
    if folder.is_dir():
        return
    folder.mkdir(parents=True, exist_ok=True)
    print(f"wbc: made the folder {str(folder)!r} for the output", file=sys.stderr)


def check_output_folder(option: str, path: str | Path) -> None:
    """Refuse an output folder that is a file or cannot be created or written (nothing is created).

    Raises:
        WbcError: The folder cannot be written (the message names ``option``).
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        msg = f"{option} {str(path)!r} is a file, not a folder"
        raise WbcError(msg)
    check_output(option, folder / "probe")


def check_push_window(start: float, duration: float) -> None:
    """Refuse a push that starts at or after the end of the run.

    Raises:
        WbcError: ``start >= duration`` (the message names ``--push-start``).
    """
    if start >= duration:
        msg = (
            f"--push-start {start:g} s is at or after the end of the run (--duration {duration:g} s): "
            "the push would never act; start it earlier or run longer"
        )
        raise WbcError(msg)


def _chain(robot: Robot) -> list[int]:
    """Pinocchio joint ids from the root to the end-effector frame's joint."""
    model = robot.pin_model
    frame = model.frames[robot.frame(robot.ee_frame)]
    joint = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
    chain = []
    while joint > 0:
        chain.append(int(joint))
        joint = model.parents[joint]
    return chain[::-1]


def reach_bound(robot: Robot) -> tuple[np.ndarray, float]:
    """The shoulder and a bound on how far from it the end effector can be, from the kinematics.

    The shoulder is the origin of the first joint of the chain to the end
    effector, fixed in the world (a fixed base). Walking the chain, an anchor
    point starts there; a joint that leaves the anchor where it is (a
    revolute joint whose axis passes through it: the Panda's second and
    third) keeps it, any other joint adds the distance from the anchor to its
    origin and becomes the anchor, and the end-effector frame adds its
    distance from the last anchor. Each such distance is between two points
    fixed in one link whatever the joints do (every joint skipped in between
    turns about an axis through the anchor), so by the triangle inequality
    their sum (the sum of the link lengths) bounds
    :math:`|x_{ee} - x_{shoulder}|` in every configuration. A prismatic joint
    adds its whole stroke.

    Returns:
        The shoulder's position in the world [m] and the bound [m].
    """
    model = robot.pin_model
    data = model.createData()
    q = pin.neutral(model)
    pin.forwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    fid = robot.frame(robot.ee_frame)
    pin.updateFramePlacement(model, data, fid)
    chain = _chain(robot)
    shoulder = data.oMi[chain[0]].translation.copy()
    anchor, reach = shoulder, 0.0
    for j in chain[1:]:
        joint = model.joints[j]
        origin = data.oMi[j].translation.copy()
        J = pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)[:, joint.idx_v : joint.idx_v + joint.nv]
        moved = J[:3] + np.cross(J[3:].T, anchor - origin).T  # velocity of the anchor per unit joint rate
        if np.all(np.abs(moved) < 1e-9):
            continue
        reach += float(np.linalg.norm(origin - anchor))
        anchor = origin
        if np.any(np.abs(J[:3]) > 1e-9):  # the joint translates its origin: a prismatic stroke
            lo = model.lowerPositionLimit[joint.idx_q : joint.idx_q + joint.nq]
            hi = model.upperPositionLimit[joint.idx_q : joint.idx_q + joint.nq]
            stroke = float(np.sum(hi - lo))
            reach += stroke if math.isfinite(stroke) else math.inf
    reach += float(np.linalg.norm(data.oMf[fid].translation - anchor))
    return shoulder, reach


def farthest_point(reference: Any, shoulder: np.ndarray, duration: float) -> tuple[np.ndarray, float]:
    """The point of the reference farthest from ``shoulder`` over the run, and its distance [m].

    A :class:`wbc.trajectory.Circle` in closed form; any other reference
    sampled over ``[0, duration]`` (every step up to 20,000 samples).
    """
    from wbc.trajectory import Circle

    if isinstance(reference, Circle):
        d = np.asarray(reference.center, dtype=float) - shoulder
        horizontal = np.hypot(d[0], d[1])
        u = np.array([d[0], d[1], 0.0]) / horizontal if horizontal > 0.0 else np.array([1.0, 0.0, 0.0])
        point = np.asarray(reference.center, dtype=float) + reference.radius * u
        return point, float(np.linalg.norm(point - shoulder))
    times = np.linspace(0.0, duration, min(20_000, max(2, int(duration * 1000) + 1)))
    points = np.array([np.asarray(reference(t)[0], dtype=float) for t in times])
    distances = np.linalg.norm(points - shoulder, axis=1)
    i = int(np.argmax(distances))
    return points[i], float(distances[i])


def check_reach(robot: Robot, reference: Any, duration: float, option: str = "--center") -> None:
    """Refuse a reference that leaves the robot's reach (:func:`reach_bound`).

    The bound is necessary, not sufficient: a target within it may still be
    out of reach of the joint ranges (``--start ik`` finds that out for the
    start point).

    Raises:
        WbcError: The reference's farthest point lies beyond the bound (the
            message names ``option``, the distance and the bound).
    """
    shoulder, reach = reach_bound(robot)
    point, distance = farthest_point(reference, shoulder, duration)
    if distance > reach:
        msg = (
            f"{option}: the target passes {distance:.3f} m from the {robot.name}'s shoulder at "
            f"({', '.join(f'{c:.3f}' for c in point)}) m, beyond its reach of {reach:.3f} m "
            f"(the sum of its link lengths from {tuple(round(float(c), 3) for c in shoulder)}); "
            "move the circle in, or --force to run anyway"
        )
        raise WbcError(msg)


#: Bytes a push run keeps per step beyond its log (the figures of merit's temporaries, the file's copy).
LOG_OVERHEAD = 2.0


def log_bytes_per_step(nv: int) -> int:
    """Bytes of :class:`wbc.apps.scenario.RunLog` per step, float64.

    ``t``, four ``(n_v,)`` joint arrays, six ``(3,)`` Cartesian arrays, the
    ``(6,)`` sensor wrench and ``compute_us``.
    """
    return 8 * (1 + 4 * nv + 6 * 3 + 6 + 1)


def soak_bytes_per_step(nv: int) -> int:
    """Bytes of :class:`wbc.apps.soak.SoakLog` per step.

    ``t``, ``q`` and ``tau`` ``(n_v,)``, the error, ``compute_us``, the load
    (float64) and the level (a pointer, then a short string).
    """
    return 8 * (4 + 2 * nv) + 8 + 4 * 8


def available_memory() -> int | None:
    """Memory available to a new allocation [bytes] (``MemAvailable``), or ``None`` where unknown."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_log_memory(
    steps: int, bytes_per_step: int, available: int | None = None, option: str = "--duration"
) -> int:
    """Refuse a run whose in-memory log would take more than half the available memory.

    Returns:
        The estimate [bytes]: ``steps * bytes_per_step * (1 + LOG_OVERHEAD)``.

    Raises:
        WbcError: The estimate exceeds half of ``available`` (default
            :func:`available_memory`); the message gives both.
    """
    estimate = int(steps * bytes_per_step * (1.0 + LOG_OVERHEAD))
    available = available_memory() if available is None else available
    if available is not None and estimate > available // 2:
        msg = (
            f"{option}: {steps:,} steps would keep about {estimate / 2**30:.1f} GiB in memory "
            f"({bytes_per_step} B per step logged, x{1.0 + LOG_OVERHEAD:g} for the figures and the file), "
            f"more than half of the {available / 2**30:.1f} GiB available; run shorter"
        )
        raise WbcError(msg)
    return estimate


def stream_bytes_per_step(nv: int) -> int:
    """Bytes a streamed push run writes to its files per step: :func:`log_bytes_per_step` and the ``(3, 3)`` ``R``."""
    return log_bytes_per_step(nv) + 8 * 9


def free_disk(folder: str | Path) -> tuple[int, int] | None:
    """Free space [bytes] and device of the nearest existing folder on ``folder``'s path, or ``None``."""
    folder = Path(folder).absolute()
    while not folder.exists():
        folder = folder.parent
    try:
        return shutil.disk_usage(folder).free, os.stat(folder).st_dev
    except OSError:
        return None


def check_log_disk(
    steps: int, bytes_per_step: int, log: str | Path | None = None, spill: str | Path | None = None,
    option: str = "--duration",
) -> int:
    """Refuse a streamed run whose files would take more than half the free disk space.

    A run longer than :data:`wbc.apps.stream.CHUNK_STEPS` steps streams its
    log to files in ``spill`` (default the system's temporary folder,
    ``TMPDIR``): ``steps * bytes_per_step``. With a ``log`` the file written
    at the end takes up to as much again (twice for a ``.csv``, text), on its
    own disk.

    Returns:
        The estimate of the streamed files [bytes].

    Raises:
        WbcError: The estimate exceeds half the free space of a disk; the message gives both.
    """
    spilled = int(steps * bytes_per_step)
    needs: dict[Any, list[Any]] = {}
    spill = Path(tempfile.gettempdir() if spill is None else spill)
    for folder, size, what in ((spill, spilled, "streamed log"),
                               (None if log is None else Path(log).absolute().parent,
                                spilled * (2 if str(log).endswith(".csv") else 1), "log file")):
        if folder is None:
            continue
        free = free_disk(folder)
        if free is None:
            continue
        entry = needs.setdefault(free[1], [0, free[0], folder, []])
        entry[0] += size
        entry[3].append(what)
    for size, free, folder, what in needs.values():
        if size > free // 2:
            msg = (
                f"{option}: {steps:,} steps would write about {size / 2**30:.1f} GiB to {str(folder)!r} "
                f"({' and '.join(what)}, {bytes_per_step} B per step), more than half of the "
                f"{free / 2**30:.1f} GiB free there; run shorter (or set TMPDIR to a larger disk)"
            )
            raise WbcError(msg)
    return spilled


def check_video_length(steps: int, dt: float, fps: float, width: int, height: int, chunk: int) -> None:
    """Refuse a video of a run too long to render: one that streams its log (over ``chunk`` steps).

    Each frame draws the path so far (the work grows with the square of the
    length) and a ``.gif`` holds every frame, ``width * height`` bytes, until
    it is written; the video of a run whose log does not stay in memory is
    refused with the estimate.

    Raises:
        WbcError: ``steps > chunk`` (the message names ``--video``).
    """
    if steps <= chunk:
        return
    frames = int(steps * dt * fps)
    msg = (
        f"--video: a {steps * dt:g} s run renders {frames:,} frames at {fps:g} frames/s, each drawing the path "
        f"so far (a .gif holds them all: about {frames * width * height / 2**30:.1f} GiB); videos are for runs "
        f"up to {chunk * dt:g} s, whose log stays in memory: render a shorter run"
    )
    raise WbcError(msg)


def lightest_task_mass(robot: Robot, q: np.ndarray) -> float:
    r"""The lightest mass of the end effector's translational task-space inertia at ``q`` [kg].

    :math:`\lambda_{\min}(\Lambda)`, :math:`\Lambda = (J M^{-1} J^T)^{-1}`.
    """
    fid = robot.frame(robot.ee_frame)
    state = robot.compute_state(q, np.zeros(robot.nv), (fid,))
    J = state.frame(fid).jacobian[:3]
    inverse = J @ np.linalg.solve(state.M, J.T)  # Λ^-1
    return float(1.0 / np.max(np.linalg.eigvalsh(inverse)))


def stiffness_bound(mass: float, dt: float, damping_ratio: float = 1.0, unit_mass_damping: bool = True) -> float:
    r"""The stiffness :math:`K^\ast` [N/m] at which the sampled loop of one mode turns unstable.

    Args:
        mass: The mode's mass :math:`m` [kg] (:func:`lightest_task_mass`).
        dt: Control period :math:`h` [s].
        damping_ratio: :math:`\zeta` of the law.
        unit_mass_damping: The law damps with :math:`2\zeta\sqrt K` (the
            impedance laws) rather than :math:`2\zeta\sqrt{K m}` (OSC).

    Returns:
        :math:`m\,(a^\ast/h)^2`, :math:`a^\ast = 2(\sqrt{1+\zeta_m^2} - \zeta_m)`
        (the module's derivation).
    """
    zeta = damping_ratio / math.sqrt(mass) if unit_mass_damping else damping_ratio
    a_star = 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta)
    return mass * (a_star / dt) ** 2


def stiffness_report(
    robot: Robot, q: np.ndarray | None, kp: float, controller: str, damping_ratio: float = 1.0
) -> dict[str, float]:
    r"""The stiffness bound of ``controller`` at pose ``q`` (``None``: the home), as :func:`check_stiffness` returns it."""
    q = robot.home if q is None else q
    mass = lightest_task_mass(robot, q)
    unstable = stiffness_bound(mass, robot.dt, damping_ratio, unit_mass_damping=not controller.startswith("osc"))
    return {
        "lambda_min_kg": mass,
        "omega_rad_s": math.sqrt(kp / mass),
        "omega_dt": math.sqrt(kp / mass) * robot.dt,
        "kp_unstable": unstable,
        "kp_max": STIFFNESS_MARGIN * unstable,
    }


def check_stiffness(
    robot: Robot, q0: np.ndarray | None, kp: float, controller: str, damping_ratio: float = 1.0
) -> dict[str, float]:
    r"""Refuse a stiffness the sampled loop cannot hold at the robot's control period.

    Returns:
        ``lambda_min_kg``, ``omega_rad_s`` (:math:`\sqrt{K_p/\lambda_{\min}}`),
        ``omega_dt``, ``kp_unstable`` (:math:`K^\ast`) and ``kp_max``
        (:data:`STIFFNESS_MARGIN` of it).

    Raises:
        WbcError: ``kp`` above ``kp_max`` (the message names ``--kp`` and both bounds).
    """
    report = stiffness_report(robot, q0, kp, controller, damping_ratio)
    mass, unstable = report["lambda_min_kg"], report["kp_unstable"]
    if kp > report["kp_max"]:
        msg = (
            f"--kp {kp:g} N/m is more than the {controller} loop holds at {robot.dt * 1000:g} ms on the "
            f"{robot.name}: the lightest task-space mass at the start is {mass:.3g} kg, so omega = "
            f"sqrt(Kp/m) = {report['omega_rad_s']:.4g} rad/s, omega*dt = {report['omega_dt']:.3g}; the "
            f"sampled loop is unstable from Kp = {unstable:.4g} N/m and rings from {report['kp_max']:.4g} N/m "
            "(the accepted maximum); lower --kp, or --force to run anyway"
        )
        raise WbcError(msg)
    return report
