r"""The base's position and velocity from an IMU and the legs' kinematics: a linear Kalman filter.

A real legged robot does not measure its base's position and linear velocity: an IMU gives the
base's orientation :math:`R` (world from base), its angular velocity :math:`\omega` (base axes) and
its specific force :math:`f` (base axes, what an accelerometer reads: the acceleration less
gravity), the encoders give the joints. The filter is the one of Bloesch et al. (2013) in the
linear form MIT's Cheetah 3 runs (Bledt et al. 2018): with :math:`R` taken from the IMU, the state

.. math:: x = (p,\ v,\ p_1, \dots, p_n) \in \mathbb R^{6 + 3n}

(the base's position and velocity and each contact point's position, world axes) evolves linearly,

.. math:: p^+ = p + v\,\Delta t + \tfrac12 a\,\Delta t^2, \quad v^+ = v + a\,\Delta t, \quad
    p_i^+ = p_i, \qquad a = R f + g,

and each contact point gives three linear measurements, from the joints alone
(:math:`r_i(q)`, :math:`J_i(q)`: the point's position and joint Jacobian in the base frame):

.. math:: p_i - p = R\, r_i, \qquad v = -R\,(\omega \times r_i + J_i \dot q), \qquad p_{i,z} = 0,

the last two for a foot in stance only (it does not move; the floor is at :math:`z = 0`). A
swing foot's process noise is large, so its position follows the leg and constrains nothing.

Its output, :meth:`LegOdometry.state`, is Pinocchio's ``(q, v)`` of the robot (the base's
velocity in its own axes), what :meth:`wbc.QPController.step` takes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.contacts import Contact
    from wbc.robot import Robot

__all__ = ["LegOdometry"]

#: Gravity in the world [m/s²].
GRAVITY = np.array([0.0, 0.0, -9.81])


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class LegOdometry:
    """The base's position and linear velocity from the IMU and the stance legs (a linear Kalman filter).

    Args:
        robot: A floating-base robot.
        contacts: Its contact points (:func:`wbc.contacts.foot_contacts`: a point foot's lowest
            point, a sole's centre); their frames and offsets are read.
        accelerometer_noise: Standard deviation of the specific force [m/s²], > 0.
        foot_drift: A stance foot's position random walk [m/√s], > 0.
        swing_drift: A swing foot's [m/√s]: large, so it constrains nothing.
        kinematics_noise: Standard deviation of a foot's measured position relative to the base [m], > 0.
        velocity_noise: Of the base velocity a stance foot gives [m/s], > 0.
        height_noise: Of a stance foot's height above the floor [m], > 0.

    Raises:
        TaskDefinitionError: A fixed-base robot, no contact, or a noise out of range (named).
    """

    def __init__(self, robot: Robot, contacts: Sequence[Contact], accelerometer_noise: float = 0.5,
                 foot_drift: float = 0.002, swing_drift: float = 10.0, kinematics_noise: float = 0.005,
                 velocity_noise: float = 0.05, height_noise: float = 0.005) -> None:
        if not robot.floating:
            msg = f"leg odometry estimates a floating base; the {robot.name} is fixed"
            raise TaskDefinitionError(msg)
        if not contacts:
            msg = "leg odometry needs at least one contact point"
            raise TaskDefinitionError(msg)
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.frames = [self.model.getFrameId(c.frame) for c in contacts]
        self.offsets = [np.asarray(c.offset, dtype=float) for c in contacts]
        self.names = [c.name for c in contacts]
        self.n = len(contacts)
        self.sigma_a = scalar("accelerometer_noise", accelerometer_noise, minimum=0.0, strict_minimum=True)
        self.sigma_foot = scalar("foot_drift", foot_drift, minimum=0.0, strict_minimum=True)
        self.sigma_swing = scalar("swing_drift", swing_drift, minimum=0.0, strict_minimum=True)
        self.sigma_r = scalar("kinematics_noise", kinematics_noise, minimum=0.0, strict_minimum=True)
        self.sigma_v = scalar("velocity_noise", velocity_noise, minimum=0.0, strict_minimum=True)
        self.sigma_z = scalar("height_noise", height_noise, minimum=0.0, strict_minimum=True)
        self.x = np.zeros(6 + 3 * self.n)
        self.P = np.eye(6 + 3 * self.n)
        self.rotation = np.eye(3)
        self.omega = np.zeros(3)
        self.joints = np.zeros(robot.nq - 7)
        self.joint_velocities = np.zeros(robot.na)
        self.started = False

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start from a known state, Pinocchio's ``(q, v)`` (the robot standing where it was put down)."""
        q, v = vector("q", q, self.robot.nq), vector("v", v, self.robot.nv)
        R = self.robot.base_rotation(q)
        r, _ = self._legs(q[7:], v[6:])
        self.x[:3] = q[:3]
        self.x[3:6] = R @ v[:3]
        for i in range(self.n):
            self.x[6 + 3 * i : 9 + 3 * i] = q[:3] + R @ r[i]
        self.P = np.eye(self.x.size) * 1e-6
        self.rotation, self.omega = R, v[3:6].copy()
        self.joints, self.joint_velocities = q[7:].copy(), v[6:].copy()
        self.started = True

    def _legs(self, joints: np.ndarray, joint_velocities: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Each contact point's position in the base frame and its velocity from the joints alone (base still)."""
        q = np.concatenate([np.zeros(3), [0.0, 0.0, 0.0, 1.0], joints])
        v = np.concatenate([np.zeros(6), joint_velocities])
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        positions, velocities = [], []
        for fid, offset in zip(self.frames, self.offsets, strict=True):
            placement = data.oMf[fid]
            r = placement.translation + placement.rotation @ offset
            motion = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            positions.append(r)
            velocities.append(motion.linear + np.cross(motion.angular, r - placement.translation))
        return positions, velocities

    def update(self, dt: float, quaternion: Any, gyro: Any, specific_force: Any, joints: Any,
               joint_velocities: Any, stance: Sequence[bool]) -> None:
        r"""One step: predict with the IMU, correct with the stance legs.

        Args:
            dt: Time since the last update [s], > 0.
            quaternion: The IMU's orientation of the base, ``(x, y, z, w)`` (Pinocchio's order), unit.
            gyro: The base's angular velocity in its own axes ``(3,)`` [rad/s].
            specific_force: The accelerometer's reading in the base's axes ``(3,)`` [m/s²]
                (:math:`R^\top (a - g)`: +9.81 up when still).
            joints: The joints' positions ``(nq - 7,)`` [rad].
            joint_velocities: Their velocities ``(na,)`` [rad/s].
            stance: Per contact (in the order given), whether it is in stance.

        Raises:
            TaskDefinitionError: Not started, or an input of the wrong shape or not finite (named).
        """
        if not self.started:
            msg = "LegOdometry.update before start(q, v): the filter needs a first state"
            raise TaskDefinitionError(msg)
        dt = scalar("dt", dt, minimum=0.0, strict_minimum=True)
        quat = vector("quaternion", quaternion, 4)
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > 1e-6:
            msg = f"quaternion must have unit norm, got {norm:.6g}"
            raise TaskDefinitionError(msg)
        R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
        omega = vector("gyro", gyro, 3)
        f = vector("specific_force", specific_force, 3)
        joints = vector("joints", joints, self.robot.nq - 7)
        qd = vector("joint_velocities", joint_velocities, self.robot.na)
        if len(stance) != self.n:
            msg = f"stance must have one flag per contact ({self.n}), got {len(stance)}"
            raise TaskDefinitionError(msg)
        n, x, P = self.n, self.x, self.P
        # Predict.
        a = R @ f + GRAVITY
        F = np.eye(x.size)
        F[:3, 3:6] = dt * np.eye(3)
        x[:3] += x[3:6] * dt + 0.5 * a * dt * dt
        x[3:6] += a * dt
        Q = np.zeros((x.size, x.size))
        Q[:3, :3] = (0.25 * dt**4 * self.sigma_a**2) * np.eye(3)
        Q[3:6, 3:6] = (dt**2 * self.sigma_a**2) * np.eye(3)
        Q[:3, 3:6] = Q[3:6, :3] = (0.5 * dt**3 * self.sigma_a**2) * np.eye(3)
        for i in range(n):
            sigma = self.sigma_foot if stance[i] else self.sigma_swing
            Q[6 + 3 * i : 9 + 3 * i, 6 + 3 * i : 9 + 3 * i] = (sigma**2 * dt) * np.eye(3)
        P[:] = F @ P @ F.T + Q
        # Correct: every foot's position relative to the base; a stance foot's velocity and height too.
        r, rdot = self._legs(joints, qd)
        rows, z, noise = [], [], []
        for i in range(n):
            H = np.zeros((3, x.size))
            H[:, :3] = -np.eye(3)
            H[:, 6 + 3 * i : 9 + 3 * i] = np.eye(3)
            rows.append(H)
            z.append(R @ r[i])
            noise.append(np.full(3, self.sigma_r if stance[i] else 100.0 * self.sigma_r))
            if stance[i]:
                Hv = np.zeros((3, x.size))
                Hv[:, 3:6] = np.eye(3)
                rows.append(Hv)
                z.append(-R @ (np.cross(omega, r[i]) + rdot[i]))
                noise.append(np.full(3, self.sigma_v))
                Hz = np.zeros((1, x.size))
                Hz[0, 8 + 3 * i] = 1.0
                rows.append(Hz)
                z.append(np.zeros(1))
                noise.append(np.array([self.sigma_z]))
        H = np.vstack(rows)
        y = np.concatenate(z) - H @ x
        S = H @ P @ H.T + np.diag(np.concatenate(noise) ** 2)
        K = np.linalg.solve(S, H @ P).T
        x += K @ y
        P[:] = (np.eye(x.size) - K @ H) @ P
        P[:] = 0.5 * (P + P.T)
        self.rotation, self.omega = R, omega.copy()
        self.joints, self.joint_velocities = joints.copy(), qd.copy()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The estimate as Pinocchio's ``(q, v)``.

        The base's position, the IMU's orientation and the joints; the base's velocity in its own axes.
        """
        quat = pin.Quaternion(self.rotation)
        q = np.concatenate([self.x[:3], [quat.x, quat.y, quat.z, quat.w], self.joints])
        v = np.concatenate([self.rotation.T @ self.x[3:6], self.omega, self.joint_velocities])
        return q, v

    @property
    def velocity(self) -> np.ndarray:
        """The base's estimated linear velocity, world axes ``(3,)`` [m/s]."""
        return self.x[3:6].copy()

    @property
    def position(self) -> np.ndarray:
        """The base's estimated position, world ``(3,)`` [m]."""
        return self.x[:3].copy()
