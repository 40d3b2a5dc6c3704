"""The push scenario live, in MuJoCo's passive viewer: real time, pushable with the mouse.

The simulation is stepped here, paced to the wall clock by :class:`Pacer`,
and the viewer only draws it (``mujoco.viewer.launch_passive``). Each
``sync`` hands the viewer the state and takes back its mouse perturbation:
MuJoCo's viewer writes the force of a Ctrl + right-drag (translate) or
Ctrl + left-drag (rotate) on a selected body (double-click it) into
``data.xfrc_applied``, and :class:`LiveSession` adds it to the step's
wrenches, beside the scenario's push. Grab the hand and feel the stiffness.

Keys (beside the viewer's own): Up / Down multiply / divide Kp by √2
(:data:`KP_RANGE` bounds it), Page Up / Page Down switch to the next /
previous controller, Enter pushes again (the scenario's push, from now).
The target circle (green), the last seconds of the flange's path (orange),
the push (red arrow) and the controller, Kp and real-time factor (top left)
are drawn into the viewer; its side panels start hidden (Tab and Shift + Tab
show them) so the arm has the window, and shadows off (the Rendering panel
turns them on), as in the video: in software OpenGL (what Xvfb offers) they
cut the frame rate several-fold.

Two things about MuJoCo's passive viewer shape :func:`run_viewer`. Its
window lives on a daemon thread of its own, which Python does not wait for:
a process that returns from the loop while that thread is still drawing
runs ``glfw.terminate`` (registered with ``atexit``) under it, and the
thread's next ``glXSwapBuffers`` hits a destroyed window (``GLXBadDrawable``;
Xlib's error handler then exits from that thread and the process hangs). So
:func:`run_viewer` closes the viewer and joins its threads before it
returns. And ``Handle.set_texts`` waits for the render thread to take the
previous text, one rendered frame (tens of ms in software OpenGL): the
overlay is handed over by a thread of its own (:class:`OverlayFeed`) so the
simulation loop keeps to the wall clock.

``--log`` records the live run (:class:`LiveLog`): per step the controller,
Kp, the flange and its target, the push and the mouse's force.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import os
import sys
import threading
import time
import warnings
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from wbc import stacks
from wbc.apps.live_log import LIVE_CHUNK_STEPS, LiveLog  # noqa: F401 - re-exported: the log of wbc.apps.viewer
from wbc.apps.runner import Hook, Runner
from wbc.baselines import ClosedFormOSC, JTImpedance
from wbc.exceptions import WbcError
from wbc.qp_controller import QPController
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.apps.scenario import Push
    from wbc.apps.video import View
    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference

logger = logging.getLogger(__name__)

#: Lowest and highest Kp the keys can reach [N/m].
KP_RANGE = (50.0, 20000.0)
#: GLFW key codes the session answers (the viewer passes every key press to its callback).
KEY_UP, KEY_DOWN, KEY_PAGE_UP, KEY_PAGE_DOWN, KEY_ENTER = 265, 264, 266, 267, 257
#: Viewer frames per second of wall time.
FRAME_RATE = 60.0
#: Length of the flange path drawn behind it [s].
TRAIL_S = 2.0
#: Longest wait for the viewer's threads to end once it is closed [s].
CLOSE_TIMEOUT_S = 10.0
#: Longest wait for the viewer's first frame before the simulation starts anyway [s].
LOAD_TIMEOUT_S = 60.0


class NoDisplay(WbcError):
    """The live viewer cannot open a window: no display, or GLFW cannot reach it."""


def check_display() -> None:
    """Make sure a window can be opened, before the viewer's thread tries (and would hang).

    ``launch_passive`` starts GLFW on a thread of its own; where GLFW cannot
    start, that thread dies and the call waits for it forever. So GLFW is
    started here first.

    Raises:
        NoDisplay: No ``DISPLAY`` or ``WAYLAND_DISPLAY`` (Linux and other X11
            systems), or GLFW fails to start on it.
    """
    hint = "render offscreen instead with --video FILE.mp4"
    if sys.platform.startswith("linux") or sys.platform.startswith("freebsd"):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            msg = f"the live viewer needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; {hint}"
            raise NoDisplay(msg)
    try:
        import glfw
    except ImportError as error:  # pragma: no cover - glfw is a dependency of mujoco's viewer
        msg = f"the live viewer needs glfw ({error}); {hint}"
        raise NoDisplay(msg) from None
    with warnings.catch_warnings():  # glfw reports its errors as warnings, then returns False
        warnings.simplefilter("ignore")
        started = glfw.init()
    if not started:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "this machine"
        msg = f"the live viewer could not open a window on {where} (GLFW failed to start); {hint}"
        raise NoDisplay(msg)


class Pacer:
    """Keeps simulated time in step with the wall clock.

    Each viewer frame asks :meth:`steps_due` how many control steps bring the
    simulation up to the wall clock (times ``speed``). A simulation slower
    than real time is not chased for ever: beyond ``max_lag`` of wall time
    behind, the pacer lets the lag go (and counts it in :attr:`dropped`).

    Args:
        dt: Control period [s].
        speed: Simulated seconds per wall second (1: real time).
        max_lag: Largest lag made up for [s].
        clock: Wall clock [s] (``time.perf_counter``; a fake one in tests).
    """

    def __init__(self, dt: float, speed: float = 1.0, max_lag: float = 0.1,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if not (dt > 0.0 and speed > 0.0 and max_lag > 0.0):
            msg = f"Pacer needs dt, speed and max_lag > 0, got {dt!r}, {speed!r}, {max_lag!r}"
            raise WbcError(msg)
        self.dt, self.speed, self.max_lag, self.clock = dt, speed, max_lag, clock
        self._origin = clock()
        self._sim_origin = 0.0
        #: Wall time given up because the simulation was slower than real time [s].
        self.dropped = 0.0

    def steps_due(self, sim_time: float) -> int:
        """Control steps to run now so that ``sim_time`` [s] catches up with the wall clock."""
        wall = self.clock() - self._origin
        behind = (self._sim_origin + wall * self.speed) - sim_time
        if behind > self.max_lag * self.speed:
            self.dropped += behind / self.speed - self.max_lag
            self._sim_origin -= behind - self.max_lag * self.speed
            behind = self.max_lag * self.speed
        return max(0, math.floor(behind / self.dt + 1e-9))

    def real_time_factor(self, sim_time: float) -> float:
        """Simulated seconds per wall second so far."""
        wall = self.clock() - self._origin
        return sim_time / wall if wall > 0.0 else float("nan")


class _LiveHook(Hook):
    """The live session's part of each step: its push and the mouse's wrenches, then the trail."""

    def __init__(self, session: LiveSession) -> None:
        self.session = session

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.session.arm(runner, t)

    def command(self, runner: Runner, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """Stop the run on a torque that is not finite (a closed-form law given a NaN target): MuJoCo would take it."""
        tau = np.asarray(tau, dtype=float)
        if not np.all(np.isfinite(tau)):
            runner.fail(t, FloatingPointError(f"the controller returned a torque that is not finite: {tau}"))
        return tau

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        self.session.record(t, q)


class LiveSession:
    """The push scenario as a live loop: controller switching, Kp keys, mouse perturbation.

    Runs without a viewer too (the tests drive it): :meth:`advance` steps the
    simulation with the wrenches it is given, :meth:`key` answers a key.

    Args:
        robot: The robot.
        controller: Command-line controller name (``jt``, ``impedance``, ...).
        kp: Stiffness [N/m].
        reference: End-effector reference.
        push: The scenario's push (and Enter's).
        solver: QP solver for ``impedance`` / ``osc``.
        q0: Start configuration [rad]; ``None`` for the home.
        posture_stiffness: The QP stacks' null-space posture [N·m/rad];
            ``None`` for the registry's default.
        log: Record every step here; ``None`` not to.
        force: Let the Up key raise Kp past the stiffness the sampled loop
            holds (:func:`wbc.apps.checks.stiffness_report`); without it such
            a raise is refused, Kp kept, and :attr:`notice` says so.
    """

    def __init__(self, robot: Robot, controller: str, kp: float, reference: Reference, push: Push,
                 solver: str = "proxsuite", q0: np.ndarray | None = None,
                 posture_stiffness: float | None = None, log: LiveLog | None = None, force: bool = False) -> None:
        names = stacks.names("push")
        if controller not in names:
            msg = f"unknown controller {controller!r}; available: {', '.join(names)}"
            raise WbcError(msg)
        self.robot, self.reference, self.push, self.solver = robot, reference, push, solver
        self.posture_stiffness = posture_stiffness
        self.controllers = names
        self.controller_name = controller
        self.kp = float(kp)
        self.log = log
        self.force = bool(force)
        #: The last refused (or forced) Kp raise, shown in the overlay; ``None`` if none.
        self.notice: str | None = None
        self._rows: dict[str, np.ndarray] | None = None
        self._row = 0
        self._xfrc: np.ndarray | None = None
        self._running = False
        self.runner = Runner(robot, self._build(), hooks=[_LiveHook(self)], q0=q0, catch_errors=True)
        self._running = True
        self.sim = self.runner.sim
        self.sim.set_push(push.force, push.body or robot.push_body, push.offset)
        self.runner.start()
        self.lock = threading.Lock()
        self._pending: list[int] = []
        n_trail = int(TRAIL_S / self.sim.timestep)
        self.trail = np.full((n_trail, 3), np.nan)
        self._trail_at = 0
        #: Force of the mouse on the arm (whichever body it holds) the last step, world frame [N] (zero if none).
        self.mouse_force = np.zeros(3)
        #: Why the session stopped (the time and the error), or ``None`` while it runs.
        self.error: str | None = None

    def _build(self) -> Controller:
        qp = stacks.entry(self.controller_name).qp
        controller = stacks.controller(
            self.controller_name, self.robot, self.reference, stiffness=self.kp,
            solver=self.solver if qp else None, posture_stiffness=self.posture_stiffness if qp else None,
        )
        controller.reset()
        if self._running:  # a switch mid-run: start from the plant's state, bumpless
            controller.start(*self.runner.sim.observe())
        return controller

    def _set_kp(self, kp: float) -> None:
        """Set the controller's Cartesian stiffness to ``kp`` [N/m] in the loop, the controller kept.

        A QP stack's Cartesian task takes it through its setters (and a fixed damping the critical
        ``2 sqrt(K)`` the registry builds it with; a damping ratio follows by itself), its warm
        start and previous command kept; the closed-form laws through their own ``set_stiffness``
        (the J^T law's damping the same critical one, the OSC's following its ratio). Another controller, which the session does not know how to set, is built again at
        ``kp`` and started on the plant's state (bumpless).
        """
        self.kp = kp
        controller = self.runner.controller
        K = np.full(3, kp)
        if isinstance(controller, QPController) and controller.cartesian_task is not None:
            task = controller.cartesian_task
            task.set_stiffness(kp)
            if task.damping is not None:
                task.set_damping(2.0 * np.sqrt(K))
        elif isinstance(controller, (JTImpedance, ClosedFormOSC)):
            controller.set_stiffness(K)  # the J^T law's damping follows critically, the OSC's by its ratio
        else:
            self.runner.controller = self._build()

    @property
    def controller(self) -> Controller:
        """The controller in the loop."""
        return self.runner.controller

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.runner.t

    def push_active(self, t: float) -> bool:
        """Whether the scenario's push acts at ``t`` [s]: ``duration / dt`` steps from the one at its start."""
        return self.push.active(t, float(self.robot.dt))

    def key(self, keycode: int) -> None:
        """Queue a key press (the viewer calls this on its own thread); :meth:`apply_keys` acts on it."""
        with self.lock:
            self._pending.append(int(keycode))

    def apply_keys(self) -> list[str]:
        """Act on the queued keys; return what changed, one line each."""
        with self.lock:
            keys, self._pending = self._pending, []
        changes = []
        for code in keys:
            if code in (KEY_UP, KEY_DOWN):
                factor = math.sqrt(2.0) if code == KEY_UP else 1.0 / math.sqrt(2.0)
                kp = min(max(self.kp * factor, KP_RANGE[0]), KP_RANGE[1])
                if kp != self.kp:
                    beyond = self._beyond_bound(kp) if kp > self.kp else None
                    if beyond is not None and not self.force:
                        self.notice = f"Kp {kp:.4g} N/m refused: {beyond}"
                        changes.append(f"{self.notice}; Kp stays {self.kp:.4g} N/m (start with --force to allow it)")
                        continue
                    self.notice = None if beyond is None else f"Kp {kp:.4g} N/m forced (--force): {beyond}"
                    self._set_kp(kp)
                    changes.append(f"Kp = {self.kp:.0f} N/m" + ("" if beyond is None else f"; {self.notice}"))
            elif code in (KEY_PAGE_UP, KEY_PAGE_DOWN):
                i = self.controllers.index(self.controller_name) + (1 if code == KEY_PAGE_UP else -1)
                self.controller_name = self.controllers[i % len(self.controllers)]
                self.runner.controller = self._build()
                changes.append(f"controller {self.controller_name}")
            elif code == KEY_ENTER:
                self.push = dataclasses.replace(self.push, start=self.time)
                changes.append(f"push {np.linalg.norm(self.push.force):.0f} N for {self.push.duration:g} s")
        for line in changes:
            logger.info("live viewer: %s", line)
        return changes

    def _beyond_bound(self, kp: float) -> str | None:
        """Why the sampled loop cannot hold ``kp`` [N/m] at the arm's present pose, or ``None`` if it can.

        The check of ``wbc push --kp`` (:func:`wbc.apps.checks.check_stiffness`),
        with the lightest task-space mass where the arm is now.
        """
        from wbc.apps.checks import stiffness_report

        report = stiffness_report(self.robot, self.sim.observe()[0], kp, self.controller_name)
        if kp <= report["kp_max"]:
            return None
        return (f"the {self.controller_name} loop at {self.robot.dt * 1000:g} ms holds at most "
                f"{report['kp_max']:.4g} N/m here (lightest task-space mass {report['lambda_min_kg']:.3g} kg, "
                f"omega*dt = {report['omega_dt']:.3g}; unstable from {report['kp_unstable']:.4g} N/m)")

    def advance(self, steps: int, xfrc: np.ndarray | None = None) -> None:
        """Run ``steps`` control steps with the bodies' extra wrenches ``xfrc`` ``(n_body, 6)`` [N, N·m].

        Raises:
            RunAborted: The controller raised (a reference or callback that
                failed) or returned a torque that is not finite: the session
                stops there, the log keeps every step before it, the message
                says when and why.
        """
        self.mouse_force = np.zeros(3) if xfrc is None else np.asarray(xfrc)[:, :3].sum(axis=0)
        self._xfrc = xfrc
        self._row = 0
        self._rows = None if self.log is None else {
            "t": np.zeros(steps), "q": np.zeros((steps, self.robot.nq)), "x": np.zeros((steps, 3)),
            "x_des": np.zeros((steps, 3)), "push_force": np.zeros((steps, 3)),
        }
        for _ in range(steps):
            if self.runner.error is not None:
                break
            self.runner.step()
        if self.log is not None and self._rows is not None:
            done = self._row
            rows = {name: array[:done] for name, array in self._rows.items()}
            self.log.append(self.controller_name, self.kp, **rows, mouse_force=np.tile(self.mouse_force, (done, 1)))
        self._rows = None
        if self.runner.error is not None:
            from wbc.apps.scenario import RunAborted

            t, cause = self.runner.error
            self.error = f"at t = {t:.6g} s: {type(cause).__name__}: {cause}"
            raise RunAborted(t, cause, self.log, controller=self.controller_name, steps=self.runner.k)

    def record(self, t: float, q: np.ndarray) -> None:
        """After a step at ``t`` from ``q``: add the hand's position to the trail, and the step to the log."""
        x = self.sim.ee_position()
        self.trail[self._trail_at % len(self.trail)] = x
        self._trail_at += 1
        rows = self._rows
        if rows is not None:
            k = self._row
            rows["t"][k], rows["q"][k], rows["x"][k], rows["x_des"][k] = t, q, x, self.reference(t)[0]
            if self.push_active(t):
                rows["push_force"][k] = self.push.force
            self._row += 1

    def arm(self, runner: Runner, t: float) -> None:
        """Set the coming step's push and mouse wrenches on the runner."""
        runner.push_active = self.push_active(t)
        runner.xfrc = self._xfrc

    def overlay(self, real_time_factor: float) -> tuple[str, str]:
        """Top-left text: labels and values."""
        labels = "controller\nKp\nt\nreal time\npush\nkeys"
        values = (f"{self.controller_name}\n{self.kp:.0f} N/m\n{self.time:.1f} s\n{real_time_factor:.2f} x\n"
                  + (f"{np.linalg.norm(self.push.force):.0f} N" if self.push_active(self.time) else "-")
                  + "\nUp/Down Kp, PgUp/PgDn controller, Enter push")
        if self.notice is not None:
            labels += "\nnote"
            values += f"\n{self.notice.split(': ', 1)[0]}"
        return labels, values

    def draw(self, scene: mujoco.MjvScene) -> None:
        """Replace ``scene``'s geoms by the target circle, the trail and the push arrow."""
        from wbc.apps.video import ARROW_M_PER_N, PATH_RGBA, PUSH_RGBA, TARGET_RGBA

        scene.ngeom = 0
        period = 1.0 / abs(self.reference_frequency()) if self.reference_frequency() else 4.0
        circle = np.array([self.reference(s)[0] for s in np.linspace(0.0, period, 73)])
        _add_lines(scene, circle, 2.0, TARGET_RGBA)
        order = np.roll(np.arange(len(self.trail)), -(self._trail_at % len(self.trail)))
        trail = self.trail[order][::10]
        # MuJoCo lights an opaque line, which turns the orange yellow here; a translucent one keeps its colour.
        _add_lines(scene, trail[np.all(np.isfinite(trail), axis=1)], 3.0, (*PATH_RGBA[:3], 0.9))
        if self.push_active(self.time):
            tip = self.sim.ee_position()
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_ARROW, 0.012, tip - ARROW_M_PER_N * self.push.force, tip,
                      PUSH_RGBA)

    def reference_frequency(self) -> float:
        """Laps per second of the reference, if it is a circle [Hz] (0 otherwise)."""
        return float(self.reference.frequency_hz) if isinstance(self.reference, Circle) else 0.0


