r"""What one step of the contact QP knows of a floating-base robot: one Pinocchio pass, shared by tasks and contacts.

The decision variables of the contact QP are :math:`x = (\ddot q, f)`:
Pinocchio's tangent-space acceleration (``nv``: the base's, in its own frame,
then the joints') followed by the forces of the active contacts in their
order (3 per point contact, 6 per sole, world axes). A task written on
:math:`\ddot q` alone pads its rows with zeros on :math:`f`
(:meth:`FloatingState.pad`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.contacts import Contact
    from wbc.robot import Robot

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class FloatingState:
    r"""Kinematics and dynamics of a floating-base robot at ``(q, v)``, and the active contacts' rows.

    Attributes:
        q, v: Pinocchio's configuration and velocity.
        M: Mass matrix ``(nv, nv)``; h: bias :math:`h(q, \nu)` ``(nv,)``.
        com, com_velocity: Centre of mass and its velocity in the world [m, m/s].
        com_jacobian: :math:`J_{com}` ``(3, nv)``; com_drift: :math:`\dot J_{com}\nu` [m/s²].
        contacts: The active contacts, in the order of their forces in ``x``.
        slices: Each active contact's slice of ``x``.
        Jc: The active contacts' Jacobians stacked ``(nf, nv)`` (forces enter as :math:`J_c^\top f`).
        contact_rhs: The right side of their motion constraints ``(nf,)``.
        nv, nf, nx: Sizes: velocities, force entries, decision variables.
    """

    def __init__(
        self, robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray, contacts: Sequence[Contact],
    ) -> None:
        model = robot.pin_model
        self.robot, self.model, self.data = robot, model, data
        self.q, self.v = q, v
        nv = robot.nv
        zero = np.zeros(nv)
        # Kinematics with v and zero acceleration (the drifts), the joint Jacobians on it, the centre of mass.
        pin.forwardKinematics(model, data, q, v, zero)
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacements(model, data)
        pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, True)
        self.com = data.com[0].copy()
        self.com_velocity = data.vcom[0].copy()
        self.com_drift = data.acom[0].copy()
        self.com_jacobian = pin.jacobianCenterOfMass(model, data, False).copy()
        M = pin.crba(model, data, q).copy()  # the upper triangle
        lower = np.tril_indices(nv, -1)
        M[lower] = M.T[lower]
        self.M = M
        self.h = pin.nonLinearEffects(model, data, q, v)
        self.nv = nv
        self.contacts = tuple(c for c in contacts if c.active)
        rows, rhs, slices, start = [], [], [], nv
        for contact in self.contacts:
            J, r = contact.kinematics(model, data, v)
            rows.append(J)
            rhs.append(r)
            slices.append(slice(start, start + contact.size))
            start += contact.size
        self.slices = tuple(slices)
        self.nf = start - nv
        self.nx = start
        self.Jc = np.vstack(rows) if rows else np.zeros((0, nv))
        self.contact_rhs = np.concatenate(rhs) if rhs else np.zeros(0)

    def pad(self, A: np.ndarray) -> np.ndarray:
        r"""Rows ``A`` on :math:`\ddot q` (``(k, nv)``) as rows on ``x`` (zeros on the forces)."""
        out = np.zeros((A.shape[0], self.nx))
        out[:, : self.nv] = A
        return out

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """The frame's Jacobian, world axes at its origin, linear rows first, ``(6, nv)``."""
        return pin.getFrameJacobian(self.model, self.data, frame_id, _WORLD)

    def frame_drift(self, frame_id: int) -> np.ndarray:
        r"""The frame's classical acceleration at zero :math:`\ddot q` (:math:`\dot J \nu`), world axes, ``(6,)``."""
        return pin.getFrameClassicalAcceleration(self.model, self.data, frame_id, _WORLD).vector.copy()

    def frame_velocity(self, frame_id: int) -> np.ndarray:
        """The frame's velocity, world axes at its origin, ``(6,)`` [m/s, rad/s]."""
        return pin.getFrameVelocity(self.model, self.data, frame_id, _WORLD).vector.copy()

    def placement(self, frame_id: int) -> pin.SE3:
        """The frame's pose in the world."""
        return self.data.oMf[frame_id]

    def forces(self, x: np.ndarray) -> list[np.ndarray]:
        """Each active contact's force (or wrench) in ``x``, world axes."""
        return [x[s].copy() for s in self.slices]
