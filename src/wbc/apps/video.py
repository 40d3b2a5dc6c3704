"""Offscreen video of a run: the arm, its target circle and path, the push, a caption.

A :class:`~wbc.apps.scenario.RunLog` is replayed in MuJoCo (its joint positions
set step by step, no dynamics) and rendered offscreen. Drawn into the scene
as extra geoms: the target circle (green, the reference over the whole run),
the path the flange took so far (orange), and an arrow for the push while it
acts (red, pointing the way it pushes, 10 mm per N). MuJoCo's text overlay
writes the controller, its Kp and the time in the bottom-left corner.

Rendering needs an OpenGL context but no display: the context is EGL or
OSMesa where there is no display (``MUJOCO_GL`` picks one, as for
``mujoco.Renderer``), GLFW where there is one. The frame loop is
``mujoco.Renderer``'s (``mjv_updateScene``, ``mjr_render``,
``mjr_readPixels``), written out here because ``mujoco.Renderer`` fixes its
OpenGL back-end once, when ``mujoco`` is first imported: headless, without
``MUJOCO_GL`` set beforehand, it would try GLFW and fail.

``.gif`` files are written by Pillow (matplotlib's dependency), ``.mp4``
(H.264) by the ffmpeg that ``imageio-ffmpeg`` ships (``pip install 'wbc[video]'``).
"""

from __future__ import annotations

import importlib
import itertools
import logging
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from wbc.apps.checks import make_folder
from wbc.exceptions import WbcError
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence

    from wbc.robot import Robot
    from wbc.apps.scenario import RunLog

logger = logging.getLogger(__name__)

#: File types :func:`write_video` writes.
FORMATS = (".mp4", ".gif")
#: Length of the push arrow per newton of push [m/N].
ARROW_M_PER_N = 0.01
TARGET_RGBA = (0.1, 0.75, 0.2, 0.9)
PATH_RGBA = (1.0, 0.5, 0.0, 1.0)
PUSH_RGBA = (0.9, 0.1, 0.1, 1.0)


class VideoError(WbcError, ValueError):
    """A video was asked for with bad parameters: file type, size or frame rate."""


class RenderingUnavailable(WbcError):
    """No OpenGL context could be made for offscreen rendering."""


def check_video_path(path: str | Path) -> Path:
    """Return ``path`` if it names a file type :func:`write_video` writes.

    Raises:
        VideoError: Another extension, or ``.mp4`` without imageio-ffmpeg.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        msg = f"video file must end in {' or '.join(FORMATS)}, got {str(path)!r}"
        raise VideoError(msg)
    if suffix == ".mp4":
        try:
            importlib.import_module("imageio_ffmpeg")
        except ImportError:
            msg = "writing .mp4 needs imageio-ffmpeg, which is not installed: pip install 'wbc[video]' (or use .gif)"
            raise VideoError(msg) from None
    return path


def check_video(
    path: str | Path, fps: float, width: int, height: int, model: mujoco.MjModel | None = None
) -> Path:
    """Check a video's file type, frame rate and size (against ``model``'s offscreen buffer).

    Raises:
        VideoError: One of them out of range (or .mp4 without imageio-ffmpeg).
    """
    path = check_video_path(path)
    check_frame_rate(fps)
    check_size(width, height, model)
    return path


def check_frame_rate(fps: float) -> float:
    """Return ``fps`` if within 1 and 120 frames per second.

    Raises:
        VideoError: Out of range or not finite.
    """
    if not (np.isfinite(fps) and 1.0 <= fps <= 120.0):
        msg = f"video frame rate must be within 1 and 120 frames/s, got {fps!r}"
        raise VideoError(msg)
    return float(fps)


def check_size(width: int, height: int, model: mujoco.MjModel | None = None) -> tuple[int, int]:
    """Return ``(width, height)`` [px] if within 16 px and the model's offscreen buffer.

    Raises:
        VideoError: Too small or larger than the buffer.
    """
    most = (model.vis.global_.offwidth, model.vis.global_.offheight) if model is not None else (4096, 4096)
    if not (16 <= width <= most[0] and 16 <= height <= most[1]):
        msg = f"video size must be within 16x16 and {most[0]}x{most[1]} px, got {width}x{height}"
        raise VideoError(msg)
    return int(width), int(height)


def _backends() -> list[str]:
    """OpenGL back-ends to try, in order: ``MUJOCO_GL``'s, else GLFW with a display, EGL, OSMesa."""
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested in ("egl", "osmesa", "glfw"):
        return [requested]
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if platform in ("egl", "osmesa"):  # PyOpenGL is bound to one platform per process
        return [platform]
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return ["glfw", "egl", "osmesa"] if display else ["egl", "osmesa"]


