"""``wbc push --viewer`` on a real X display, driven as a person would: under Xvfb, with xdotool.

The module starts an X server (Xvfb) on a free display number and stops it by
its process id. One run of ``wbc push --viewer --duration 12 --log run.csv``
is driven through it: screenshots of the root window (Pillow's X grab, or
ImageMagick's ``import``) while the arm tracks, Enter pressed into the focused window (a
push: the scenario's own is set after the run) and a screenshot while it
acts, the Up key, and the hand double-clicked then pulled with Ctrl +
right-drag (xdotool). The tests then read the pixels, the log the
viewer wrote and its exit. Times are read from the log (simulated time), so
a loaded machine only makes the run slower, never the checks wrong.

Needs Debian's ``xvfb xdotool x11-utils imagemagick``: without them the
tests are skipped, or fail where ``CI`` is set (CI installs them).

``python tests/test_viewer_display.py docs/img/viewer.png`` runs the same
session and saves the screenshot taken during the push (the docs' one).
"""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pytest
from helpers import close_pipes

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

TOOLS = {"Xvfb": "xvfb", "xdotool": "xdotool", "xwininfo": "x11-utils", "import": "imagemagick"}
DURATION_S = 12.0  # room for the drag to be tried again on a loaded machine
KP = 1500.0
#: The circle, slow enough that the hand is still where the log says when the mouse gets there [Hz].
FREQUENCY_HZ = 0.1
#: The push Enter gives: from the key press, this long [s], this hard [N].
PUSH_S, PUSH_N = 2.0, 30.0
#: Generous waits for a loaded machine: the window to appear, the simulation to reach a time [s] of wall time.
WINDOW_WAIT_S = 120.0
SIM_WAIT_S = 90.0
#: When the session acts, in simulated time [s].
SHOT_AT, MOUSE_AT = 1.0, 1.5
#: The mouse: drag this far down the screen [px], in this many moves; tries left if a drag misses the hand.
DRAG_PX, DRAG_MOVES, DRAG_TRIES = 150, 10, 3


def missing_tools() -> list[str]:
    """The X tools this module needs that are not on ``PATH`` (``import`` only if Pillow cannot grab X screens)."""
    from PIL import features

    needed = [tool for tool in TOOLS if tool != "import" or not features.check("xcb")]
    return [tool for tool in needed if shutil.which(tool) is None]


def free_display() -> int:
    """A display number no X server holds (no socket, no lock file)."""
    for number in range(150, 400):
        if not (Path(f"/tmp/.X11-unix/X{number}").exists() or Path(f"/tmp/.X{number}-lock").exists()):
            return number
    msg = "no free X display number within :150 and :399"
    raise RuntimeError(msg)


@pytest.fixture(scope="module")
def display(tmp_path_factory):
    """An Xvfb display, ``":N"``, for this module; its server is stopped by its pid afterwards."""
    missing = missing_tools()
    if missing:
        packages = " ".join(sorted({TOOLS[tool] for tool in missing}))
        msg = f"{', '.join(missing)} not found: apt-get install {packages} (Debian) to run the viewer on a display"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    errors = tmp_path_factory.mktemp("xvfb") / "stderr"
    for _attempt in range(5):
        name = f":{free_display()}"
        with errors.open("wb") as sink:
            server = subprocess.Popen(["Xvfb", name, "-screen", "0", "1280x900x24", "-nolisten", "tcp"],
                                      stdout=subprocess.DEVNULL, stderr=sink)
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and server.poll() is None:
            if subprocess.run(["xwininfo", "-root"], env={**os.environ, "DISPLAY": name},
                              capture_output=True, check=False).returncode == 0:
                break
            time.sleep(0.2)
        if server.poll() is None:
            break
        server.wait()  # another server took the number first: try the next one
    else:
        pytest.fail(f"Xvfb did not start: {errors.read_text(errors='replace')[-500:]}")
    try:
        yield name
    finally:
        os.kill(server.pid, 15)
        try:
            server.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            os.kill(server.pid, 9)
            server.wait()


@dataclass
class Session:
    """What one driven run left: exit, wall time, stderr, screenshots, the log and when things were done."""

    returncode: int
    wall_s: float
    stderr: str
    window: tuple[int, int, int, int]  # x, y, width, height [px] on the screen
    shots: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (h, w, 3) uint8, the window only
    shot_t: dict[str, float] = field(default_factory=dict)  # name -> simulated time just before [s]
    log: dict[str, np.ndarray] = field(default_factory=dict)
    key_t: float = math.nan
    enter_t: float = math.nan
    drag_t: tuple[float, float] = (math.nan, math.nan)  # simulated times at the start and end of the drag [s]
    hand_pixel: tuple[int, int] = (0, 0)
    drag_tries: int = 0