def _add_geom(scene: mujoco.MjvScene, kind: int, width: float, start: np.ndarray, end: np.ndarray,
              rgba: Any) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(geom, kind, width, np.asarray(start, dtype=float), np.asarray(end, dtype=float))
    scene.ngeom += 1


def _add_lines(scene: mujoco.MjvScene, points: np.ndarray, width: float, rgba: Any) -> None:
    for a, b in itertools.pairwise(points):
        if np.linalg.norm(b - a) > 1e-6:
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_LINE, width, a, b, rgba)


class OverlayFeed:
    """Hands the overlay text to the viewer from a thread of its own, the newest text each rendered frame.

    ``Handle.set_texts`` returns only once the render thread has taken the
    text given before, one rendered frame later; on this thread that wait is
    nobody's. :meth:`show` only stores the text.

    Args:
        handle: The passive viewer's handle.
    """

    def __init__(self, handle: Any) -> None:
        self._handle = handle
        self._texts: Any = None
        self._ready = threading.Event()
        self._stopped = False
        self._handed = threading.Condition()
        #: Texts handed to the viewer so far (each but the last has been rendered).
        self.handovers = 0
        self._thread = threading.Thread(target=self._feed, name="wbc-viewer-overlay", daemon=True)
        self._thread.start()

    def show(self, texts: Any) -> None:
        """Show ``texts`` (``Handle.set_texts``'s argument) from the next frame the viewer renders."""
        self._texts = texts
        self._ready.set()

    def wait_rendered(self, texts: Any, timeout: float) -> bool:
        """Show ``texts`` and wait until the viewer has rendered them: it has loaded the model and draws.

        Returns:
            Whether it did within ``timeout`` [s].
        """
        deadline = time.monotonic() + timeout
        for count in (self.handovers + 1, self.handovers + 2):  # the second handover waits for the first's frame
            self.show(texts)
            with self._handed:
                if not self._handed.wait_for(lambda n=count: self.handovers >= n, deadline - time.monotonic()):
                    return False
        return True

    def _feed(self) -> None:
        while True:
            self._ready.wait()
            self._ready.clear()
            if self._stopped:
                return
            self._handle.set_texts(self._texts)
            with self._handed:
                self.handovers += 1
                self._handed.notify_all()

    def close(self, timeout: float = CLOSE_TIMEOUT_S) -> None:
        """Stop feeding (while the viewer still renders, so a pending ``set_texts`` returns)."""
        self._stopped = True
        self._ready.set()
        self._thread.join(timeout)


