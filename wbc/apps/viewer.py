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
are drawn into the viewer.
"""

from __future__ import annotations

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
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.apps.scenario import Push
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
    """

    def __init__(self, robot: Robot, controller: str, kp: float, reference: Reference, push: Push,
                 solver: str = "proxsuite", q0: np.ndarray | None = None,
                 posture_stiffness: float | None = None) -> None:
        from wbc.apps.sim import MujocoSim

        names = stacks.names("push")
        if controller not in names:
            msg = f"unknown controller {controller!r}; available: {', '.join(names)}"
            raise WbcError(msg)
        self.robot, self.reference, self.push, self.solver = robot, reference, push, solver
        self.posture_stiffness = posture_stiffness
        self.controllers = names
        self.controller_name = controller
        self.kp = float(kp)
        self.sim = MujocoSim(robot, q0)
        self.sim.set_push(push.force, push.body or robot.push_body, push.offset)
        self.push_start = push.start
        self.controller = self._build()
        self.lock = threading.Lock()
        self._pending: list[int] = []
        n_trail = int(TRAIL_S / self.sim.timestep)
        self.trail = np.full((n_trail, 3), np.nan)
        self._trail_at = 0
        #: Wrench on the hand from the mouse, the last step, world frame [N] (zero if none).
        self.mouse_force = np.zeros(3)

    def _build(self) -> Controller:
        qp = stacks.entry(self.controller_name).qp
        controller = stacks.controller(
            self.controller_name, self.robot, self.reference, stiffness=self.kp,
            solver=self.solver if qp else None, posture_stiffness=self.posture_stiffness if qp else None,
        )
        controller.reset()
        return controller

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.sim.time

    def push_active(self, t: float) -> bool:
        """Whether the scenario's push acts at ``t`` [s]."""
        return self.push_start <= t < self.push_start + self.push.duration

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
                    self.kp = kp
                    self.controller = self._build()
                    changes.append(f"Kp = {self.kp:.0f} N/m")
            elif code in (KEY_PAGE_UP, KEY_PAGE_DOWN):
                i = self.controllers.index(self.controller_name) + (1 if code == KEY_PAGE_UP else -1)
                self.controller_name = self.controllers[i % len(self.controllers)]
                self.controller = self._build()
                changes.append(f"controller {self.controller_name}")
            elif code == KEY_ENTER:
                self.push_start = self.time
                changes.append(f"push {np.linalg.norm(self.push.force):.0f} N for {self.push.duration:g} s")
        for line in changes:
            logger.info("live viewer: %s", line)
        return changes

    def advance(self, steps: int, xfrc: np.ndarray | None = None) -> None:
        """Run ``steps`` control steps with the bodies' extra wrenches ``xfrc`` ``(n_body, 6)`` [N, N·m]."""
        hand = self.sim.model.body(self.push.body or self.robot.push_body).id
        self.mouse_force = np.zeros(3) if xfrc is None else np.array(xfrc[hand, :3])
        for _ in range(steps):
            t = self.sim.time
            q, v = self.sim.observe()
            tau = self.controller(q, v, t)
            self.sim.step(tau, push=self.push_active(t), xfrc=xfrc)
            self.trail[self._trail_at % len(self.trail)] = self.sim.ee_position()
            self._trail_at += 1

    def overlay(self, real_time_factor: float) -> tuple[str, str]:
        """Top-left text: labels and values."""
        labels = "controller\nKp\nt\nreal time\npush\nkeys"
        values = (f"{self.controller_name}\n{self.kp:.0f} N/m\n{self.time:.1f} s\n{real_time_factor:.2f} x\n"
                  + (f"{np.linalg.norm(self.push.force):.0f} N" if self.push_active(self.time) else "-")
                  + "\nUp/Down Kp, PgUp/PgDn controller, Enter push")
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
        _add_lines(scene, trail[np.all(np.isfinite(trail), axis=1)], 3.0, PATH_RGBA)
        if self.push_active(self.time):
            tip = self.sim.ee_position()
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_ARROW, 0.012, tip - ARROW_M_PER_N * self.push.force, tip,
                      PUSH_RGBA)

    def reference_frequency(self) -> float:
        """Laps per second of the reference, if it is a circle [Hz] (0 otherwise)."""
        return float(getattr(self.reference, "frequency_hz", 0.0))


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


def run_viewer(session: LiveSession, duration: float | None = None) -> None:
    """Show ``session`` in MuJoCo's passive viewer, in real time, until the window closes.

    Args:
        session: The live scenario.
        duration: Close after this much simulated time [s]; ``None`` to run
            until the window is closed.

    Raises:
        NoDisplay: No window can be opened here.
    """
    check_display()
    import mujoco.viewer

    try:
        handle = mujoco.viewer.launch_passive(session.sim.model, session.sim.data, key_callback=session.key)
    except RuntimeError as error:  # macOS outside mjpython, for instance
        msg = f"the live viewer could not start: {error}"
        raise NoDisplay(msg) from error
    pacer = Pacer(session.sim.timestep)
    frame = 1.0 / FRAME_RATE
    xfrc = np.zeros_like(session.sim.data.xfrc_applied)
    with handle:
        next_frame = time.perf_counter()
        while handle.is_running() and (duration is None or session.time < duration):
            for line in session.apply_keys():
                print(f"wbc push --viewer: {line}", file=sys.stderr)
            with handle.lock():
                session.advance(pacer.steps_due(session.time), xfrc)
                session.draw(handle.user_scn)
            handle.set_texts((mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                              *session.overlay(pacer.real_time_factor(session.time))))
            handle.sync()  # draws, and writes the mouse perturbation into data.xfrc_applied
            xfrc = session.sim.data.xfrc_applied.copy()
            next_frame += frame
            time.sleep(max(0.0, next_frame - time.perf_counter()))
            next_frame = max(next_frame, time.perf_counter() - frame)
