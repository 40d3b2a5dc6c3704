"""The push sweep's bounds and pictures: the linear inverted pendulum's no-step bounds, and survived against fell."""

from __future__ import annotations

import csv
import math
from typing import Any

import numpy as np
import pinocchio as pin

from wbc.contacts import foot_contacts
from wbc.robot import Robot
from wbc.robots.legged import stance

#: A foot that moved this far in a run slid, in the sweep's figure [m] (the issue's bound on a push's slip).
SLID_M = 0.02

def lip_impulse_bound(robot: Robot, direction: np.ndarray) -> tuple[float, float, float]:
    r"""The no-step bound of a linear inverted pendulum on the robot's support: ``(M omega h, omega, h)``.

    A push of impulse :math:`p` gives the centre of mass the velocity
    :math:`p / M`; with no step it can be stopped only while its capture point
    :math:`\dot c / \omega` stays inside the support, so :math:`p \le M \omega h`,
    :math:`\omega = \sqrt{g / z_{com}}` and :math:`h` the distance from the
    centre of mass to the support's edge along the push (the feet's contact
    points, or the soles' rectangles, in the stance).
    """
    model = robot.pin_model
    data = model.createData()
    q = stance(robot)
    com = pin.centerOfMass(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    unit = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    reach = []
    for contact in foot_contacts(robot):
        contact.bind(model)
        p, R = contact.point(model, data)
        if contact.size == 6:
            X, Y = contact.half_length, contact.half_width  # type: ignore[attr-defined]
            corners = [p + R @ np.array([sx * X, sy * Y, 0.0]) for sx in (1.0, -1.0) for sy in (1.0, -1.0)]
        else:
            corners = [p]
        reach += [float((c - com)[:2] @ unit[:2]) for c in corners]
    h = max(reach)
    omega = math.sqrt(9.81 / com[2])
    return robot.mass * omega * h, omega, h


def lip_force_bound(bound: tuple[float, float, float], duration: float) -> float:
    r"""The largest constant push of ``duration`` [s] a linear inverted pendulum survives without a step [N].

    ``bound`` is :func:`lip_impulse_bound`'s ``(M omega h, omega, h)``. With
    the centre of pressure at the support's edge :math:`h` from the start,
    the capture point :math:`\xi = c + \dot c/\omega` of the pendulum pushed
    by :math:`F` obeys :math:`\dot\xi = \omega(\xi - h) + F/(M\omega)`; from
    :math:`\xi(0) = 0` it stays inside (:math:`\xi(T) \le h`) while

    .. math:: F \le M\omega^2 h\, \frac{e^{\omega T}}{e^{\omega T} - 1}.

    A short push tends to the impulse bound :math:`F T \le M\omega h`, a long
    one to the static :math:`F \le M g h / z_{com}`.
    """
    impulse, omega, _ = bound
    growth = math.exp(omega * duration)
    return impulse * omega * growth / (growth - 1.0)


def write_sweep(rows: list[dict[str, Any]], bound: tuple[float, float, float], folder: str) -> tuple[str, str]:
    """Write ``sweep.csv`` and ``sweep.png`` (survived and fell against the LIP bound) into ``folder``."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    csv_path, png_path = os.path.join(folder, "sweep.csv"), os.path.join(folder, "sweep.png")
    with open(csv_path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    kinds = (
        ("stood", "o", "C0", lambda r: not r["fell"] and r["max_foot_slip_m"] < SLID_M),
        (f"stood, a foot slid {SLID_M * 100:g} cm or more", "s", "C2",
         lambda r: not r["fell"] and not r["max_foot_slip_m"] < SLID_M),
        ("fell", "x", "C1", lambda r: r["fell"]),
    )
    for label, marker, colour, kind in kinds:
        pts = [(r["push_duration_s"], r["push_force_n"]) for r in rows if kind(r)]
        if pts:
            ax.scatter(*zip(*pts, strict=True), marker=marker, color=colour, label=label, zorder=3)
    impulse, _, h = bound
    d = np.linspace(min(r["push_duration_s"] for r in rows) * 0.8, max(r["push_duration_s"] for r in rows) * 1.2, 50)
    ax.plot(d, impulse / d, "k--", label=f"LIP no-step bound, as an impulse: M ω h = {impulse:.1f} N·s (h {h * 100:.1f} cm)")
    ax.plot(d, [lip_force_bound(bound, T) for T in d], "k:",
            label="LIP no-step bound for a push of that duration (capture point at the edge)")
    ax.set_xlabel("push duration [s]")
    ax.set_ylabel("push force [N]")
    ax.set_title(f"{rows[0]['robot']}: pushes survived without a step, against the LIP bounds")
    ax.set_ylim(0.0, 1.5 * max(r["push_force_n"] for r in rows))  # room for the legend above the points
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return csv_path, png_path