def gl_context(width: int, height: int) -> Any:
    """Make and bind an OpenGL context for offscreen rendering of ``width`` x ``height`` pixels.

    Raises:
        RenderingUnavailable: No back-end worked; the message lists each one's error.
    """
    errors = []
    for name in _backends():
        try:
            with warnings.catch_warnings():  # glfw warns before it fails
                warnings.simplefilter("ignore")
                module = importlib.import_module(f"mujoco.{name}")
                context = module.GLContext(width, height)
                context.make_current()
        except Exception as error:  # noqa: BLE001 - each back-end fails its own way; all are reported
            errors.append(f"{name}: {type(error).__name__}: {error}")
            continue
        logger.debug("offscreen rendering with %s", name)
        return context
    msg = ("no OpenGL context for offscreen rendering (" + "; ".join(errors) + "); on Debian/Ubuntu "
           "`apt-get install libegl1 libgl1-mesa-dri` (EGL) or `libosmesa6` (MUJOCO_GL=osmesa)")
    raise RenderingUnavailable(msg)


@dataclass(frozen=True)
class View:
    """A free camera looking at the lab's circle.

    Attributes:
        lookat: Point looked at, world frame, shape ``(3,)`` [m].
        distance: Distance from it [m].
        azimuth: Azimuth [deg] (MuJoCo's convention).
        elevation: Elevation [deg], negative looks down.
    """

    lookat: tuple[float, float, float] = (0.25, 0.0, 0.4)
    distance: float = 1.3
    azimuth: float = 60.0
    elevation: float = -40.0


class FrameRenderer:
    """Offscreen renderer of a MuJoCo model with extra geoms and a text overlay.

    Args:
        model: The MuJoCo model.
        width: Image width [px], at most the model's offscreen buffer width.
        height: Image height [px], at most its offscreen buffer height.
        view: Camera.

    Raises:
        VideoError: A size out of range.
        RenderingUnavailable: No OpenGL context.
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480, view: View | None = None) -> None:
        self.model = model
        self.width, self.height = check_size(width, height, model)
        self._context = gl_context(self.width, self.height)
        self.scene = mujoco.MjvScene(model, maxgeom=10000)
        # Shadows cost ten times the rest of a frame in software OpenGL (Mesa's llvmpipe).
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        scales = mujoco.mjtFontScale
        font = scales.mjFONTSCALE_50 if self.height <= 240 else scales.mjFONTSCALE_100 if self.height <= 480 else (
            scales.mjFONTSCALE_150)
        self._mjr = mujoco.MjrContext(model, font.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        view = view or View()
        self.camera.lookat[:] = view.lookat
        self.camera.distance = view.distance
        self.camera.azimuth = view.azimuth
        self.camera.elevation = view.elevation
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.zeros((self.height, self.width, 3), dtype=np.uint8)

    def update(self, data: mujoco.MjData) -> None:
        """Put the model's geoms at ``data``'s pose into the scene (extras come after)."""
        mujoco.mjv_updateScene(self.model, data, self.option, self.perturb, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)

    def add_segment(self, kind: int, width: float, start: np.ndarray, end: np.ndarray, rgba: Sequence[float]) -> None:
        """Add a capsule, arrow or line from ``start`` to ``end`` (world, [m]); width [m] (lines: [px])."""
        if self.scene.ngeom >= self.scene.maxgeom:
            return
        geom = self.scene.geoms[self.scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
        mujoco.mjv_connector(geom, kind, width, np.asarray(start, dtype=float), np.asarray(end, dtype=float))
        self.scene.ngeom += 1

    def add_polyline(self, points: np.ndarray, width: float, rgba: Sequence[float]) -> None:
        """Add lines ``width`` [px] wide through ``points``, shape ``(k, 3)`` [m]; zero-length pieces are left out."""
        for a, b in itertools.pairwise(points):
            if np.linalg.norm(b - a) > 1e-6:
                self.add_segment(mujoco.mjtGeom.mjGEOM_LINE, width, a, b, rgba)

    def render(self, overlay: tuple[str, str] | None = None) -> np.ndarray:
        """Draw the scene (and the two-column ``overlay`` text, bottom left); return the image, ``(h, w, 3)`` uint8."""
        self._context.make_current()
        mujoco.mjr_render(self._rect, self.scene, self._mjr)
        if overlay is not None:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, self._rect,
                               overlay[0], overlay[1], self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        """Free the OpenGL resources."""
        if self._context is not None:
            self._context.make_current()
            self._mjr.free()
            self._context.free()
            self._context = None

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def caption(log: RunLog) -> str:
    """The run's name for the overlay: controller and stiffness (``jt, Kp = 1500 N/m``)."""
    kp = log.meta.get("kp")
    if kp is None:
        return log.controller
    kp_text = f"{kp:g}" if np.isscalar(kp) else "/".join(f"{k:g}" for k in kp)
    return f"{log.controller}, Kp = {kp_text} N/m"


