"""The balance run's pictures: the QP's and MuJoCo's foot forces against time, and the offscreen video."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from wbc.apps.balance_scenario import QUIET_SETTLE_S, BalanceLog, Scenario, force_agreement
from wbc.apps.runner import Hook, Runner

if TYPE_CHECKING:
    from wbc.apps.scenario import PushHook
    from wbc.robot import Robot

#: Length of the video's push arrow per newton [m/N] (a 150 N push: 0.45 m).
VIDEO_ARROW_M_PER_N = 0.003
#: The floor's grid in the videos, fixed in the world (the plane is one flat colour: without it neither the
#: walk nor a sliding foot shows): its pitch and half-extent around the base [m], its colour.
GRID_PITCH_M, GRID_HALF_M, GRID_RGBA = 0.25, 2.5, (0.55, 0.55, 0.55, 1.0)


class Frames(Hook):
    """The plant's configuration at the video's frame times, and whether the push acts then."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.qpos: list[np.ndarray] = []
        self.t: list[float] = []
        self.pushing: list[bool] = []

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Keep the configuration when a frame falls in this step."""
        if len(self.t) <= (t + 1e-9) * self.fps:
            self.qpos.append(runner.sim.data.qpos.copy())
            self.t.append(t)
            self.pushing.append(bool(runner.push_active))


def render_balance_video(robot: Robot, frames: Frames, push: PushHook, path: str, caption: str,
                         width: int = 640, height: int = 480) -> int:
    """Replay the recorded frames offscreen (the camera follows the base, a red arrow while pushed); return the count.

    Raises:
        VideoError: Bad file type or size.
        RenderingUnavailable: No OpenGL context.
    """
    from wbc.apps.video import PUSH_RGBA, FrameRenderer, View, write_video

    model = robot.mj_model
    data = mujoco.MjData(model)
    height_m = float(frames.qpos[0][2]) if frames.qpos else 0.3
    view = View(lookat=(0.0, 0.0, 0.6 * height_m), distance=4.0 * height_m + 0.6, azimuth=135.0, elevation=-15.0)
    body = model.body(push.push.body or robot.push_body).id
    force = np.asarray(push.push.force, dtype=float)

    def images() -> Any:
        with FrameRenderer(model, width, height, view) as renderer:
            for qpos, t, pushing in zip(frames.qpos, frames.t, frames.pushing, strict=True):
                data.qpos[:] = qpos
                mujoco.mj_kinematics(model, data)
                renderer.camera.lookat[:] = (qpos[0], qpos[1], 0.6 * height_m)
                renderer.update(data)
                add_floor_grid(renderer, qpos[:2])
                if pushing and np.linalg.norm(force) > 0.0:
                    tip = data.xpos[body].copy()
                    renderer.add_segment(mujoco.mjtGeom.mjGEOM_ARROW, 0.015, tip - VIDEO_ARROW_M_PER_N * force, tip,
                                         PUSH_RGBA)
                yield renderer.render((caption, f"t = {t:.2f} s"))

    return write_video(path, images(), frames.fps)


def add_floor_grid(renderer: Any, centre: np.ndarray) -> None:
    """Lines on the floor every :data:`GRID_PITCH_M` (world-fixed) within :data:`GRID_HALF_M` of ``centre`` (x, y)."""
    lo = np.floor((np.asarray(centre, dtype=float) - GRID_HALF_M) / GRID_PITCH_M) * GRID_PITCH_M
    n = int(round(2.0 * GRID_HALF_M / GRID_PITCH_M)) + 1
    z = 1e-3
    for k in range(n):
        x, y = lo[0] + k * GRID_PITCH_M, lo[1] + k * GRID_PITCH_M
        renderer.add_segment(mujoco.mjtGeom.mjGEOM_LINE, 1.0, np.array([x, lo[1], z]),
                             np.array([x, lo[1] + 2.0 * GRID_HALF_M, z]), GRID_RGBA)
        renderer.add_segment(mujoco.mjtGeom.mjGEOM_LINE, 1.0, np.array([lo[0], y, z]),
                             np.array([lo[0] + 2.0 * GRID_HALF_M, y, z]), GRID_RGBA)


def write_force_figure(robot: Robot, log: BalanceLog, scenario: Scenario, path: str) -> str:
    r"""Plot, per foot, the QP's and MuJoCo's normal and tangential forces against time; write ``path``.

    One column per foot. Rows: the normal force [N]; the tangential force [N] with the QP's cone
    edge :math:`\mu f_n`; for a sole, its centre of pressure along the sole and across it [mm]
    (in the sole's frame). The push's window is shaded. MuJoCo's forces are ``mj_contactForce``'s
    on the step the QP's torque was applied.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    contacts = log.controller.contacts
    t = np.array(log.t)
    qp, mj = np.array(log.qp_wrenches), np.array(log.mj_wrenches)
    qp_cop, mj_cop = np.array(log.qp_cop) * 1e3, np.array(log.mj_cop) * 1e3
    soles = any(c.size == 6 for c in contacts)
    rows = 4 if soles else 2
    n = len(contacts)
    fig, axes = plt.subplots(rows, n, figsize=(max(3.4 * n + 1.0, 9.0), 2.1 * rows + 1.4), sharex=True, squeeze=False)
    qp_style = {"color": "tab:blue", "lw": 2.6, "alpha": 0.55, "label": "contact QP (planned)"}
    mj_style = {"color": "black", "lw": 0.9, "ls": "--", "label": "MuJoCo (mj_contactForce)"}
    push_end = scenario.push_start + scenario.push_duration
    pushed = scenario.push_force > 0.0 and scenario.push_duration > 0.0
    for i, contact in enumerate(contacts):
        mu = contact.mu
        series = [
            (qp[:, i, 2], mj[:, i, 2], "normal force [N]"),
            (np.linalg.norm(qp[:, i, :2], axis=1), np.linalg.norm(mj[:, i, :2], axis=1), "tangential force [N]"),
        ]
        if soles:
            series += [(qp_cop[:, i, 0], mj_cop[:, i, 0], "CoP along the sole [mm]"),
                       (qp_cop[:, i, 1], mj_cop[:, i, 1], "CoP across the sole [mm]")]
        for r, (a, b, label) in enumerate(series):
            ax = axes[r][i]
            if pushed:
                ax.axvspan(scenario.push_start, push_end, color="tab:red", alpha=0.15, lw=0,
                           label=f"push {scenario.push_force:g} N, {scenario.push_duration:g} s")
            ax.plot(t, a, **qp_style)
            ax.plot(t, b, **mj_style)
            if r == 1:
                ax.plot(t, mu * qp[:, i, 2], color="tab:gray", lw=0.8, ls=":", label=f"QP's cone edge μ f_n (μ {mu:g})")
            if r >= 2 and contact.size == 6:
                half = contact.half_length if r == 2 else contact.half_width  # type: ignore[attr-defined]
                ax.axhline(1e3 * half, color="tab:gray", lw=0.8, ls="-.", label="the QP's sole edges")
                ax.axhline(-1e3 * half, color="tab:gray", lw=0.8, ls="-.")
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_ylabel(label)
        axes[0][i].set_title(contact.name, fontsize=10)
        axes[-1][i].set_xlabel("t [s]")
    # The axes' scales from the quiet and pushed steps, not the landing's first steps.
    settled = t >= min(QUIET_SETTLE_S, t[-1]) if t.size else t
    for r in range(rows):
        values = np.concatenate([np.asarray(line.get_ydata(), dtype=float)[settled] for ax in axes[r]
                                 for line in ax.get_lines() if len(line.get_ydata()) == len(t)]
                                + [np.asarray(line.get_ydata(), dtype=float) for ax in axes[r]
                                   for line in ax.get_lines() if len(line.get_ydata()) != len(t)])
        values = values[np.isfinite(values)]
        if values.size:
            lo, hi = float(values.min()), float(values.max())
            pad = 0.08 * max(hi - lo, 1e-3)
            for ax in axes[r]:
                ax.set_ylim(lo - pad, hi + pad)
    handles, labels = axes[1][0].get_legend_handles_labels()
    if soles:
        h2, l2 = axes[2][0].get_legend_handles_labels()
        handles, labels = handles + [h for h, x in zip(h2, l2, strict=True) if x not in labels], \
            labels + [x for x in l2 if x not in labels]
    fig.legend(handles, labels, loc="lower center", ncol=3 if soles else len(labels), fontsize=8, frameon=False)
    push_text = (f"a {scenario.push_force:g} N push for {scenario.push_duration:g} s at {scenario.push_start:g} s"
                 if pushed else "no push")
    agreement = force_agreement(log, scenario)
    quiet = agreement["qp_mujoco_normal_gap_quiet_max_n"]
    fig.suptitle(f"{robot.name}: the contact QP's planned foot forces against MuJoCo's on the same steps, "
                 f"{push_text}\n(axes scaled after the first {QUIET_SETTLE_S:g} s, the landing"
                 + (f"; quiet steps: normal forces within {quiet:.2f} N)" if quiet is not None else ")"),
                 fontsize=10)
    fig.tight_layout(rect=(0.0, 0.05 if soles else 0.06, 1.0, 1.0))
    import os

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

