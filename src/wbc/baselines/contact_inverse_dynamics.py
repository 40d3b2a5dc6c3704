r"""Whole-body inverse dynamics on contacts, in closed form: the reference a contact QP must reproduce.

For a floating-base robot (:class:`wbc.Robot` with ``floating``) on
point contacts with stacked Jacobian :math:`J_c` (3 rows per contact, world
axes) the law is, with :math:`\nu` Pinocchio's velocity:

1. A configuration PD in the tangent space, base and joints together:
   :math:`a_{ref} = k_p (q_d \ominus q) - k_d \nu`.
2. Made consistent with the contacts (no foot accelerates):
   :math:`a = N a_{ref} - J_c^+ \dot J_c \nu`, :math:`N = I - J_c^+ J_c`,
   so :math:`J_c a + \dot J_c \nu = 0`.
3. The contact forces: the least-norm :math:`f` that the unactuated base
   rows allow, :math:`J_u^\top f = M_u a + h_u` (the 6 Newton-Euler
   equations of the whole robot).
4. The torques from the actuated rows: :math:`\tau = M_a a + h_a - J_a^\top f`.

So :math:`M a + h = S^\top \tau + J_c^\top f` holds exactly, the contacts do
not move, and the total contact wrench equals the rate of the centroidal
momentum plus the weight. Nothing keeps :math:`f` inside a friction cone or
its normal part positive: that is the QP's work; in a symmetric stance the
least-norm forces are positive and inside the cone (the tests check where).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import vector
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.tasks.acceleration_gains import AccelerationGains

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ContactInverseDynamics(AccelerationGains):
    r"""The closed-form contact inverse dynamics above, as a controller ``tau = law(q, v, t)``.

    ``q`` and ``v`` are Pinocchio's (``[p, quat_xyzw, q_j]`` and the base-frame
    free-flyer velocity); :meth:`wbc.Robot.from_mujoco`
    maps MuJoCo's. The torque is for the actuated joints only.

    Args:
        robot: The floating-base robot.
        contacts: The contact frames (point contacts); default the robot's feet.
        target: The configuration :math:`q_d` the PD pulls to; default the
            robot's standing pose.
        kp: :math:`k_p`, a scalar or one per velocity coordinate
            (``(nv,)``: base linear, base angular, joints) [1/s²]; default 400.
        kd: :math:`k_d` [1/s]; default :math:`2\sqrt{k_p}` (critical).
        stiffness: Deprecated name of ``kp``; damping: of ``kd`` (a :class:`DeprecationWarning`).

    Attributes:
        forces: The last step's contact forces, shape ``(n_c, 3)``, world axes [N].
        acceleration: The last step's :math:`a`, shape ``(nv,)``.
    """

    name = "contact-id"

    def __init__(
        self,
        robot: Robot,
        contacts: Sequence[str] | None = None,
        target: Any = None,
        kp: Any = None,
        kd: Any = None,
        *,
        stiffness: Any = None,
        damping: Any = None,
    ) -> None:
        self.robot = robot
        self._data = robot.pin_model.createData()
        self._zero = np.zeros(robot.nv)
        self.init_gains(kp, kd, 400.0, size=robot.nv, stiffness=stiffness, damping=damping)
        self.target = robot.standing.copy() if target is None else self._configuration("target", target)
        self.set_contacts(robot.feet if contacts is None else contacts)
        self.forces = np.zeros((len(self.contacts), 3))
        self.acceleration = np.zeros(robot.nv)

    def _configuration(self, name: str, value: Any) -> np.ndarray:
        q = vector(name, value, self.robot.nq)
        self.robot.base_rotation(q)  # the quaternion must be a unit one
        return q

    def set_contacts(self, frames: Sequence[str]) -> None:
        """Switch the active contacts (a lifted foot leaves the list).

        Raises:
            FrameNotFound: A frame the model does not have.
            TaskDefinitionError: No contact at all (the base rows then have no force to balance them).
        """
        model = self.robot.pin_model
        frames = tuple(frames)
        if not frames:
            msg = "contacts must name at least one frame: with none, nothing holds the floating base"
            raise TaskDefinitionError(msg)
        for frame in frames:
            if not model.existFrame(frame):
                raise FrameNotFound(frame, [f.name for f in model.frames])
        self.contacts = frames
        self._ids = [model.getFrameId(frame) for frame in frames]
        self.forces = np.zeros((len(frames), 3))

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The actuated joints' torques [N·m] at Pinocchio's state ``(q, v)``."""
        robot, model, data = self.robot, self.robot.pin_model, self._data
        q = self._configuration("q", q)
        v = vector("v", v, robot.nv)
        # Kinematics once (with v, for the contacts' Jdot v), the Jacobians on it, then M and h.
        pin.forwardKinematics(model, data, q, v, self._zero)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacements(model, data)
        Jc = np.vstack([pin.getFrameJacobian(model, data, fid, _WORLD)[:3] for fid in self._ids])
        dJv = np.concatenate([pin.getFrameClassicalAcceleration(model, data, fid, _WORLD).linear for fid in self._ids])
        pin.crba(model, data, q)
        M = np.triu(data.M) + np.triu(data.M, 1).T
        h = pin.nonLinearEffects(model, data, q, v)
        a_ref = self.kp * pin.difference(model, q, self.target) - self.kd * v
        Jc_pinv = np.linalg.pinv(Jc)
        a = a_ref - Jc_pinv @ (Jc @ a_ref) - Jc_pinv @ dJv
        rhs = M @ a + h
        f = np.linalg.lstsq(Jc[:, :6].T, rhs[:6], rcond=None)[0]
        self.acceleration = a
        self.forces = f.reshape(-1, 3)
        return rhs[6:] - Jc[:, 6:].T @ f