def x_env(display: str) -> dict[str, str]:
    return {**os.environ, "DISPLAY": display}


def xdotool(display: str, *args: str) -> str:
    done = subprocess.run(["xdotool", *args], env=x_env(display), capture_output=True, text=True, timeout=30,
                          check=False)
    assert done.returncode == 0, f"xdotool {' '.join(args)}: {done.stderr}"
    return done.stdout


def screenshot(display: str, window: tuple[int, int, int, int]) -> np.ndarray:
    """The window's pixels as the screen shows them, ``(h, w, 3)`` uint8: a grab of the root window.

    Pillow grabs it through XCB (tens of ms); without XCB, ImageMagick's ``import`` (a few hundred).
    """
    from PIL import Image, ImageGrab, features

    if features.check("xcb"):
        picture = ImageGrab.grab(xdisplay=display)
    else:
        png = subprocess.run(["import", "-window", "root", "png:-"], env=x_env(display), capture_output=True,
                             timeout=60, check=True).stdout
        picture = Image.open(io.BytesIO(png))
    x, y, w, h = window
    return np.asarray(picture.convert("RGB"))[y : y + h, x : x + w].copy()


def last_row(path: Path) -> dict[str, str] | None:
    """The last complete row of the viewer's ``.csv`` log (it writes one block per frame), or ``None``."""
    if not path.exists():
        return None
    with path.open("rb") as file:
        file.seek(0, os.SEEK_END)
        size = file.tell()
        file.seek(max(0, size - 8192))
        tail = file.read().decode()
    lines = tail.split("\n")[:-1]  # what follows the last newline is not complete
    if len(lines) < 2:
        return None
    with path.open(encoding="utf-8") as file:
        header = file.readline().strip().split(",")
    values = lines[-1].split(",")
    return dict(zip(header, values, strict=True)) if values[0] != "t" else None


def wait_for_time(path: Path, t: float, process: subprocess.Popen) -> dict[str, str]:
    """Wait until the log reaches simulated time ``t`` [s]; return its last row."""
    deadline = time.monotonic() + SIM_WAIT_S
    while time.monotonic() < deadline:
        row = last_row(path)
        if row is not None and float(row["t"]) >= t:
            return row
        assert process.poll() is None, f"the viewer exited before t = {t} s: {process.stderr.read()}"
        time.sleep(0.02)
    pytest.fail(f"the viewer's log did not reach t = {t} s within {SIM_WAIT_S} s")


def camera_frame(model: mujoco.MjModel, data: mujoco.MjData):
    """The viewer's camera (the video's framing): the camera, its position and forward, up and right axes."""
    from wbc.apps.video import View
    from wbc.apps.viewer import set_view

    camera = mujoco.MjvCamera()
    set_view(camera, View())
    axes = [np.zeros(3) for _ in range(4)]
    mujoco.mjv_cameraFrame(*axes, data, camera)
    return camera, axes