def frame_steps(log: RunLog, fps: float) -> np.ndarray:
    """Log indices of the frames at ``fps`` frames per second of simulated time (real-time playback)."""
    check_frame_rate(fps)
    if len(log.t) == 0:
        msg = "the run has no steps to render"
        raise VideoError(msg)
    dt = float(log.meta.get("dt", log.t[1] - log.t[0] if len(log.t) > 1 else 1.0))
    times = np.arange(0.0, log.t[-1] + 0.5 * dt, 1.0 / fps)
    return np.minimum(np.round(times / dt).astype(int), len(log.t) - 1)


def frames(
    robot: Robot,
    logs: Sequence[RunLog],
    fps: float = 25.0,
    width: int = 640,
    height: int = 480,
    captions: Sequence[str] | None = None,
    view: View | None = None,
) -> Iterator[np.ndarray]:
    """Render runs side by side, one tile each, frame by frame.

    Args:
        robot: The robot the runs were made with (its ``mj_model`` is drawn).
        logs: The runs, of the same time step; the shortest sets the length.
        fps: Frames per second of simulated time.
        width: Width of one tile [px].
        height: Height [px].
        captions: First overlay line of each tile; default :func:`caption`.
        view: Camera; default :class:`View`, shifted by the robot's circle's
            offset from the lab's.

    Yields:
        Images, shape ``(height, width * len(logs), 3)``, uint8.

    Raises:
        VideoError: No runs, bad frame rate or size.
        RenderingUnavailable: No OpenGL context.
    """
    if not logs:
        msg = "nothing to render: no runs"
        raise VideoError(msg)
    shortest = min(logs, key=lambda log: len(log.t))
    steps = frame_steps(shortest, fps)
    captions = [caption(log) for log in logs] if captions is None else list(captions)
    model = robot.mj_model
    data = mujoco.MjData(model)
    qpos = np.array([model.joint(n).qposadr[0] for n in robot.joint_names])
    stride = max(1, round(0.01 / float(shortest.meta.get("dt", 1e-3))))  # path: a point every 10 ms
    if view is None:  # the default view, moved with the robot's circle (the lab's on the Panda)
        view = View(lookat=tuple(np.asarray(robot.circle.center) + np.subtract(View.lookat, Circle().center)))
    renderer = FrameRenderer(model, width, height, view)
    try:
        targets = [log.x_des[::stride] for log in logs]
        for k in steps:
            tiles = []
            for log, target, name in zip(logs, targets, captions, strict=True):
                data.qpos[qpos] = log.q[k]
                mujoco.mj_forward(model, data)
                renderer.update(data)
                renderer.add_polyline(target, 2.0, TARGET_RGBA)
                renderer.add_polyline(np.vstack([log.x[: k + 1 : stride], log.x[k]]), 3.0, PATH_RGBA)
                force = log.push_force[k]
                push_text = ""
                if np.linalg.norm(force) > 0.0:
                    tip = log.x[k]
                    renderer.add_segment(mujoco.mjtGeom.mjGEOM_ARROW, 0.012, tip - ARROW_M_PER_N * force, tip,
                                         PUSH_RGBA)
                    push_text = f"\n{np.linalg.norm(force):.0f} N"
                labels = f"{name}\nt\n|x - x_d|" + ("\npush" if push_text else "")
                values = f"\n{log.t[k]:.2f} s\n{1e3 * np.linalg.norm(log.x[k] - log.x_des[k]):.1f} mm{push_text}"
                tiles.append(renderer.render((labels, values)))
            yield np.hstack(tiles)
    finally:
        renderer.close()


