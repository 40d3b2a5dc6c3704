r"""Contacts of a floating-base robot with the floor, the pieces of the contact QP (:mod:`wbc.contact_qp`).

A contact adds to the QP's decision variables its force (a
:class:`PointContact`, 3 entries) or its wrench (a :class:`SoleContact`, 6
entries), in the world's axes, and three groups of rows:

* Its motion constraint, stabilised towards the pose the contact had when it
  was switched on (its *anchor*):

  .. math:: J_c \ddot q + \dot J_c \nu = -K_p\, e - K_d\, J_c \nu

  with :math:`e` the position error (and, for a sole, the orientation error
  :math:`\log(R R_a^\top)`) from the anchor. With :math:`K_p = K_d = 0` this
  is the rigid contact :math:`J_c \ddot q + \dot J_c \nu = 0`.
* Its friction: a pyramid of 4 facets inscribed in the cone of coefficient
  :math:`\mu` (:math:`|f_t| \le \tfrac{\mu}{\sqrt 2} f_n` along each
  tangent, so :math:`\|f_t\| \le \mu f_n`), in the contact frame whose
  normal is the floor's.
* A minimum normal force :math:`f_n \ge f_{min}` (a contact never pulls, and
  never lets go unannounced), and, with ``max_normal_force``, an upper bound
  :math:`f_n \le s\,f_{max}` on the same row, its scale :math:`s \in [0, 1]`
  set at run time (:meth:`Contact.set_force_scale`): a foot about to lift
  has its bound ramped to zero over a few steps before its contact is
  switched off, a foot that lands has it ramped up from zero, so its force
  never steps. While :math:`s < 1` the minimum normal force is 0.

A sole (one rigid rectangular foot, half-length :math:`X` along its x axis,
half-width :math:`Y`) has the rows of the contact wrench cone of Caron, Pham
and Nakamura (2015, "Stability of surface contacts for humanoid robots"),
with the inscribed pyramid's coefficient :math:`\mu' = \mu/\sqrt 2`: the
wrenches four corner forces in their pyramids can make, and no other. With
the wrench :math:`(f, \tau)` about the sole's centre in the sole's frame:
the pyramid on :math:`f`; the centre of pressure inside the rectangle,
:math:`|\tau_x| \le Y f_z`, :math:`|\tau_y| \le X f_z`; and the yaw
torque's bounds,

.. math::

    -\mu'(X+Y) f_z + |Y f_x - \mu'\tau_x| + |X f_y - \mu'\tau_y| \le \tau_z
    \le \mu'(X+Y) f_z - |Y f_x + \mu'\tau_x| - |X f_y + \mu'\tau_y|

(8 linear rows). 17 rows in all, with the minimum normal force.

A contact is switched off (a lifted foot) with :meth:`Contact.deactivate`:
its force leaves the QP; :meth:`Contact.activate` anchors it again where the
foot is at the next step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import scalar, vector
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.spec import (
    CONTACT_ANCHOR,
    CONTACT_ANCHOR_ROTATION,
    CONTACT_FIXED,
    CONTACT_KD,
    CONTACT_KP,
    CONTACT_OFFSET,
    CONTACT_UPPER,
    ContactSpec,
    contact_params,
)

if TYPE_CHECKING:
    from wbc.robot import Robot

__all__ = ["FRICTION_FACETS", "Contact", "PointContact", "SoleContact", "contact_frame", "foot_contacts", "lowest_point_of", "sole_of"]

#: Facets of the friction pyramid.
FRICTION_FACETS = 4

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def contact_frame(normal: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is ``normal`` (unit): the contact frame's axes (tangent, tangent, normal) as columns."""
    n = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = helper - (helper @ n) * n
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1), n])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (numpy's ``cross`` costs ten times more on them)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class Contact:
    r"""A contact of one frame with the floor (the base of :class:`PointContact` and :class:`SoleContact`).

    Args:
        frame: The contact link or frame of the robot's Pinocchio model.
        mu: Friction coefficient of the cone the pyramid is inscribed in, > 0.
        min_normal_force: :math:`f_{min}` [N], >= 0.
        kp: The motion constraint's stabilisation gain :math:`k_p` on the position error [1/s²], >= 0
            (an acceleration gain, as the acceleration tasks': docs/gains.md).
        kd: Its gain :math:`k_d` on the velocity [1/s], >= 0; default :math:`2\sqrt{k_p}`.
        normal: The floor's normal in the world, ``(3,)``; default up.
        name: The contact's name; default the frame's.
        offset: The contact point in the frame, ``(3,)`` [m]; default its origin.
        max_normal_force: :math:`f_{max}` [N], > 0, the normal force's upper bound at
            scale 1 (:meth:`set_force_scale`); ``None`` for none.

    Raises:
        TaskDefinitionError: A parameter out of range (the message names it).
    """

    #: Entries of the contact's force in the decision variables.
    size = 3

    #: Count of changes to any contact's parameters, switch or anchor (the compiled step lays its
    #: numbers out again when it moves).
    edits: int = 0

    def __setattr__(self, name: str, value: object) -> None:
        """Set an attribute; anything but the rows' cache bumps :attr:`edits`."""
        object.__setattr__(self, name, value)
        if name != "_rows":
            Contact.edits += 1

    def __init__(
        self,
        frame: str,
        mu: float = 0.6,
        min_normal_force: float = 1.0,
        kp: float = 0.0,
        kd: float | None = None,
        normal: Any = (0.0, 0.0, 1.0),
        name: str | None = None,
        offset: Any = (0.0, 0.0, 0.0),
        max_normal_force: float | None = None,
    ) -> None:
        if not isinstance(frame, str) or not frame:
            msg = f"frame must be a frame name, got {frame!r}"
            raise TaskDefinitionError(msg)
        self.frame = frame
        self.name = frame if name is None else str(name)
        self.mu = scalar("mu", mu, minimum=0.0, strict_minimum=True)
        self.min_normal_force = scalar("min_normal_force", min_normal_force, minimum=0.0)
        self.kp = scalar("kp", kp, minimum=0.0)
        self.kd = 2.0 * math.sqrt(self.kp) if kd is None else scalar("kd", kd, minimum=0.0)
        n = vector("normal", normal, 3)
        if not np.linalg.norm(n) > 1e-9:
            msg = f"normal must be a non-zero vector, got {n.tolist()}"
            raise TaskDefinitionError(msg)
        self.normal = n / np.linalg.norm(n)
        self.offset = vector("offset", offset, 3)
        self.max_normal_force: float | None = None
        self.set_max_normal_force(max_normal_force)
        #: The scale :math:`s` of the normal force's upper bound, in [0, 1] (:meth:`set_force_scale`).
        self.force_scale = 1.0
        self.active = True
        #: The pose the motion constraint holds: ``(position, rotation)`` in the world, set at the
        #: first step after :meth:`activate`; ``None`` before.
        self.anchor: tuple[np.ndarray, np.ndarray] | None = None
        self.frame_id = -1
        self._rows: tuple[Any, np.ndarray, np.ndarray] | None = None

    def bind(self, model: pin.Model) -> None:
        """Look the frame up in ``model``.

        Raises:
            FrameNotFound: The model has no such frame.
        """
        if not model.existFrame(self.frame):
            raise FrameNotFound(self.frame, [f.name for f in model.frames])
        self.frame_id = model.getFrameId(self.frame)

    def activate(self) -> None:
        """Switch the contact on; it anchors where its frame is at the next step."""
        self.active = True
        self.anchor = None

    def deactivate(self) -> None:
        """Switch the contact off (a lifted foot): its force leaves the QP."""
        self.active = False
        self.anchor = None

    def set_max_normal_force(self, value: float | None) -> None:
        """Set :math:`f_{max}` [N] (> 0), the normal force's bound at scale 1; ``None`` for no bound.

        Raises:
            TaskDefinitionError: Not a positive number or ``None``.
        """
        self.max_normal_force = (
            None if value is None else scalar("max_normal_force", value, minimum=0.0, strict_minimum=True)
        )

    def set_force_scale(self, scale: float) -> None:
        """Scale the normal force's upper bound: :math:`f_n \\le s f_{max}`, ``scale`` in [0, 1].

        Below 1 the minimum normal force is relaxed to 0 (a ramp's bound may go under it).

        Raises:
            TaskDefinitionError: ``scale`` outside [0, 1].
        """
        self.force_scale = scalar("scale", scale, minimum=0.0, maximum=1.0)

    @property
    def normal_force_bound(self) -> float | None:
        """The normal force's upper bound now, :math:`s f_{max}` [N]; ``None`` when there is none."""
        return None if self.max_normal_force is None else self.force_scale * self.max_normal_force

    def upper(self, big: float) -> np.ndarray:
        """The upper bounds of :meth:`inequalities`' rows: ``big`` but the normal-force row's :attr:`normal_force_bound`."""
        _, lower = self.inequalities()
        out = np.full(lower.shape[0], big)
        bound = self.normal_force_bound
        if bound is not None:
            out[0] = bound
        return out

    @property
    def friction(self) -> float:
        r"""The pyramid's coefficient along each tangent, :math:`\mu / \sqrt 2`."""
        return self.mu / math.sqrt(2.0)

    def rotation(self) -> np.ndarray:
        """The contact frame (columns: two tangents and the normal) in the world."""
        return contact_frame(self.normal)

    def point(self, model: pin.Model, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """The contact point's position and the frame's rotation in the world (kinematics computed)."""
        placement = data.oMf[self.frame_id]
        R = placement.rotation
        return placement.translation + R @ self.offset, R.copy()

    def point_kinematics(self, model: pin.Model, data: pin.Data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""The contact point's Jacobian ``(6, nv)`` (world axes, linear first), drift :math:`\dot J\nu` ``(6,)``, position.

        The point is fixed in the frame: :math:`v_p = v_o + \omega \times r`,
        :math:`a_p = a_o + \dot\omega \times r + \omega \times (\omega \times r)`.
        """
        Jf = pin.getFrameJacobian(model, data, self.frame_id, _WORLD)
        acc = pin.getFrameClassicalAcceleration(model, data, self.frame_id, _WORLD)
        w = pin.getFrameVelocity(model, data, self.frame_id, _WORLD).angular
        position, _ = self.point(model, data)
        r = position - data.oMf[self.frame_id].translation
        J = Jf.copy()
        J[:3] -= _skew(r) @ Jf[3:]
        alpha = acc.angular
        drift = np.concatenate([acc.linear + _cross(alpha, r) + _cross(w, _cross(w, r)), alpha])
        return J, drift, position

    def kinematics(self, model: pin.Model, data: pin.Data, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""The contact's Jacobian :math:`J_c` (``(size, nv)``) and the right side of its motion constraint.

        ``data`` holds the kinematics at ``(q, v)`` with zero acceleration and the joint Jacobians.
        The force enters the dynamics as :math:`J_c^\top f`.
        """
        J6, drift, position = self.point_kinematics(model, data)
        J, drift = J6[:3], drift[:3]
        if self.anchor is None:
            self.anchor = (position, data.oMf[self.frame_id].rotation.copy())
        error = position - self.anchor[0]
        rhs = -drift - self.kp * error - self.kd * (J @ v)
        return J, rhs

    def local_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The inequality rows on the force in the contact frame, ``C f_local >= lower``."""
        mu = self.friction
        C = np.array([
            [0.0, 0.0, 1.0],
            [-1.0, 0.0, mu],
            [1.0, 0.0, mu],
            [0.0, -1.0, mu],
            [0.0, 1.0, mu],
        ])
        lower = np.zeros(5)
        lower[0] = self.min_normal_force if self.force_scale >= 1.0 else 0.0
        return C, lower

    def inequalities(self) -> tuple[np.ndarray, np.ndarray]:
        """The rows on the world-axes force: ``C f >= lower`` (the local rows through the contact frame).

        Kept while the contact frame and the parameters stay (they change with a new anchor).
        """
        key = (self.anchor[1].tobytes() if self.anchor is not None and self.size == 6 else None, self.mu,
               self.min_normal_force, self.force_scale >= 1.0, self.normal.tobytes())
        if self._rows is not None and self._rows[0] == key:
            return self._rows[1], self._rows[2]
        C, lower = self.local_rows()
        R = self.rotation()
        if self.size == 3:
            rows = C @ R.T
        else:
            T = np.zeros((6, 6))
            T[:3, :3] = T[3:, 3:] = R.T
            rows = C @ T
        self._rows = (key, rows, lower)
        return rows, lower

    #: What a contact's compiled form stands for: a subclass overriding one of these but not ``compiled_spec``
    #: runs the general path (:func:`wbc.spec.compiled_as_defined`).
    formulas = ("kinematics", "point_kinematics", "point", "local_rows", "inequalities", "rotation", "upper",
                "normal_force_bound")

    def compiled_spec(self) -> ContactSpec:
        """The contact as the compiled contact step sees it (:mod:`wbc.spec`, ``CONTACT_*``)."""
        rows = self.local_rows()[0].shape[0]
        return ContactSpec(self.frame_id, self.size, rows, contact_params(self.size, rows))

    def compiled_inputs(self, out: np.ndarray, big: float) -> None:
        """Write gains, offset, anchor, the normal force's bound (``big`` for none) and the rows into ``out``.

        The anchor must be set (the compiled step anchors a contact switched on where its point is).
        """
        out[CONTACT_KP] = self.kp
        out[CONTACT_KD] = self.kd
        out[CONTACT_OFFSET : CONTACT_OFFSET + 3] = self.offset
        out[CONTACT_ANCHOR : CONTACT_ANCHOR + 3] = self.anchor[0]  # type: ignore[index]
        out[CONTACT_ANCHOR_ROTATION : CONTACT_ANCHOR_ROTATION + 9] = np.asarray(self.anchor[1]).ravel()  # type: ignore[index]
        bound = self.normal_force_bound
        out[CONTACT_UPPER] = big if bound is None else bound
        C, lower = self.inequalities()
        n_rows = C.shape[0]
        out[CONTACT_FIXED : CONTACT_FIXED + n_rows * self.size] = C.ravel()
        out[CONTACT_FIXED + n_rows * self.size : CONTACT_FIXED + n_rows * self.size + n_rows] = lower

    def normal_force(self, force: np.ndarray) -> float:
        """The normal component of a world-axes force (or wrench) [N]."""
        return float(self.normal @ force[:3])

    def friction_ratio(self, force: np.ndarray) -> float:
        r"""Tangential over :math:`\mu` times normal force (1 is the cone's edge; inf for a zero normal force)."""
        f = force[:3]
        fn = self.normal @ f
        ft = float(np.linalg.norm(f - fn * self.normal))
        return ft / (self.mu * fn) if fn > 0.0 else math.inf

    def __repr__(self) -> str:
        state = "on" if self.active else "off"
        return f"{type(self).__name__}({self.frame!r}, mu={self.mu:g}, {state})"


class PointContact(Contact):
    """A point foot (the Go2's): a 3-D force at the frame's origin, its translation held.

    See :class:`Contact` for the arguments.
    """


class SoleContact(Contact):
    """A rigid rectangular sole (a G1 foot): one 6-D wrench about the sole's centre, its pose held.

    Args:
        frame: The foot link.
        half_length: :math:`X`, the sole's half-length along the frame's x axis [m], > 0.
        half_width: :math:`Y`, its half-width along the y axis [m], > 0.
        offset: The sole's centre in the frame, ``(3,)`` [m]; default its origin.
        mu, min_normal_force, kp, kd, normal, name: As :class:`Contact` (the
            stabilisation acts on the orientation too, in 1/s² and 1/s).

    The sole's frame is the anchor's orientation (the foot as it lay when the
    contact was switched on), its normal the floor's.

    Raises:
        TaskDefinitionError: A parameter out of range (the message names it).
    """

    size = 6

    def __init__(
        self,
        frame: str,
        half_length: float,
        half_width: float,
        offset: Any = (0.0, 0.0, 0.0),
        mu: float = 0.6,
        min_normal_force: float = 1.0,
        kp: float = 0.0,
        kd: float | None = None,
        normal: Any = (0.0, 0.0, 1.0),
        name: str | None = None,
    ) -> None:
        super().__init__(frame, mu, min_normal_force, kp, kd, normal, name, offset)
        self.half_length = scalar("half_length", half_length, minimum=0.0, strict_minimum=True)
        self.half_width = scalar("half_width", half_width, minimum=0.0, strict_minimum=True)

    def rotation(self) -> np.ndarray:
        """The sole's frame: the anchor's yaw about the floor normal (x along the foot), z the normal."""
        base = contact_frame(self.normal)
        if self.anchor is None:
            return base
        forward = self.anchor[1][:, 0]
        forward = forward - (forward @ self.normal) * self.normal
        if not np.linalg.norm(forward) > 1e-9:
            return base
        forward /= np.linalg.norm(forward)
        return np.column_stack([forward, np.cross(self.normal, forward), self.normal])

    def kinematics(self, model: pin.Model, data: pin.Data, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""The 6-D Jacobian at the sole's centre (world axes, linear first) and the motion constraint's right side.

        The wrench :math:`(f, \tau)` about the sole's centre enters the dynamics as :math:`J_c^\top w`.
        """
        J, drift, position = self.point_kinematics(model, data)
        rotation = data.oMf[self.frame_id].rotation.copy()
        if self.anchor is None:
            self.anchor = (position, rotation)
        error = np.concatenate([position - self.anchor[0], pin.log3(rotation @ self.anchor[1].T)])
        rhs = -drift - self.kp * error - self.kd * (J @ v)
        return J, rhs

    def local_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The 17 rows of the contact wrench cone on ``(f, tau)`` in the sole's frame, ``C w >= lower``."""
        mu, X, Y = self.friction, self.half_length, self.half_width
        rows = [
            [0, 0, 1, 0, 0, 0],
            [-1, 0, mu, 0, 0, 0], [1, 0, mu, 0, 0, 0], [0, -1, mu, 0, 0, 0], [0, 1, mu, 0, 0, 0],
            [0, 0, Y, -1, 0, 0], [0, 0, Y, 1, 0, 0], [0, 0, X, 0, -1, 0], [0, 0, X, 0, 1, 0],
        ]
        for s1 in (1.0, -1.0):
            for s2 in (1.0, -1.0):
                # tau_z + mu (X + Y) f_z - s1 (Y f_x - mu tau_x) - s2 (X f_y - mu tau_y) >= 0
                rows.append([-s1 * Y, -s2 * X, mu * (X + Y), s1 * mu, s2 * mu, 1.0])
                # mu (X + Y) f_z - tau_z - s1 (Y f_x + mu tau_x) - s2 (X f_y + mu tau_y) >= 0
                rows.append([-s1 * Y, -s2 * X, mu * (X + Y), -s1 * mu, -s2 * mu, -1.0])
        lower = np.zeros(len(rows))
        lower[0] = self.min_normal_force if self.force_scale >= 1.0 else 0.0
        return np.array(rows, dtype=float), lower

    def compiled_spec(self) -> ContactSpec:
        """The sole as the compiled contact step sees it: its wrench, its pose held, the wrench cone's rows."""
        return super().compiled_spec()

    def centre_of_pressure(self, wrench: np.ndarray) -> np.ndarray:
        """The centre of pressure of a world-axes wrench about the sole's centre, in the sole's frame ``(x, y)`` [m]."""
        R = self.rotation()
        f, tau = R.T @ wrench[:3], R.T @ wrench[3:]
        if not f[2] > 0.0:
            return np.full(2, np.nan)
        return np.array([-tau[1] / f[2], tau[0] / f[2]])


def sole_of(robot: Robot, frame: str) -> tuple[np.ndarray, float, float]:
    """A foot's sole from its collision geoms in MuJoCo's model: ``(offset, half_length, half_width)``.

    A foot whose collision is one box aligned with its link (Talos's) stands
    on the box's bottom face. Otherwise the sole is the rectangle under the
    geoms' lowest points (sphere bottoms), in the foot link's frame: its centre, its half-extent along x,
    and the smaller of its half-extents along y on either side (the sole a
    foot of four spheres surely stands on).

    Raises:
        TaskDefinitionError: The link has fewer than three collision spheres.
    """
    m = robot.mj_model
    body = m.body(frame).id
    box = _sole_box(m, body)
    if box is not None:
        return box
    points = [
        m.geom_pos[g] - np.array([0.0, 0.0, m.geom_size[g][0]])
        for g in range(m.ngeom)
        if m.geom_bodyid[g] == body and m.geom_type[g] == 2 and m.geom_conaffinity[g]  # mjGEOM_SPHERE
    ]
    if len(points) < 3:
        msg = f"frame {frame!r} has {len(points)} collision spheres: a sole needs at least three"
        raise TaskDefinitionError(msg)
    p = np.array(points)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    half_width = float(min(np.min(np.abs(p[p[:, 1] > centre[1], 1] - centre[1])),
                           np.min(np.abs(p[p[:, 1] < centre[1], 1] - centre[1]))))
    return centre, float((hi[0] - lo[0]) / 2.0), half_width


def _sole_box(m: mujoco.MjModel, body: int) -> tuple[np.ndarray, float, float] | None:
    """The bottom face of a foot's one collision box aligned with its link: ``(centre, half_length, half_width)``."""
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_conaffinity[g]]
    if len(geoms) != 1 or m.geom_type[geoms[0]] != mujoco.mjtGeom.mjGEOM_BOX:
        return None
    g = geoms[0]
    if not np.allclose(np.abs(m.geom_quat[g]), [1.0, 0.0, 0.0, 0.0]):
        return None
    size = m.geom_size[g]
    return m.geom_pos[g] - np.array([0.0, 0.0, size[2]]), float(size[0]), float(size[1])


def lowest_point_of(robot: Robot, frame: str) -> np.ndarray:
    """Where a point foot touches the floor, in its link's frame [m]: its collision geoms' lowest point in the stance.

    (The Go2's foot is a mesh whose lowest point is 2.3 cm below the link's
    origin: a force there, not at the origin, is what the floor exerts.)
    """
    m = robot.mj_model
    d = mujoco.MjData(m)
    q = robot.standing
    d.qpos[:] = np.concatenate([q[:3], [q[6], q[3], q[4], q[5]], q[7:]])
    mujoco.mj_kinematics(m, d)
    body = m.body(frame).id
    best, lowest = np.inf, None
    for g in range(m.ngeom):
        if m.geom_bodyid[g] != body or not m.geom_conaffinity[g]:
            continue
        R = d.geom_xmat[g].reshape(3, 3)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            start, count = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
            points = m.mesh_vert[start : start + count] @ R.T + d.geom_xpos[g]
        else:
            points = (d.geom_xpos[g] - np.array([0.0, 0.0, m.geom_rbound[g]]))[None, :]
        k = int(np.argmin(points[:, 2]))
        if points[k, 2] < best:
            best, lowest = float(points[k, 2]), points[k]
    if lowest is None:
        return np.zeros(3)
    Rb = d.xmat[body].reshape(3, 3)
    return Rb.T @ (lowest - d.xpos[body])


def foot_contacts(robot: Robot, at_the_floor: bool = True, **kwargs: Any) -> list[Contact]:
    """One contact per foot of ``robot``: a :class:`SoleContact` for a foot of several spheres or one box, else a point.

    Args:
        robot: The robot.
        at_the_floor: Whether a point foot's contact is where it touches the floor
            (:func:`lowest_point_of`) rather than its link's origin.
        kwargs: For every contact (``mu``, ``min_normal_force``, ``kp``, ``kd``).
    """
    m = robot.mj_model
    contacts: list[Contact] = []
    for foot in robot.feet:
        body = m.body(foot).id
        spheres = sum(1 for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_conaffinity[g])
        if spheres >= 3 or _sole_box(m, body) is not None:
            offset, half_length, half_width = sole_of(robot, foot)
            contacts.append(SoleContact(foot, half_length, half_width, offset, **kwargs))
        else:
            offset = lowest_point_of(robot, foot) if at_the_floor else np.zeros(3)
            contacts.append(PointContact(foot, offset=offset, **kwargs))
    return contacts
