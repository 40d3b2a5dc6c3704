"""``--video``: offscreen frames that show the arm, its path and the push, written as GIF and MP4."""

from __future__ import annotations

import copy
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest
from helpers import call_cli
from PIL import Image

from wbc.apps import video
from wbc.baselines import JTImpedance
from wbc.apps.scenario import Push, Scenario, run
from wbc.trajectory import Circle

W, H, FPS = 400, 300, 10.0
CAPTION_ROWS = 100  # the overlay (caption, t, |x - x_d|, push) sits in the bottom rows; compared above them


@pytest.fixture(scope="module")
def log(robot):
    """1 s of the J^T law from the home toward the circle, pushed from 0.6 s to 0.9 s."""
    push = Push(force=(30.0, 0.0, 0.0), start=0.6, duration=0.3)
    return run(robot, JTImpedance(robot, Circle(), stiffness=1500.0), Scenario(push=push, duration=1.0))


def frozen_until(log, t_move):
    """The log with the arm held at its first pose (and no push) until ``t_move``."""
    still = copy.deepcopy(log)
    before = still.t < t_move
    for name in ("q", "x"):
        getattr(still, name)[before] = getattr(still, name)[0]
    still.push_force[before] = 0.0
    return still


def above_caption(frame):
    return frame[: H - CAPTION_ROWS].astype(int)