def set_view(camera: mujoco.MjvCamera, view: View) -> None:
    """Point a free ``camera`` as :class:`wbc.apps.video.View` ``view`` says (the video's framing)."""
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = view.lookat
    camera.distance = view.distance
    camera.azimuth = view.azimuth
    camera.elevation = view.elevation


def run_viewer(session: LiveSession, duration: float | None = None) -> None:
    """Show ``session`` in MuJoCo's passive viewer, in real time, until the window closes.

    The viewer is closed, and its threads have ended, when this returns
    (see the module's docstring for why).

    Args:
        session: The live scenario.
        duration: Close after this much simulated time [s]; ``None`` to run
            until the window is closed.

    Raises:
        NoDisplay: No window can be opened here.
    """
    from wbc.apps.video import View

    check_display()
    import mujoco.viewer

    before = set(threading.enumerate())
    try:
        handle = mujoco.viewer.launch_passive(session.sim.model, session.sim.data, key_callback=session.key,
                                              show_left_ui=False, show_right_ui=False)
    except RuntimeError as error:  # macOS outside mjpython, for instance
        msg = f"the live viewer could not start: {error}"
        raise NoDisplay(msg) from error
    viewer_threads = [thread for thread in threading.enumerate() if thread not in before]
    overlay = OverlayFeed(handle)
    try:
        with handle.lock():
            set_view(handle.cam, View())
            # As in the video: in software OpenGL (Mesa's llvmpipe) shadows take most of a frame.
            handle.user_scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        texts = (mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT)
        # The clock starts once the window shows the arm: software OpenGL takes seconds to load the model.
        if not overlay.wait_rendered((*texts, *session.overlay(0.0)), LOAD_TIMEOUT_S):
            logger.warning("the viewer drew no frame within %g s; running anyway", LOAD_TIMEOUT_S)
        pacer = Pacer(session.sim.timestep)
        frame = 1.0 / FRAME_RATE
        xfrc = np.zeros_like(session.sim.data.xfrc_applied)
        next_frame = time.perf_counter()
        while handle.is_running() and (duration is None or session.time < duration):
            for line in session.apply_keys():
                print(f"wbc push --viewer: {line}", file=sys.stderr)
            with handle.lock():
                steps = pacer.steps_due(session.time)
                if duration is not None:
                    steps = min(steps, math.ceil((duration - session.time) / session.sim.timestep - 1e-9))
                session.advance(steps, xfrc)
                session.draw(handle.user_scn)
            overlay.show((*texts, *session.overlay(pacer.real_time_factor(session.time))))
            handle.sync()  # draws, and writes the mouse perturbation into data.xfrc_applied
            xfrc = session.sim.data.xfrc_applied.copy()
            next_frame += frame
            time.sleep(max(0.0, next_frame - time.perf_counter()))
            next_frame = max(next_frame, time.perf_counter() - frame)
    finally:
        overlay.close()
        handle.close()
        for thread in viewer_threads:
            thread.join(CLOSE_TIMEOUT_S)
        if any(thread.is_alive() for thread in viewer_threads):
            logger.warning("the viewer's window did not close within %g s", CLOSE_TIMEOUT_S)