#: The overlays' colours, 8-bit RGB: kept in every GIF palette so the target, path and push stay visible.
OVERLAY_RGB = tuple(tuple(round(255 * c) for c in rgba[:3]) for rgba in (TARGET_RGBA, PATH_RGBA, PUSH_RGBA))


def gif_palette(first: np.ndarray) -> Any:
    """One 256-colour palette for a whole GIF: the overlays' colours, the rest median-cut from the first frame.

    A GIF frame holds at most 256 colours. Quantizing each frame on its own
    (to 48 colours, as before) let the thin green, orange and red overlays
    fall into the robot's greys; a palette shared by every frame keeps them,
    and the colours do not flicker between frames. The scene's own colours
    (the arm, the floor, the caption) are those of the first frame.
    """
    from PIL import Image

    free = 256 - len(OVERLAY_RGB)
    scene = Image.fromarray(first).quantize(colors=free, method=Image.Quantize.MEDIANCUT)
    colours = list(scene.getpalette() or [])[: 3 * free]
    colours += [0] * (3 * free - len(colours))
    palette = Image.new("P", (1, 1))
    palette.putpalette(colours + [c for rgb in OVERLAY_RGB for c in rgb])
    return palette


def write_video(path: str | Path, images: Iterator[np.ndarray] | Sequence[np.ndarray], fps: float = 25.0) -> int:
    """Write frames to ``.mp4`` (H.264) or ``.gif``; return the number of frames written.

    Raises:
        VideoError: Unknown file type, no frames, or .mp4 without imageio-ffmpeg.
    """
    path = check_video_path(path)
    make_folder(path.parent)
    if path.suffix.lower() == ".gif":
        from PIL import Image

        pictures = []
        palette = None
        for image in images:  # quantized as they come: the frames are never all held in full colour
            palette = gif_palette(image) if palette is None else palette
            pictures.append(Image.fromarray(image).quantize(palette=palette, dither=Image.Dither.NONE))
        if not pictures:
            msg = "no frames to write"
            raise VideoError(msg)
        pictures[0].save(path, save_all=True, append_images=pictures[1:], duration=round(1000.0 / fps), loop=0,
                         optimize=False, disposal=1)
        return len(pictures)
    import imageio_ffmpeg

    writer = None
    count = 0
    try:
        for full in images:
            image = full[: full.shape[0] // 2 * 2, : full.shape[1] // 2 * 2]  # H.264 in yuv420p: even sizes
            if writer is None:
                h, w = image.shape[:2]
                writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=fps, codec="libx264",
                                                     pix_fmt_out="yuv420p", macro_block_size=2, quality=7)
                writer.send(None)
            writer.send(np.ascontiguousarray(image))
            count += 1
    finally:
        if writer is not None:
            writer.close()
    if count == 0:
        msg = "no frames to write"
        raise VideoError(msg)
    return count


def render_video(
    robot: Robot,
    logs: RunLog | Sequence[RunLog],
    path: str | Path,
    fps: float = 25.0,
    width: int = 640,
    height: int = 480,
    captions: Sequence[str] | None = None,
    view: View | None = None,
) -> int:
    """Render runs (side by side) to a video file; return the number of frames.

    Raises:
        VideoError: Bad file type, size or frame rate.
        RenderingUnavailable: No OpenGL context.
    """
    from wbc.apps.scenario import RunLog

    check_video_path(path)
    runs = [logs] if isinstance(logs, RunLog) else list(logs)
    return write_video(path, frames(robot, runs, fps, width, height, captions, view), fps)