def test_frames_change_when_and_only_when_the_arm_moves(robot, log):
    still = frozen_until(log, 0.5)
    images = list(video.frames(robot, [still], fps=FPS, width=W, height=H))
    assert len(images) == 10  # 0.0 s ... 0.9 s: a frame every 0.1 s of a 1 s run (last step t = 0.999 s)
    assert all(im.shape == (H, W, 3) and im.dtype == np.uint8 for im in images)
    steps = video.frame_steps(still, FPS)
    moving = [np.abs(np.diff(still.q[[a, b]], axis=0)).max() > 1e-6 for a, b in zip(steps[:-1], steps[1:])]
    assert moving == [False] * 4 + [True] * 5
    for i, moved in enumerate(moving):
        changed = np.count_nonzero(np.any(above_caption(images[i + 1]) != above_caption(images[i]), axis=2))
        if moved:
            assert changed > 100, f"frames {i} and {i + 1}: the arm moved, {changed} pixels changed"
        else:
            assert changed == 0, f"frames {i} and {i + 1}: the arm was still, {changed} pixels changed"
    # The overlay is there: the caption's corner is not the plain scene.
    assert images[0][H - CAPTION_ROWS // 2 :, : W // 3].std() > 10.0


def test_the_push_arrow_is_drawn(robot, log):
    k = int(np.searchsorted(log.t, 0.7))
    unpushed = copy.deepcopy(log)
    unpushed.push_force[:] = 0.0
    with_arrow = next(video.frames(robot, [_at(log, k)], fps=FPS, width=W, height=H))
    without = next(video.frames(robot, [_at(unpushed, k)], fps=FPS, width=W, height=H))
    red = (with_arrow[..., 0] > 150) & (with_arrow[..., 1] < 80) & (with_arrow[..., 2] < 80)
    red_before = (without[..., 0] > 150) & (without[..., 1] < 80) & (without[..., 2] < 80)
    assert np.count_nonzero(red[: H - CAPTION_ROWS]) > 20 + np.count_nonzero(red_before[: H - CAPTION_ROWS])


def _at(log, k):
    """A one-step log: step ``k`` of ``log``."""
    one = copy.deepcopy(log)
    for name in ("t", "q", "qd", "tau", "tau_applied", "x", "xd", "x_des", "xd_des", "task_force", "push_force",
                 "sensor_wrench", "compute_us"):
        setattr(one, name, getattr(log, name)[k : k + 1].copy())
    return one


def test_side_by_side_tiles(robot, log):
    image = next(video.frames(robot, [log, log], fps=FPS, width=W, height=H, captions=["a", "b"]))
    assert image.shape == (H, 2 * W, 3)
    np.testing.assert_array_equal(image[: H - CAPTION_ROWS, :W], image[: H - CAPTION_ROWS, W:])


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_files_hold_frames_that_differ(robot, log, tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    n = video.render_video(robot, log, path, fps=FPS, width=W, height=H)
    assert n == 10
    if suffix == ".gif":
        with Image.open(path) as gif:
            assert gif.n_frames == n
            decoded = []
            for i in range(gif.n_frames):
                gif.seek(i)
                decoded.append(np.asarray(gif.convert("RGB")))
    else:
        raw = subprocess.run(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24",
             "-"], capture_output=True, check=True,
        ).stdout
        assert len(raw) == n * H * W * 3, "a whole number of W x H frames, n of them"
        decoded = list(np.frombuffer(raw, dtype=np.uint8).reshape(n, H, W, 3))
    first, last = above_caption(decoded[0]), above_caption(decoded[-1])
    assert np.mean(np.abs(first - last)) > 1.0, "the arm moved 0.2 m: the first and last frames must differ"


@pytest.mark.parametrize(
    ("path", "kwargs", "message"),
    [("run.avi", {}, r"video file must end in \.mp4 or \.gif"),
     ("run.gif", {"fps": 0.5}, "frame rate must be within 1 and 120"),
     ("run.gif", {"width": 8}, "video size must be within 16x16 and 1280x720 px, got 8x300")],
)
def test_bad_video_parameters(robot, log, tmp_path, path, kwargs, message):
    options = {"fps": FPS, "width": W, "height": H, **kwargs}
    with pytest.raises(video.VideoError, match=message):
        video.render_video(robot, log, tmp_path / path, **options)
    assert not (tmp_path / path).exists()


def test_no_opengl_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert video._backends() == ["egl"]

    def fail(name):
        raise ImportError(f"no {name} here")

    monkeypatch.setattr(video.importlib, "import_module", fail)
    with pytest.raises(video.RenderingUnavailable, match=r"egl: ImportError: no mujoco.egl here.*libosmesa6"):
        video.gl_context(64, 64)


def test_backend_order(monkeypatch):
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    assert video._backends() == ["egl", "osmesa"]
    monkeypatch.setenv("DISPLAY", ":0")
    assert video._backends() == ["glfw", "egl", "osmesa"]
    monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
    assert video._backends() == ["osmesa"]


def test_cli_video(capsys, tmp_path):
    path = tmp_path / "push.gif"
    code, out, err = call_cli(["push", "--duration", "0.6", "--push-start", "0.2", "--push-duration", "0.2",
                           "--video", str(path), "--video-size", "160", "120", "--video-fps", "10"], capsys)
    assert code == 0, err
    assert f"video written to {path} (6 frames)" in out
    with Image.open(path) as gif:
        assert gif.n_frames == 6 and gif.size == (160, 120)


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--video", "x.webm"], r"video file must end in .mp4 or .gif, got 'x.webm'"),
     (["--video", "x.gif", "--video-fps", "500"], "frame rate must be within 1 and 120"),
     (["--video", "x.gif", "--video-size", "4000", "100"], "video size must be within")],
)
def test_cli_video_refuses(argv, message, capsys):
    code, out, err = call_cli(["push", *argv], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and message in err, err


def near(image, rgb, radius=60.0):
    """Pixels within ``radius`` of colour ``rgb`` (Euclidean, 8-bit RGB)."""
    return np.linalg.norm(image.astype(float) - np.asarray(rgb, dtype=float), axis=2) < radius


def test_a_gif_keeps_the_overlay_colours(robot, log, tmp_path):
    """The overlays (target green, path orange, push red) survive the GIF's 256-colour palette."""
    images = list(video.frames(robot, [log], fps=FPS, width=W, height=H))
    path = tmp_path / "run.gif"
    video.write_video(path, images, fps=FPS)
    with Image.open(path) as gif:
        decoded = []
        for i in range(gif.n_frames):
            gif.seek(i)
            decoded.append(np.asarray(gif.convert("RGB")))
    seen = 0
    for name, rgb in zip(("target", "path", "push"), video.OVERLAY_RGB, strict=True):
        counts = [np.count_nonzero(near(image[: H - CAPTION_ROWS], rgb)) for image in images]
        k = int(np.argmax(counts))  # the frame that shows this overlay most
        if counts[k] < 20:
            continue  # hidden behind the arm in this short run's view (the target circle, often)
        seen += 1
        before = near(images[k][: H - CAPTION_ROWS], rgb)
        after = near(decoded[k][: H - CAPTION_ROWS], rgb)
        # Pixels that were the overlay's colour stay it (nearest-colour mapping onto a palette holding it).
        kept = np.count_nonzero(before & after) / np.count_nonzero(before)
        assert kept > 0.9, f"frame {k}: the GIF kept {kept:.0%} of the {name} overlay's pixels"
    assert seen >= 2, "the path and the push arrow are drawn in this run: at least those two must be checked"
