r"""The wiping scene: the Panda with a rigid wiping tool above a table.

The scene is :func:`wbc.robots.panda_spec` completed with

* **a wiping tool** (body ``wipe_tool``), rigidly mounted on the hand along the
  flange axis and protruding between the open fingers: an aluminium rod
  (radius 8 mm, 100 mm long, 55 g) ending in a rounded pad, a 20 mm-radius
  ball (50 g). Its frame ``tool_tip`` (a MuJoCo site and a Pinocchio frame)
  is the lowest point of the pad when the tool points down, 0.178 m from the
  flange along its z axis, oriented as the flange. The tool's mass and
  inertia are in both models: in MuJoCo as the body's explicit inertial, in
  Pinocchio appended to joint 7 (:meth:`pinocchio.Model.appendBodyToJoint`),
  so the two models still agree to machine precision
  (``tests/test_wipe_scene.py``);
* **a table** (geom ``table_top``, a 0.5 × 0.7 × 0.04 m slab on four legs)
  whose top, at ``table_height`` (default 0.30 m), lies under the lab's
  circle: centre (0.4, 0, ``table_height``), radius 0.10 m.

Contact parameters (:class:`ContactParameters`) are set on one explicit
contact pair, pad with table top; the pad touches nothing else, the rest of
the robot still collides with the table (a slip of the hand into it would
show up as contacts that are not the pad's). The choices, and what they give
(measured in the wipe scenario at 10 N, sliding at 0.157 m/s):

* ``condim = 3``: a normal force and 2-D sliding friction. A 20 mm ball on a
  flat top has a contact patch of a few mm², so torsional and rolling
  friction are negligible; the tool's spin about the normal is the
  orientation task's to hold.
* ``friction = 0.3``: sliding friction of a felt or microfibre pad on a
  lacquered tabletop (such pairs lie around 0.2 to 0.4), with the elliptic
  cone (``option.cone = elliptic``): the friction force is bounded by
  :math:`\mu f_n` in every sliding direction, as Coulomb's law, where
  MuJoCo's default pyramid makes the bound depend on the direction.
  Measured while sliding: :math:`|f_t| / f_n = 0.300`.
* ``solref = (0.01, 1.0)``: the normal constraint's time constant is 10 ms,
  ten control periods (MuJoCo needs at least two for stability), critically
  damped: the pad does not bounce at touch-down.
* ``solimp = (0.1, 0.1, 0.001, 0.5, 2)``: a constant, low constraint
  impedance, i.e. a compliant pad: measured 61 kN/m (0.16 mm at 10 N, 0.33 mm
  at 20 N; the
  stiffness MuJoCo renders scales with the effective mass at the contact).
* ``solreffriction = (0.5, 1.0)`` and ``impratio = 10``: the friction rows'
  own time constant, and friction 10 times harder than the normal. In
  MuJoCo's convex contact model a *sliding* contact gets a separating bias
  that grows with the friction rows' velocity stabilisation :math:`b_f`
  times :math:`\mu\,v_{slip}` (by default :math:`b_f` is the normal's, 10 ms):
  with it, the pad pressed at 10 N and sliding at 0.157 m/s chatters off the
  table (measured with the hybrid controller: out of contact 6.5 s of the
  8 s of laps, peaks of 100 N; impedance pressing chatters alike); with
  :math:`b_f = 0` friction no longer opposes the slip (measured: 90° off, and
  only 0.02 :math:`f_n`). The 0.5 s time constant keeps the bias small (the
  pad carries about 1 N at zero penetration when sliding at full speed, at 10
  and at 20 N), and the harder friction rows let friction reach
  :math:`\mu f_n` at slips far below the wiping speed (with ``impratio = 1``,
  pressing 15 N and sliding at 0.1 m/s, it stayed at 0.16 :math:`f_n`): measured while wiping at 10 N and
  20 N, :math:`|f_t| / f_n = 0.300` and friction opposes the slip within 2.2°
  on average (the rest points at the circle's centre, along the centripetal
  acceleration).

The flange force/torque sensor (``flange_force``, ``flange_torque`` at
``attachment_site``) carries the contact wrench: it measures the wrench
between the flange and everything distal to it (hand, fingers, tool), so its
reading is the contact wrench plus that payload's weight and inertial wrench.
:meth:`WipeScene.contact_wrench` removes them with the payload's inertia from
the URDF and the tool description, and returns the wrench the tool exerts on
the table, in the world frame, about the tool tip: what
:meth:`wbc.tasks.HybridForceTask.set_measured_wrench` takes.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError, WbcError
from wbc.robot import Robot
from wbc.robots.panda import (
    DEFAULT_ARMATURE,
    DEFAULT_TIMESTEP,
    EE_FRAME,
    panda,
    panda_spec,
    panda_urdf,
)

#: Name of the tool body (MuJoCo) and of its frame (Pinocchio).
TOOL_BODY = "wipe_tool"

#: Name of the tool-tip frame: a MuJoCo site and a Pinocchio frame.
TOOL_TIP = "tool_tip"

#: Geom names of the pad and of the table top.
PAD_GEOM = "wipe_pad"
TABLE_GEOM = "table_top"

#: Height of the table top in the world [m].
DEFAULT_TABLE_HEIGHT = 0.30

#: Body the tool is mounted on.
_HAND = "panda_hand"
_GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class WipeTool:
    """A straight rod with a ball pad, mounted on the hand along the flange axis.

    Lengths are along the hand's z axis (the flange's), from the hand frame,
    which sits at the flange.

    Attributes:
        mount: Where the rod starts (the finger base plane) [m].
        rod_length: Rod length, mount to pad centre [m].
        rod_radius: Rod radius [m].
        pad_radius: Radius of the ball pad [m].
        rod_mass: Rod mass (aluminium, solid) [kg].
        pad_mass: Pad mass [kg].
    """

    mount: float = 0.058
    rod_length: float = 0.10
    rod_radius: float = 0.008
    pad_radius: float = 0.020
    rod_mass: float = 0.055
    pad_mass: float = 0.050

    def __post_init__(self) -> None:
        for name in ("mount", "rod_length", "rod_radius", "pad_radius", "rod_mass", "pad_mass"):
            value = scalar(
                name, getattr(self, name), minimum=0.0, strict_minimum=name != "mount", maximum=1.0
            )
            object.__setattr__(self, name, value)

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return self.rod_mass + self.pad_mass

    @property
    def tip(self) -> float:
        """Distance from the flange to the tool tip (pad bottom) along the flange z [m]."""
        return self.mount + self.rod_length + self.pad_radius

    def inertia(self) -> pin.Inertia:
        """Spatial inertia in the tool body frame (at the mount, axes of the hand).

        A solid cylinder (the rod) and a solid ball (the pad), both on the z
        axis, so the rotational inertia is diagonal [kg, m, kg·m²].
        """
        rod = pin.Inertia.FromCylinder(self.rod_mass, self.rod_radius, self.rod_length)
        pad = pin.Inertia.FromSphere(self.pad_mass, self.pad_radius)
        rod = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5 * self.rod_length])).act(rod)
        pad = pin.SE3(np.eye(3), np.array([0.0, 0.0, self.rod_length])).act(pad)
        return rod + pad


@dataclass(frozen=True)
class ContactParameters:
    """MuJoCo contact parameters of the pad-table pair (see the module docstring for the choices).

    Attributes:
        friction: Sliding friction coefficient :math:`\\mu` [1].
        solref: ``(time constant [s], damping ratio [1])`` of the normal constraint.
        solimp: MuJoCo impedance ``(d0, d_width, width [m], midpoint, power)``.
        condim: Contact dimensionality (3: normal and sliding friction).
        elliptic: Elliptic friction cone (exact Coulomb) rather than the pyramid.
        solreffriction: ``(time constant [s], damping ratio [1])`` of the
            friction rows; ``(0, 0)`` uses ``solref``.
        impratio: Ratio of the friction rows' impedance to the normal's
            (``option.impratio``, elliptic cones), in [1, 1000].
    """

    friction: float = 0.3
    solref: tuple[float, float] = (0.01, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.1, 0.1, 0.001, 0.5, 2.0)
    condim: int = 3
    elliptic: bool = True
    solreffriction: tuple[float, float] = (0.5, 1.0)
    impratio: float = 10.0

    def __post_init__(self) -> None:
        scalar("friction", self.friction, minimum=0.0, maximum=2.0)
        solref = vector("solref", self.solref, 2)
        if solref[0] <= 0.0 or solref[1] <= 0.0:
            msg = f"solref must be (time constant > 0, damping ratio > 0), got {tuple(self.solref)}"
            raise TaskDefinitionError(msg)
        solimp = vector("solimp", self.solimp, 5)
        if not (0.0 < solimp[0] <= solimp[1] < 1.0) or solimp[2] <= 0.0:
            msg = f"solimp must have 0 < d0 <= d_width < 1 and width > 0, got {tuple(self.solimp)}"
            raise TaskDefinitionError(msg)
        vector("solreffriction", self.solreffriction, 2)
        scalar("impratio", self.impratio, minimum=1.0, maximum=1000.0)
        if self.condim not in (1, 3, 4, 6):
            msg = f"condim must be 1, 3, 4 or 6, got {self.condim!r}"
            raise TaskDefinitionError(msg)


def _origin(element: ET.Element | None) -> pin.SE3:
    if element is None:
        return pin.SE3.Identity()
    xyz = np.array([float(v) for v in element.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in element.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def urdf_subtree_inertia(urdf: str, root: str) -> pin.Inertia:
    """Total spatial inertia of a link and of every link fixed below it, in the link's frame.

    Args:
        urdf: URDF text.
        root: Name of the link.

    Returns:
        The inertia [kg, m, kg·m²].

    Raises:
        WbcError: The link is unknown, or a joint below it is not fixed.
    """
    tree = ET.fromstring(urdf)
    links = {link.get("name"): link for link in tree.findall("link")}
    if root not in links:
        msg = f"link {root!r} not in the URDF"
        raise WbcError(msg)
    children: dict[str, list[ET.Element]] = {}
    for joint in tree.findall("joint"):
        parent = joint.find("parent")
        if parent is not None:
            children.setdefault(str(parent.get("link")), []).append(joint)
    total = pin.Inertia.Zero()
    stack = [(root, pin.SE3.Identity())]
    while stack:
        name, placement = stack.pop()
        inertial = links[name].find("inertial")
        if inertial is not None:
            mass = float(inertial.find("mass").get("value"))  # type: ignore[union-attr]
            i = inertial.find("inertia").attrib  # type: ignore[union-attr]
            I = np.array([
                [float(i["ixx"]), float(i["ixy"]), float(i["ixz"])],
                [float(i["ixy"]), float(i["iyy"]), float(i["iyz"])],
                [float(i["ixz"]), float(i["iyz"]), float(i["izz"])],
            ])
            frame = _origin(inertial.find("origin"))
            body = pin.Inertia(mass, np.zeros(3), I)
            total += (placement * frame).act(body)
        for joint in children.get(name, []):
            if joint.get("type") != "fixed":
                msg = f"joint {joint.get('name')!r} below {root!r} is {joint.get('type')}, not fixed"
                raise WbcError(msg)
            child = str(joint.find("child").get("link"))  # type: ignore[union-attr]
            stack.append((child, placement * _origin(joint.find("origin"))))
    return total


def wipe_spec(
    table_height: float = DEFAULT_TABLE_HEIGHT,
    tool: WipeTool | None = None,
    contact: ContactParameters | None = None,
    timestep: float = DEFAULT_TIMESTEP,
    armature: float = DEFAULT_ARMATURE,
) -> mujoco.MjSpec:
    """Build the MuJoCo wiping scene: :func:`panda_spec`, the tool, the table.

    Args:
        table_height: Height of the table top [m], in [0.05, 0.6].
        tool: The tool; default :class:`WipeTool`.
        contact: Pad-table contact parameters; default :class:`ContactParameters`.
        timestep: Simulation step [s].
        armature: Rotor inertia at every joint [kg·m²].

    Raises:
        TaskDefinitionError: ``table_height`` out of range.
    """
    table_height = scalar("table_height", table_height, minimum=0.05, maximum=0.6)
    tool = tool or WipeTool()
    contact = contact or ContactParameters()
    spec = panda_spec(timestep, armature)
    spec.modelname = "panda_wipe"
    if contact.elliptic:
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = contact.impratio

    hand = spec.body(_HAND)
    inertia = tool.inertia()
    body = hand.add_body(name=TOOL_BODY, pos=[0.0, 0.0, tool.mount])
    body.explicitinertial = True
    body.mass = tool.mass
    body.ipos = inertia.lever.copy()
    body.inertia = np.diag(inertia.inertia).copy()
    metal = [0.62, 0.64, 0.68, 1.0]
    body.add_geom(
        name="wipe_rod", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[tool.rod_radius, 0.5 * tool.rod_length, 0.0],
        pos=[0.0, 0.0, 0.5 * tool.rod_length],
        contype=1, conaffinity=0, mass=0.0, rgba=metal,
    )
    body.add_geom(
        name=PAD_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[tool.pad_radius, 0.0, 0.0],
        pos=[0.0, 0.0, tool.rod_length], contype=0, conaffinity=0, mass=0.0,
        rgba=[0.15, 0.45, 0.85, 1.0],
    )
    body.add_site(
        name=TOOL_TIP, pos=[0.0, 0.0, tool.rod_length + tool.pad_radius],
        size=[0.004, 0.004, 0.004], rgba=[1.0, 0.3, 0.1, 1.0],
    )

    world = spec.worldbody
    half = np.array([0.25, 0.35, 0.02])
    centre = np.array([0.45, 0.0, table_height - half[2]])
    wood = [0.66, 0.52, 0.38, 1.0]
    world.add_geom(
        name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=half.tolist(), pos=centre.tolist(),
        contype=1, conaffinity=1, rgba=wood,
    )
    leg_half = 0.5 * (table_height - 2.0 * half[2])
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        world.add_geom(
            name=f"table_leg{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, leg_half],
            pos=[centre[0] + sx * (half[0] - 0.03), sy * (half[1] - 0.03), leg_half],
            contype=0, conaffinity=0, rgba=wood,
        )
    spec.add_pair(
        name="pad_table", geomname1=TABLE_GEOM, geomname2=PAD_GEOM, condim=contact.condim,
        friction=[contact.friction, contact.friction, 0.005, 0.0001, 0.0001],
        solref=list(contact.solref), solimp=list(contact.solimp),
        solreffriction=list(contact.solreffriction),
    )
    return spec


@dataclass(frozen=True, eq=False)
class WipeScene:
    """The wiping scene: its robot (both models) and what the scenario needs to know about it.

    Attributes:
        robot: The Panda with the tool; ``robot.ee_frame`` is ``tool_tip``.
        table_height: Height of the table top [m].
        tool: The tool.
        contact: Pad-table contact parameters.
        payload: Spatial inertia of everything distal to the flange sensor
            (hand, fingers, tool), in the sensor frame (``attachment_site``)
            [kg, m, kg·m²].
        tip_in_sensor: Placement of the tool tip in the sensor frame.
    """

    robot: Robot
    table_height: float
    tool: WipeTool
    contact: ContactParameters
    payload: pin.Inertia
    tip_in_sensor: pin.SE3
    _data: pin.Data = field(default=None, repr=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_data", self.robot.create_data())

    @property
    def circle_center(self) -> np.ndarray:
        """Centre of the lab's circle on the table top, shape ``(3,)`` [m]."""
        return np.array([0.4, 0.0, self.table_height])

    @property
    def sensor_frame(self) -> int:
        """Pinocchio frame id of the force/torque sensor (the flange)."""
        return self.robot.frame(EE_FRAME)

    @property
    def tip_frame(self) -> int:
        """Pinocchio frame id of the tool tip."""
        return self.robot.frame(TOOL_TIP)

    def contact_wrench(
        self, sensor: Any, q: Any, v: Any, a: Any = None, payload: bool = True, validate: bool = True
    ) -> np.ndarray:
        r"""Turn a flange sensor reading into the wrench the tool exerts on its environment.

        The sensor reads, in its frame :math:`s`, the wrench :math:`w_s` the
        flange exerts on the payload (hand, fingers, tool). Newton-Euler on
        the payload, with :math:`I` its spatial inertia and :math:`\nu`,
        :math:`\alpha` the sensor frame's spatial velocity and acceleration
        (``LOCAL``):

        .. math::

            w_s + w_c + I\,a_g = I\alpha + \nu \times^* I\nu

        where :math:`w_c` is the wrench of the environment on the tool and
        :math:`a_g` gravity in the sensor frame. The tool exerts :math:`-w_c`
        on the environment; it is returned in the world frame, about the tool
        tip.

        Args:
            sensor: ``(force, torque)`` reading, shape ``(6,)``, sensor frame
                [N, N·m] (:meth:`wbc.apps.sim.MujocoSim.flange_wrench`).
            q: Joint positions at the reading, shape ``(n_q,)`` [rad].
            v: Joint velocities at the reading, shape ``(n_v,)`` [rad/s].
            a: Joint accelerations at the reading, shape ``(n_v,)``
                [rad/s²], e.g. finite differences of the velocities; ``None``
                for zero (then the payload's inertial wrench
                :math:`I\alpha` is not removed, the velocity terms are).
            payload: Remove the payload's weight and inertia; ``False``
                returns the raw reading, transformed.
            validate: Check the inputs' shapes and finiteness (a caller that
                already holds float arrays of the right shapes passes ``False``).

        Returns:
            ``(force, torque)`` the tool exerts on its environment, world
            frame, torque about the tool tip, shape ``(6,)`` [N, N·m].

        Raises:
            TaskDefinitionError: A malformed or non-finite input.
        """
        robot = self.robot
        if validate:
            sensor = vector("sensor", sensor, 6)
            q, v = robot.check_state(q, v)
            a = None if a is None else vector("a", a, robot.nv)
        if a is None:
            a = np.zeros(robot.nv)
        model, data = robot.pin_model, self._data
        pin.forwardKinematics(model, data, q, v, a)
        fid = self.sensor_frame
        placement = pin.updateFramePlacement(model, data, fid)
        w_s = pin.Force(sensor[:3], sensor[3:])
        if payload:
            nu = pin.getFrameVelocity(model, data, fid, pin.LOCAL)
            alpha = pin.getFrameAcceleration(model, data, fid, pin.LOCAL)
            I = self.payload
            g_local = pin.Motion(placement.rotation.T @ _GRAVITY, np.zeros(3))
            needed = I * alpha + nu.cross(I * nu) - I * g_local
            w_c = needed - w_s
        else:
            w_c = -w_s
        on_env = -w_c
        # Express about the tool tip, then rotate to the world.
        tip = self.tip_in_sensor
        at_tip = tip.actInv(on_env)
        R = placement.rotation @ tip.rotation
        return np.concatenate([R @ at_tip.linear, R @ at_tip.angular])

    def __repr__(self) -> str:
        return f"WipeScene(table_height={self.table_height:g}, tool={self.tool}, contact={self.contact})"


