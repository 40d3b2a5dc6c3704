"""Step a robot's MuJoCo model with joint torques and external pushes: one plant, fixed or floating base."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from wbc._validation import vector
from wbc.exceptions import TaskDefinitionError
from wbc.robots.legged import stance

if TYPE_CHECKING:
    from collections.abc import Iterator

    from wbc.robot import Robot


class MujocoSim:
    """The MuJoCo plant of a robot, fixed or floating base, stepped one control period at a time.

    A step is split as MuJoCo intends for control: :meth:`observe` runs the
    position and velocity stages (``mj_step1``), the controller reads the
    state, :meth:`step` applies torque and perturbation and finishes the step
    (``mj_step2``). Sensor readings after :meth:`step` belong to the same
    instant as the state read before it.

    The state is read and set in Pinocchio's coordinates
    (:meth:`wbc.Robot.from_mujoco`, :meth:`wbc.Robot.to_mujoco`): on a
    floating base the free joint's quaternion and velocity are converted; the
    model's other degrees of freedom (a scene's objects) are left out.

    Args:
        robot: The robot whose ``mj_model`` is simulated.
        q0: Initial configuration, shape ``(n_q,)`` [rad]; default the home
            (a floating robot's balance stance, :func:`wbc.robots.legged.stance`).
        v0: Initial velocities, shape ``(n_v,)`` [rad/s]; default zero.
        model: The MuJoCo model simulated, if not ``robot.mj_model``: one with the same joints and
            actuators (:func:`wbc.apps.faults.plant_model`'s, a payload or a floor the controller
            does not know).
    """

    def __init__(self, robot: Robot, q0: np.ndarray | None = None, v0: np.ndarray | None = None,
                 model: mujoco.MjModel | None = None) -> None:
        self.robot = robot
        self.model = robot.mj_model if model is None else model
        self.data = mujoco.MjData(self.model)
        m = self.model
        qpos = [m.joint(n).qposadr[0] for n in robot.joint_names]
        dof = [m.joint(n).dofadr[0] for n in robot.joint_names]
        if robot.floating:  # the free joint first, as Pinocchio's free flyer
            free = next(j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE)
            qpos = [*range(m.jnt_qposadr[free], m.jnt_qposadr[free] + 7), *qpos]
            dof = [*range(m.jnt_dofadr[free], m.jnt_dofadr[free] + 6), *dof]
        self._qpos = np.array(qpos)
        self._dof = np.array(dof)
        self._act = np.array([m.actuator(n).id for n in robot.joint_names])
        self._site = _find(m, mujoco.mjtObj.mjOBJ_SITE, robot.ee_frame)
        force, torque = (_find(m, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in ("flange_force", "flange_torque"))
        self._force_adr = m.sensor_adr[force] if force >= 0 else -1
        self._torque_adr = m.sensor_adr[torque] if torque >= 0 else -1
        self._feet = [m.body(f).id for f in robot.feet]
        self._floating = robot.floating
        self._push_force = np.zeros(3)
        self._push_body = -1
        self._push_offset: np.ndarray | None = None
        if q0 is None:
            q0 = stance(robot) if robot.floating else robot.home
        self.reset(q0, v0)

    @property
    def timestep(self) -> float:
        """Simulation step [s]."""
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Reset to state ``(q0, v0)`` at time 0."""
        q0 = vector("q0", q0, self.robot.nq)
        v0 = np.zeros(self.robot.nv) if v0 is None else vector("v0", v0, self.robot.nv)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos], self.data.qvel[self._dof] = self.robot.to_mujoco(q0, v0)
        mujoco.mj_forward(self.model, self.data)
        self.clear_push()

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """Compute positions and velocities (``mj_step1``); return Pinocchio's ``(q, v)`` (copies)."""
        mujoco.mj_step1(self.model, self.data)
        qpos, qvel = self.data.qpos[self._qpos], self.data.qvel[self._dof]  # copies (an index array's)
        return self.robot.from_mujoco(qpos, qvel) if self._floating else (qpos, qvel)

    def ee_position(self) -> np.ndarray:
        """End-effector site position in the world, shape ``(3,)`` [m]."""
        if self._site < 0:  # tested here, not in a call: a log reads it every step
            self._lacks(f"site {self.robot.ee_frame!r}")
        return self.data.site_xpos[self._site].copy()

    def ee_rotation(self) -> np.ndarray:
        """End-effector site orientation in the world, a rotation matrix ``(3, 3)``."""
        if self._site < 0:  # tested here, not in a call: a log reads it every step
            self._lacks(f"site {self.robot.ee_frame!r}")
        return self.data.site_xmat[self._site].reshape(3, 3).copy()

    def ee_velocity(self) -> np.ndarray:
        """End-effector site linear velocity in the world, shape ``(3,)`` [m/s]."""
        if self._site < 0:  # tested here, not in a call: a log reads it every step
            self._lacks(f"site {self.robot.ee_frame!r}")
        out = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._site, out, 0)
        return out[3:]

    def flange_wrench(self) -> np.ndarray:
        """Force and torque sensor readings at the flange, shape ``(6,)``.

        Expressed in the ``attachment_site`` frame [N, N·m]: the wrench the
        flange exerts on the hand and what it carries.

        Raises:
            TaskDefinitionError: The model has no flange sensors (a legged robot).
        """
        if self._force_adr < 0 or self._torque_adr < 0:
            self._lacks("flange sensors ('flange_force', 'flange_torque')")
        d = self.data.sensordata
        return np.concatenate([d[self._force_adr : self._force_adr + 3], d[self._torque_adr : self._torque_adr + 3]])

    def set_push(self, force: np.ndarray, body: str, offset: np.ndarray | None = None) -> None:
        """Apply a constant world-frame force to a body until cleared.

        Args:
            force: Force in world coordinates, shape ``(3,)`` [N].
            body: MuJoCo body name.
            offset: Point of application in the body frame, shape ``(3,)`` [m];
                ``None`` for the body's centre of mass.

        Raises:
            TaskDefinitionError: Unknown body (the message lists the bodies), or
                a name that is not a string.
        """
        names = [self.model.body(i).name for i in range(self.model.nbody)]
        if not isinstance(body, str) or body not in names:
            msg = f"body {body!r} not in the MuJoCo model; bodies: {', '.join(names)}"
            raise TaskDefinitionError(msg)
        self._push_body = self.model.body(body).id
        self._push_force = vector("force", force, 3)
        self._push_offset = None if offset is None else vector("offset", offset, 3)

    @property
    def push_force(self) -> np.ndarray:
        """The force of the push set on the plant (:meth:`set_push`), world frame, shape ``(3,)`` [N]."""
        return self._push_force.copy()

    def clear_push(self) -> None:
        """Remove the external force."""
        self.data.xfrc_applied[:] = 0.0
        self._push_body = -1

    def step(self, tau: np.ndarray, push: bool = False, xfrc: np.ndarray | None = None) -> None:
        """Apply torques (the motors clip them to their range) and finish the step.

        Args:
            tau: Joint torques, shape ``(n_v,)`` [N·m].
            push: Whether the force set by :meth:`set_push` acts during this step.
            xfrc: Further wrenches on the bodies during this step, MuJoCo's
                ``xfrc_applied`` layout, shape ``(n_body, 6)``, world frame,
                at each body's centre of mass [N, N·m] (the live viewer's
                mouse perturbation); ``None`` for none.
        """
        d = self.data
        d.ctrl[self._act] = tau
        d.xfrc_applied[:] = 0.0 if xfrc is None else xfrc
        if push and self._push_body >= 0:
            b = self._push_body
            torque = np.zeros(3)
            if self._push_offset is not None:
                point = d.xpos[b] + d.xmat[b].reshape(3, 3) @ self._push_offset
                torque = np.cross(point - d.xipos[b], self._push_force)
            d.xfrc_applied[b, :3] += self._push_force
            d.xfrc_applied[b, 3:] += torque
        mujoco.mj_step2(self.model, d)

    def push_joint_torque(self) -> np.ndarray:
        r"""The joint torques the push set by :meth:`set_push` exerts at the current state [N·m].

        :math:`J_p(p)^T f` at its point of application :math:`p`
        (MuJoCo's ``mj_applyFT``), on the positions of the last
        :meth:`observe`; zeros when no push is set. Compared with the torque
        limits it says whether the motors can resist the push at all.
        """
        out = np.zeros(self.model.nv)
        if self._push_body >= 0:
            d, b = self.data, self._push_body
            point = d.xipos[b] if self._push_offset is None else d.xpos[b] + d.xmat[b].reshape(3, 3) @ self._push_offset
            mujoco.mj_applyFT(self.model, d, self._push_force, np.zeros(3), point, b, out)
        return out[self._dof].copy()

    def applied_torque(self) -> np.ndarray:
        """Torques the motors applied on the last step (after clipping) [N·m]."""
        return self.data.actuator_force[self._act].copy()

    def contact_wrench(self, geom: str, point: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Sum of the contact forces MuJoCo reports on a geom (``mj_contactForce``).

        Every contact of the current step that involves ``geom`` contributes
        the force the other geom exerts on it: MuJoCo's contact-frame force
        (normal first, then friction), rotated to the world by the contact
        frame (whose first axis, the normal, points from ``geom1`` to
        ``geom2``).

        Args:
            geom: MuJoCo geom name.
            point: Point the torque is taken about, world frame, shape
                ``(3,)`` [m]; ``None`` for the geom's centre.

        Returns:
            ``(wrench, n)``: the force on the geom and the torque about
            ``point``, world frame, shape ``(6,)`` [N, N·m], and the number of
            contacts that carried it.

        Raises:
            TaskDefinitionError: Unknown geom (the message lists the named ones).
        """
        m, d = self.model, self.data
        try:
            gid = m.geom(geom).id
        except KeyError:
            names = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name]
            msg = f"geom {geom!r} not in the MuJoCo model; named geoms: {', '.join(names)}"
            raise TaskDefinitionError(msg) from None
        about = d.geom_xpos[gid] if point is None else vector("point", point, 3)
        total = np.zeros(6)
        count = 0
        for c, local in self._contact_forces():
            if gid not in (c.geom1, c.geom2):
                continue
            frame = c.frame.reshape(3, 3)
            force = frame.T @ local[:3]
            torque = frame.T @ local[3:]
            if c.geom1 == gid:  # the force computed is the one on geom2
                force, torque = -force, -torque
            total[:3] += force
            r = c.pos - about
            total[3:] += torque + (r[1] * force[2] - r[2] * force[1], r[2] * force[0] - r[0] * force[2],
                                   r[0] * force[1] - r[1] * force[0])
            count += 1
        return total, count

    def foot_positions(self) -> np.ndarray:
        """A floating robot's feet's positions (their links' origins) in the world, ``(n_feet, 3)`` [m]."""
        return self.data.xpos[self._feet].copy()

    def foot_forces(self) -> np.ndarray:
        """The floor's force on each foot, world axes, of the step just taken, ``(n_feet, 3)`` [N]."""
        return self.foot_wrenches(self.foot_positions())[:, :3]

    def foot_wrenches(self, points: np.ndarray) -> np.ndarray:
        """The floor's wrench on each foot about ``points`` (``(n_feet, 3)``, world), ``(n_feet, 6)``.

        Force then moment, world axes [N, N·m]: every contact's force (``mj_contactForce``) and its
        moment about the foot's point, of the step just taken, so a sole's centre of pressure can be
        compared with the QP's.
        """
        m = self.model
        out = np.zeros((len(self._feet), 6))
        for contact, wrench in self._contact_forces():
            world = contact.frame.reshape(3, 3).T @ wrench[:3]
            b1, b2 = m.geom_bodyid[contact.geom1], m.geom_bodyid[contact.geom2]
            if b1 == 0 and b2 in self._feet:
                foot, f = self._feet.index(b2), world
            elif b2 == 0 and b1 in self._feet:
                foot, f = self._feet.index(b1), -world
            else:
                continue
            out[foot, :3] += f
            r = contact.pos - points[foot]
            # r x f written out: np.cross's own products and differences, without its ~15 µs of array handling
            out[foot, 3:] += (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])
        return out

    def _contact_forces(self) -> Iterator[tuple[Any, np.ndarray]]:
        """Each contact of the current step with the force on ``geom2`` from ``geom1``, contact frame, ``(6,)``."""
        m, d = self.model, self.data
        local = np.zeros(6)
        for i in range(d.ncon):
            mujoco.mj_contactForce(m, d, i, local)
            yield d.contact[i], local

    def _lacks(self, what: str) -> None:
        """Raise: the model has no ``what``."""
        msg = f"the MuJoCo model of {self.robot.name!r} has no {what}"
        raise TaskDefinitionError(msg)


def _find(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of the object ``name`` of ``kind`` in ``model``, or -1 if it has none."""
    return int(mujoco.mj_name2id(model, kind, name))