def project(model: mujoco.MjModel, data: mujoco.MjData, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel ``(column, row)`` of world points ``(k, 3)`` [m] in a ``width`` x ``height`` viewer window."""
    _, (head, forward, up, right) = camera_frame(model, data)
    rel = np.atleast_2d(points) - head
    depth = rel @ forward
    tan_half = math.tan(math.radians(model.vis.global_.fovy) / 2.0)
    ndc_y = (rel @ up) / depth / tan_half
    ndc_x = (rel @ right) / depth / (tan_half * width / height)
    return np.column_stack([(1.0 + ndc_x) * width / 2.0, (1.0 - ndc_y) * height / 2.0])


def body_at(model, data, scene, option, column: float, row: float, width: int, height: int) -> int:
    """MuJoCo's own pick (what a double-click selects): the body under pixel ``(column, row)``, -1 for none."""
    point, geom, flex, skin = np.zeros(3), np.zeros(1, np.int32), np.zeros(1, np.int32), np.zeros(1, np.int32)
    return mujoco.mjv_select(model, data, option, width / height, column / width, 1.0 - row / height, scene,
                             point, geom, flex, skin)


def hand_pixel(robot, q: np.ndarray, width: int, height: int) -> tuple[int, int]:
    """The pixel deepest inside the hand (or its fingers) at joint positions ``q``, by MuJoCo's own pick.

    The deepest, so that a hand that moved on a little since ``q`` is still under it.
    """
    model = robot.mj_model
    data = mujoco.MjData(model)
    for name, value in zip(robot.joint_names, q, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_forward(model, data)
    option, scene = mujoco.MjvOption(), mujoco.MjvScene(model, maxgeom=2000)
    camera, _ = camera_frame(model, data)
    mujoco.mjv_updateScene(model, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL.value, scene)
    hand = model.body(robot.push_body).id
    held = {hand} | {i for i in range(model.nbody) if model.body_parentid[i] == hand}  # the fingers, welded on
    centre = project(model, data, data.xipos[hand], width, height)[0]
    columns = centre[0] + np.arange(-60, 61, 4)
    rows = centre[1] + np.arange(-60, 61, 4)
    mask = np.array([[body_at(model, data, scene, option, c, r, width, height) in held for c in columns] for r in rows])
    assert mask.any(), f"the hand is nowhere near pixel {centre.round()} of the viewer's camera"
    while True:  # erode to the innermost pixels
        inner = mask.copy()
        inner[1:] &= mask[:-1]
        inner[:-1] &= mask[1:]
        inner[:, 1:] &= mask[:, :-1]
        inner[:, :-1] &= mask[:, 1:]
        inner[[0, -1], :] = inner[:, [0, -1]] = False
        if not inner.any():
            break
        mask = inner
    r, c = np.argwhere(mask)[0]
    return round(columns[c]), round(rows[r])


def drive(display: str, workdir: Path) -> Session:
    """Run ``wbc push --viewer`` on ``display`` and act on it as a person would; return what it left."""
    from wbc.robots import panda

    robot = panda()
    log_path = workdir / "run.csv"
    command = [sys.executable, "-m", "wbc.apps.cli", "push", "--viewer", "--duration", f"{DURATION_S:g}",
               "--kp", f"{KP:g}", "--frequency", f"{FREQUENCY_HZ:g}", "--log", str(log_path),
               "--push-start", f"{2 * DURATION_S:g}", "--push-duration", f"{PUSH_S:g}", "--push-force", f"{PUSH_N:g}"]
    started = time.monotonic()
    process = subprocess.Popen(command, env=x_env(display), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        deadline = time.monotonic() + WINDOW_WAIT_S
        window_id = ""
        while not window_id and time.monotonic() < deadline:
            assert process.poll() is None, f"the viewer exited before its window appeared: {process.stderr.read()}"
            found = subprocess.run(["xdotool", "search", "--name", "^MuJoCo"], env=x_env(display),
                                   capture_output=True, text=True, check=False)
            window_id = found.stdout.split()[0] if found.returncode == 0 and found.stdout.split() else ""
            time.sleep(0.2)
        assert window_id, f"no MuJoCo window within {WINDOW_WAIT_S} s"
        info = subprocess.run(["xwininfo", "-id", window_id], env=x_env(display), capture_output=True, text=True,
                              check=True).stdout
        fields = {line.split(":")[0].strip(): line.split(":")[1].strip() for line in info.splitlines() if ":" in line}
        window = tuple(int(fields[k]) for k in ("Absolute upper-left X", "Absolute upper-left Y", "Width", "Height"))
        session = Session(returncode=-1, wall_s=math.nan, stderr="", window=window)

        for name in ("tracking", "next"):
            if name == "next":
                time.sleep(0.3)  # wall time: the arm moves on
            session.shot_t[name] = float(wait_for_time(log_path, SHOT_AT, process)["t"])
            session.shots[name] = screenshot(display, window)

        xdotool(display, "windowfocus", window_id)  # the keys (Ctrl too) go to the focused window
        wait_for_time(log_path, MOUSE_AT, process)
        for session.drag_tries in range(1, DRAG_TRIES + 1):  # as a person would, again if a drag missed the hand
            row = last_row(log_path)  # where the hand is now
            q = np.array([float(row[f"q{j}"]) for j in range(robot.nq)])
            column, row_px = hand_pixel(robot, q, window[2], window[3])
            session.hand_pixel = (column, row_px)
            x, y = window[0] + column, window[1] + row_px
            xdotool(display, "mousemove", "--sync", str(x), str(y), "click", "--repeat", "2", "--delay", "20", "1")
            time.sleep(0.2)
            start = float(last_row(log_path)["t"])
            xdotool(display, "keydown", "ctrl", "mousedown", "3")
            for k in range(1, DRAG_MOVES + 1):
                xdotool(display, "mousemove", str(x), str(y + round(k * DRAG_PX / DRAG_MOVES)))
                time.sleep(0.04)
            time.sleep(0.5)
            row = last_row(log_path)
            xdotool(display, "mouseup", "3", "keyup", "ctrl")
            session.drag_t = (start, float(row["t"]))
            if any(float(row[f"mouse_force_{a}"]) != 0.0 for a in "xyz"):
                break
            time.sleep(0.3)

        session.key_t = float(last_row(log_path)["t"])
        xdotool(display, "key", "Up")

        wait_for_time(log_path, session.drag_t[1] + 0.5, process)
        for _ in range(3):  # again if the screenshot shows no push arrow (a machine stalled past the push)
            session.enter_t = float(last_row(log_path)["t"])
            xdotool(display, "key", "Return")
            deadline = time.monotonic() + SIM_WAIT_S
            while float(last_row(log_path)["push_force_x"]) == 0.0 and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.3)  # wall time: the viewer renders what it was handed (a few frames)
            session.shots["push"] = screenshot(display, window)
            if colour_mask(session.shots["push"], "red").sum() > 0:
                break

        _, stderr = process.communicate(timeout=SIM_WAIT_S)
        session.wall_s = time.monotonic() - started
        session.returncode = process.returncode
        session.stderr = stderr
    finally:
        close_pipes(process)
    with log_path.open(encoding="utf-8") as file:
        rows = list(csv.DictReader(file))
    session.log = {name: np.array([r[name] for r in rows], dtype=str if name == "controller" else float)
                   for name in rows[0]}
    return session


@pytest.fixture(scope="module")
def live(display, tmp_path_factory) -> Session:
    """One run of ``wbc push --viewer --duration 12``, driven on the Xvfb display."""
    return drive(display, tmp_path_factory.mktemp("viewer"))


def colour_mask(image: np.ndarray, name: str) -> np.ndarray:
    """Pixels of one of the viewer's drawn colours (the video's palette), as the screen shows them."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    masks = {
        "green": (g > r + 80) & (g > b + 80),  # TARGET_RGBA (0.1, 0.75, 0.2)
        "orange": (r > 200) & (g > 80) & (g < 170) & (b < 60),  # PATH_RGBA (1, 0.5, 0)
        "red": (r > 150) & (g < 60) & (b < 60),  # PUSH_RGBA (0.9, 0.1, 0.1)
        "white": (r > 215) & (g > 215) & (b > 215),  # the Panda's links, the overlay's values
    }
    return masks[name]


def test_the_window_opens_and_closes_after_its_duration(live):
    assert live.returncode == 0, live.stderr
    assert "X Error" not in live.stderr, live.stderr
    assert "Traceback" not in live.stderr, live.stderr
    assert live.window[2] >= 320, f"window {live.window}"
    assert live.window[3] >= 240, f"window {live.window}"
    # Paced to the wall clock: the simulated time cannot take less wall time.
    assert live.wall_s >= DURATION_S, f"{live.wall_s:.1f} s of wall time for {DURATION_S} s simulated"
    assert live.log["t"][-1] == pytest.approx(DURATION_S, abs=2e-3)
    assert np.all(np.diff(live.log["t"]) > 0.0)


def test_the_arm_the_circle_the_path_and_the_overlay_are_drawn(live):
    from wbc.robots import panda
    from wbc.trajectory import Circle

    image = live.shots["tracking"]
    h, w = image.shape[:2]
    white = colour_mask(image, "white")
    assert white.sum() > 0.02 * h * w, f"{white.sum()} white pixels: no arm"
    green = np.argwhere(colour_mask(image, "green"))  # (row, column)
    assert len(green) > 100, f"{len(green)} green pixels: no target circle"
    # The green is where the circle is: on the camera's projection of the reference.
    robot = panda()
    data = mujoco.MjData(robot.mj_model)
    mujoco.mj_forward(robot.mj_model, data)
    circle = Circle()
    points = np.array([circle(s)[0] for s in np.linspace(0.0, 1.0 / circle.frequency_hz, 200)])
    projected = project(robot.mj_model, data, points, w, h)[:, ::-1]  # (row, column)
    distance = np.min(np.linalg.norm(green[:, None, :] - projected[None, :, :], axis=2), axis=1)
    assert np.percentile(distance, 95) < 6.0, f"green pixels off the circle by {np.percentile(distance, 95):.1f} px"
    path = max(colour_mask(live.shots[name], "orange").sum() for name in ("tracking", "next"))
    assert path > 30, f"{path} orange pixels: no flange path"
    # The overlay, top left: its labels column ("controller", "Kp", ...) in white-grey text on a dark box.
    labels = image[: h // 6, : w // 10].astype(int)
    assert np.sum(labels.min(axis=2) > 150) > 50, "no overlay text top left"
    assert np.median(labels) < 90, "no dark overlay box top left"


def test_enter_pushes_and_the_arrow_is_drawn_while_it_acts(live):
    """The scenario's push is set after the run's end: Enter alone pushes, from the key press, for its duration."""
    t = live.log["t"]
    push = np.linalg.norm(np.column_stack([live.log[f"push_force_{a}"] for a in "xyz"]), axis=1)
    pushed = t[push > 0.0]
    assert len(pushed) > 0, "Enter did not push"
    last = pushed[pushed >= live.enter_t]  # from the last Enter (a stalled screenshot presses it again)
    assert len(last), "no push after the last Enter"
    assert last[0] < live.enter_t + 1.0, "the push began over 1 s after Enter"
    dt = t[1] - t[0]
    assert last[-1] - last[0] == pytest.approx(min(PUSH_S, t[-1] + dt - last[0]) - dt, abs=1e-6)  # or to the end
    assert np.all(push[push > 0.0] == pytest.approx(PUSH_N))
    assert "push" in live.shots, "every screenshot took longer than the push"
    assert colour_mask(live.shots["push"], "red").sum() > 100, "no red push arrow during the push"
    assert colour_mask(live.shots["tracking"], "red").sum() < 10, "red before the push"


def test_frames_change_while_the_arm_moves(live):
    assert live.shot_t["next"] > live.shot_t["tracking"]
    changed = np.any(live.shots["next"] != live.shots["tracking"], axis=2)
    h, w = changed.shape
    changed[: h // 4, : w // 2] = False  # the overlay's time and real-time factor change too: not counted
    assert changed.sum() > 500, f"only {changed.sum()} pixels changed in {live.shot_t['next'] - live.shot_t['tracking']:.2f} s"


def test_the_up_key_multiplies_kp_by_sqrt2(live):
    kp, t = live.log["kp"], live.log["t"]
    assert np.all(kp[t <= live.key_t] == KP)
    assert np.unique(kp) == pytest.approx([KP, KP * math.sqrt(2.0)])
    assert t[np.argmax(kp > KP)] < live.key_t + 1.0, "the key took over 1 s of simulated time"
    assert f"Kp = {KP * math.sqrt(2.0):.0f} N/m" in live.stderr


def test_the_mouse_pulls_the_hand_off_its_path(live):
    """Double-click the hand, Ctrl + right-drag down: the mouse's force reaches the plant and the hand yields."""
    t, error = live.log["t"], live.log["error"]
    mouse = np.linalg.norm(np.column_stack([live.log[f"mouse_force_{a}"] for a in "xyz"]), axis=1)
    start, end = live.drag_t
    assert np.all(mouse[t < start] == 0.0), "a mouse force before the drag"
    during = (t >= start) & (t <= end)
    assert mouse[during].max() > 5.0, (
        f"mouse force at most {mouse[during].max():.2f} N during the drag, t = {start} s to {end} s, at pixel "
        f"{live.hand_pixel}, {live.drag_tries} tries")
    before = error[(t >= start - 0.5) & (t < start)].max()
    assert error[during].max() > before + 0.01, (
        f"the hand left its path by {1e3 * error[during].max():.1f} mm under the mouse, {1e3 * before:.1f} mm before")
    # Pulled down the screen: the mouse's force points down (the camera looks down at 40 degrees).
    pulled = np.column_stack([live.log[f"mouse_force_{a}"] for a in "xyz"])[during]
    assert pulled[np.argmax(mouse[during]), 2] < 0.0


if __name__ == "__main__":
    # python tests/test_viewer_display.py docs/img/viewer.png [WIDTH]: the docs' screenshot (during the push).
    from PIL import Image

    out = Path(sys.argv[1])
    width = int(sys.argv[2]) if len(sys.argv) > 2 else 640
    shot_display = os.environ.get("DISPLAY")
    server = None
    if not shot_display:
        shot_display = f":{free_display()}"
        server = subprocess.Popen(["Xvfb", shot_display, "-screen", "0", "1280x900x24", "-nolisten", "tcp"])
        time.sleep(2.0)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            shot = drive(shot_display, Path(tmp)).shots["push"]
    finally:
        if server is not None:
            os.kill(server.pid, 15)
            server.wait()
    picture = Image.fromarray(shot)
    picture = picture.resize((width, round(width * shot.shape[0] / shot.shape[1])), Image.Resampling.LANCZOS)
    out.parent.mkdir(parents=True, exist_ok=True)
    picture.quantize(colors=128).save(out, optimize=True)
    print(f"{out}: {picture.size[0]}x{picture.size[1]} px, {out.stat().st_size // 1024} KiB")