def wipe_scene(
    table_height: float = DEFAULT_TABLE_HEIGHT,
    tool: WipeTool | None = None,
    contact: ContactParameters | None = None,
    timestep: float = DEFAULT_TIMESTEP,
    armature: float = DEFAULT_ARMATURE,
) -> WipeScene:
    """Return the wiping scene with its robot (Pinocchio and MuJoCo models, tool in both).

    Args:
        table_height: Height of the table top [m], in [0.05, 0.6].
        tool: The tool; default :class:`WipeTool`.
        contact: Pad-table contact parameters; default :class:`ContactParameters`.
        timestep: Simulation and control period [s].
        armature: Rotor inertia at every joint [kg·m²].

    Raises:
        TaskDefinitionError: A parameter out of range.
    """
    tool = tool or WipeTool()
    contact = contact or ContactParameters()
    spec = wipe_spec(table_height, tool, contact, timestep, armature)
    base = panda(timestep, armature, spec=spec)

    model = base.pin_model.copy()
    hand = model.frames[model.getFrameId(_HAND)]
    joint = hand.parentJoint
    mount = hand.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, tool.mount]))
    model.appendBodyToJoint(joint, tool.inertia(), mount)
    body_frame = model.addBodyFrame(TOOL_BODY, joint, mount, model.getFrameId(_HAND))
    tip_offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, tool.rod_length + tool.pad_radius]))
    model.addFrame(pin.Frame(TOOL_TIP, joint, body_frame, mount * tip_offset, pin.FrameType.OP_FRAME))

    robot = Robot(
        name="panda_wipe",
        pin_model=model,
        mj_model=base.mj_model,
        joint_names=base.joint_names,
        limits=base.limits,
        home=base.home.copy(),
        ee_frame=TOOL_TIP,
        push_body=base.push_body,
        joint_damping=base.joint_damping.copy(),
        acceleration_limits=base.acceleration_limits.copy(),
        torque_rate_limit=None if base.torque_rate_limit is None else base.torque_rate_limit.copy(),
        dt=base.dt,
    )
    sensor = model.frames[model.getFrameId(EE_FRAME)].placement
    link8 = model.frames[model.getFrameId("panda_link8")].placement
    if not sensor.isApprox(link8):
        msg = "the flange sensor frame is expected at panda_link8"
        raise WbcError(msg)
    payload = urdf_subtree_inertia(panda_urdf(), "panda_link8")
    payload = payload + (sensor.actInv(mount)).act(tool.inertia())
    tip_in_sensor = sensor.actInv(mount * tip_offset)
    if not math.isclose(tip_in_sensor.translation[2], tool.tip, abs_tol=1e-12):
        msg = "tool tip placement inconsistent with the tool description"
        raise WbcError(msg)
    return WipeScene(robot, float(table_height), tool, contact, payload, tip_in_sensor)
