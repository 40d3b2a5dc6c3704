r"""What a URDF does not state, computed for the robot: armature, joint damping, torque rate, limits, home, circle.

Each default is scaled from the Panda's figures (:data:`PANDA_REFERENCE_TORQUE` and the
lab's values), as :func:`wbc.robots.urdf.from_urdf` applies them.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from wbc.exceptions import UrdfError
from wbc.robot import JointLimits
from wbc.trajectory import Circle

#: The Panda's figures the defaults are scaled from: its 87 N·m joints have the
#: lab's 0.1 kg·m² armature, 5 N·m·s/rad joint damping and, at Franka's
#: 1000 N·m/s torque-rate limit, ramp to full torque in 87 ms.
PANDA_REFERENCE_TORQUE = 87.0
PANDA_REFERENCE_ARMATURE = 0.1
PANDA_REFERENCE_TORQUE_RATE = 1000.0
#: The lab's joint damping [N·m·s/rad] at the Panda's 87 N·m and 12 N·m joints.
LAB_DAMPING_AT = ((87.0, 5.0), (12.0, 2.0))


def default_armature(tau_max: np.ndarray) -> np.ndarray:
    r"""Rotor inertia at each joint, in proportion to its effort limit [kg·m²].

    :math:`I_{a,i} = 0.1 \cdot \tau_{max,i} / 87`: the lab's 0.1 kg·m² at the
    Panda's 87 N·m joints (a motor and gearbox sized for a torque bring a
    reflected inertia that grows with it). A URDF states no armature.
    """
    return PANDA_REFERENCE_ARMATURE * np.asarray(tau_max, dtype=float) / PANDA_REFERENCE_TORQUE


def _damping_exponent() -> float:
    (tau_a, d_a), (tau_b, d_b) = LAB_DAMPING_AT
    return math.log(d_b / d_a) / math.log(tau_b / tau_a)


def default_joint_damping(tau_max: np.ndarray) -> np.ndarray:
    r"""Joint damping of the controllers' joint-space terms, from each effort limit [N·m·s/rad].

    The power law through the lab's two Panda values (5 N·m·s/rad at 87 N·m,
    2 N·m·s/rad at 12 N·m):

    .. math:: d_i = 5\,(\tau_{max,i} / 87)^{p}, \qquad p = \frac{\ln(2/5)}{\ln(12/87)} \approx 0.463,

    so the Panda's own effort limits give the lab's
    ``[5, 5, 5, 5, 2, 2, 2]`` and a joint with half the torque gets about
    73 % of the damping.
    """
    (tau_a, d_a), _ = LAB_DAMPING_AT
    return d_a * (np.asarray(tau_max, dtype=float) / tau_a) ** _damping_exponent()


def default_torque_rate(tau_max: np.ndarray) -> float:
    r"""Torque-rate limit, one for every joint [N·m/s].

    :math:`r = 1000 \cdot \max_i \tau_{max,i} / 87`: the strongest joint ramps
    to its full torque in 87 ms, as the Panda's 87 N·m joints do at Franka's
    1000 N·m/s.
    """
    return PANDA_REFERENCE_TORQUE_RATE * float(np.max(tau_max)) / PANDA_REFERENCE_TORQUE


def _sample_states(limits: JointLimits, n: int) -> np.ndarray:
    """``n`` configurations spread over the ranges (a fixed seed: the default is a function of the robot)."""
    rng = np.random.default_rng(0)
    return rng.uniform(limits.q_lower, limits.q_upper, size=(n, limits.q_lower.shape[0]))


def default_acceleration_limits(model: pin.Model, limits: JointLimits, samples: int = 256) -> np.ndarray:
    r"""Deceleration each joint is sure to have for stopping, for the viability bounds [rad/s²].

    Over ``samples`` configurations spread over the ranges (a fixed seed), the
    heaviest a joint gets, :math:`\max_q M_{ii}(q)` (armature included), and
    the most of its torque gravity takes, :math:`\max_q |g_i(q)|`:

    .. math:: \ddot q_{max,i} = \tfrac12\,\frac{\max(\tau_{max,i} - \max_q |g_i|,\; 0.1\,\tau_{max,i})}{\max_q M_{ii}(q)}

    half what the motor has left after gravity, at the heaviest inertia (a
    margin for the coupling with the other joints). A URDF states none. On the
    Panda the rule gives [11.6, 4.2, 17.9, 28.2, 29.3, 29.4, 56.1] rad/s²
    against Franka's datasheet [15, 7.5, 10, 12.5, 15, 20, 20]
    (:data:`wbc.robots.PANDA_ACCELERATION_LIMITS`, which the Panda keeps):
    within a factor of 3, more cautious at the heavy shoulder, bolder at the
    light wrist.
    """
    data = model.createData()
    inertia = np.zeros(model.nv)
    gravity = np.zeros(model.nv)
    for q in _sample_states(limits, samples):
        inertia = np.maximum(inertia, np.diag(pin.crba(model, data, q)))
        gravity = np.maximum(gravity, np.abs(pin.computeGeneralizedGravity(model, data, q)))
    left = np.maximum(limits.tau_max - gravity, 0.1 * limits.tau_max)
    return 0.5 * left / inertia


def _manipulability(model: pin.Model, data: pin.Data, fid: int, q: np.ndarray, rows: int) -> float:
    J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:rows]
    return float(np.linalg.slogdet(J @ J.T + 1e-12 * np.eye(rows))[1])


def default_home(model: pin.Model, ee_frame: str, limits: JointLimits, iterations: int = 300) -> np.ndarray:
    r"""A well-conditioned start configuration, near the middle of the ranges, the hand up and in front [rad].

    From the middle of each range (each joint bent by a tenth of its
    half-range, alternately, to leave a singular middle such as the UR5's
    stretched zero), a projected gradient ascent (finite differences, fixed
    step, deterministic) on

    .. math:: \log\det(J J^T) - \sum_i \Big(\frac{q_i - \bar q_i}{h_i}\Big)^2
        - 100\,\Big(\frac{z_{ee} - z_{ref}}{\ell}\Big)^2
        - 100 \sum_k \Big(\frac{\max(0,\, 0.1\,\ell - z_k)}{\ell}\Big)^2

    with :math:`J` the end effector's Jacobian (its 6 rows, or its 3
    translational rows for an arm of fewer than 6 joints), :math:`\bar q_i`
    and :math:`h_i` the middle and half-width of joint i's range (at most
    :math:`\pi`), :math:`\ell` the arm's length (:func:`arm_length`),
    :math:`z_{ref}` the height of the second joint plus :math:`0.2\,\ell`
    (the hand a little above the shoulder) and :math:`z_k` the height of
    every joint after the second (the first two do not move up or down on a
    vertical first axis) and of the end effector, all at least
    :math:`0.1\,\ell` off the floor: as far from a singularity as the
    ranges' middles allow.
    The result stays 5 % of each range inside it.
    """
    data = model.createData()
    fid = model.getFrameId(ee_frame, pin.FrameType.BODY)
    rows = 6 if model.nv >= 6 else 3
    lower, upper = limits.q_lower, limits.q_upper
    middle = 0.5 * (lower + upper)
    half = np.minimum(0.5 * (upper - lower), math.pi)
    inner_lo, inner_hi = lower + 0.05 * (upper - lower), upper - 0.05 * (upper - lower)
    length = arm_length(model, ee_frame)
    pin.framesForwardKinematics(model, data, middle)
    z_ref = float(data.oMi[min(2, model.njoints - 1)].translation[2]) + 0.2 * length

    def score(q: np.ndarray) -> float:
        pin.framesForwardKinematics(model, data, q)
        heights = [data.oMi[j].translation[2] for j in range(3, model.njoints)]
        z_ee = data.oMf[fid].translation[2]
        heights.append(z_ee)
        floor = sum(max(0.0, 0.1 * length - z) ** 2 for z in heights)
        return (_manipulability(model, data, fid, q, rows) - float(np.sum(((q - middle) / half) ** 2))
                - 100.0 * ((z_ee - z_ref) ** 2 + floor) / length**2)

    q = np.clip(middle + 0.1 * half * (-1.0) ** np.arange(model.nv), inner_lo, inner_hi)
    step, eps = 0.05, 1e-6
    for _ in range(iterations):
        base = score(q)
        grad = np.array([(score(q + eps * e) - base) / eps for e in np.eye(model.nv)])
        norm = float(np.linalg.norm(grad))
        if norm < 1e-6:
            break
        q = np.clip(q + step * grad / max(norm, 1.0), inner_lo, inner_hi)
    return q


def arm_length(model: pin.Model, ee_frame: str) -> float:
    """Sum of the distances between successive joints and on to the end effector [m] (at least the reach)."""
    fid = model.getFrameId(ee_frame, pin.FrameType.BODY)
    total = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(2, model.njoints))
    return total + float(np.linalg.norm(model.frames[fid].placement.translation))


def default_circle(model: pin.Model, ee_frame: str, home: np.ndarray) -> Circle:
    r"""A horizontal circle near the end effector's home position, at the lab's 0.25 Hz.

    With :math:`p` the home position of the end effector, :math:`\rho` its
    distance from the base's vertical axis and :math:`u` the horizontal unit
    vector toward it, the radius is :math:`r = \min(0.10, 0.3\rho)` [m] (the
    lab's 0.10 m where the arm reaches far enough) and the centre
    :math:`p - r u`: the circle passes through the home position, keeps at
    least :math:`\rho - 2r \ge 0.4\rho` from the base's axis (away from the
    shoulder singularity) and stays at the home's height.
    """
    data = model.createData()
    pin.framesForwardKinematics(model, data, home)
    p = data.oMf[model.getFrameId(ee_frame, pin.FrameType.BODY)].translation.copy()
    rho = float(np.hypot(p[0], p[1]))
    if rho < 1e-6:
        msg = f"the home puts {ee_frame!r} on the base's vertical axis: give a circle"
        raise UrdfError(msg)
    u = np.array([p[0], p[1], 0.0]) / rho
    radius = min(0.10, 0.3 * rho)
    return Circle(center=p - radius * u, radius=radius, frequency_hz=0.25)
