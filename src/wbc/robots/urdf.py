r"""Any fixed-base arm from its URDF: one text for Pinocchio and MuJoCo.

:func:`from_urdf` reads a URDF once, prepares one text from it, and hands that
same text to Pinocchio (the control model) and to MuJoCo's URDF importer (the
plant, completed with :class:`mujoco.MjSpec`), as :func:`wbc.robots.panda`
does for the Panda. What the preparation does, each step reported in
:attr:`UrdfReport` (``robot.urdf_report``) and logged:

* **Joints.** The actuated joints are the movable joints on the path from the
  root link to the end-effector link (``ee_frame``). Movable joints off that
  path (a gripper's fingers, a second branch) become fixed joints at
  ``fixed_joints[name]``, default the point of their range nearest zero: their
  links' mass stays in the model, welded. A continuous joint on the path
  becomes a revolute joint with the range its ``<limit>`` states or, without
  one, :data:`CONTINUOUS_RANGE` (Pinocchio would give it two configuration
  variables, :math:`\cos, \sin`, and the controllers need one per joint).
  A mimic joint on the path, a floating or planar joint, a joint without an
  effort or velocity limit, and a moving link without mass are refused with a
  :class:`~wbc.exceptions.UrdfError` that names the joint.
* **Meshes.** ``package://NAME/...`` resolves against the given package
  folders, the URDF's own ancestors, ``ROS_PACKAGE_PATH`` and
  example-robot-data's installed ``share`` folder; a relative path against the
  URDF's folder. MuJoCo reads STL and OBJ, not COLLADA (DAE): the plant's
  geoms are the collision elements (meshes in a format MuJoCo reads, and the
  primitives), the visual elements are dropped, and a collision mesh in
  another format is dropped and listed in ``dropped`` (it changes what the
  plant collides with and shows, never its dynamics, which come from the
  ``<inertial>`` elements).
* **Dynamics.** The URDF's ``<dynamics damping friction>`` are dropped from
  both models (listed in ``dropped``): the controllers model no joint
  friction, so the plant has none, as for the Panda. Every actuated joint gets
  the same armature in both models and a torque motor limited to its effort
  limit.
* **Scene.** A floor, a light, a camera framing :attr:`Robot.circle`, the
  site ``ee_frame`` at the end-effector link's origin, and a force and a torque
  sensor at that site, ``flange_force`` and ``flange_torque`` (what
  :class:`wbc.apps.sim.MujocoSim` reads).

What the URDF does not state has a default computed for the robot (each a
function of :mod:`wbc.robots.arm_defaults`, documented and tested): :func:`default_armature`,
:func:`default_joint_damping`, :func:`default_acceleration_limits`,
:func:`default_torque_rate`, :func:`default_home` and :func:`default_circle`.
"""


from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, positive_vector, scalar, vector
from wbc.exceptions import FrameNotFound, NotWithinLimits, UrdfError
from wbc.robot import Robot, joint_limits_from_pinocchio
from wbc.robots.arm_defaults import (
    arm_length,
    default_acceleration_limits,
    default_armature,
    default_circle,
    default_home,
    default_joint_damping,
    default_torque_rate,
)
from wbc.robots.meshes import (
    MUJOCO_MESH_FORMATS,
    package_roots,
    resolve_mesh,
)
from wbc.robots.scene import add_arm, add_scene, check_motors
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping

logger = logging.getLogger(__name__)

#: Range given to a continuous joint whose URDF states none: one turn each way [rad].
CONTINUOUS_RANGE = (-2.0 * math.pi, 2.0 * math.pi)

#: Default simulation and control period: 1 kHz, the Panda's control rate [s].
DEFAULT_TIMESTEP = 0.001

_MOVABLE = ("revolute", "continuous", "prismatic")
_REFUSED = ("floating", "planar")
_MUJOCO_COMPILER = (
    '<compiler discardvisual="true" fusestatic="false" strippath="false" '
    'balanceinertia="false" inertiafromgeom="false"/>'
)


@dataclass(frozen=True)
class UrdfReport:
    """What :func:`from_urdf` changed in the URDF to build the two models.

    Attributes:
        path: The URDF file.
        fixed_joints: Movable joints off the end-effector's path, now fixed,
            with the position they are held at [rad or m].
        continuous_joints: Continuous joints given a range, with that range [rad].
        dropped: One line per element left out of the plant (a mesh MuJoCo
            cannot read, a joint's damping or friction).
    """

    path: Path
    fixed_joints: dict[str, float] = field(default_factory=dict)
    continuous_joints: dict[str, tuple[float, float]] = field(default_factory=dict)
    dropped: tuple[str, ...] = ()



def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.full(n, default)


def _origin(joint: ET.Element) -> pin.SE3:
    origin = joint.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _set_origin(joint: ET.Element, placement: pin.SE3) -> None:
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
    origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(placement.rotation)))


class _Urdf:
    """The parsed URDF tree, with the joint that carries each link."""

    def __init__(self, path: Path) -> None:
        try:
            self.tree = ET.parse(path)
        except (ET.ParseError, OSError) as error:
            msg = f"cannot read the URDF {str(path)!r}: {error}"
            raise UrdfError(msg, path=path) from None
        self.path = path
        self.root = self.tree.getroot()
        if self.root.tag != "robot":
            msg = f"{path} is not a URDF: its root element is <{self.root.tag}>, not <robot>"
            raise UrdfError(msg, path=path)
        self.links = {link.get("name", ""): link for link in self.root.findall("link")}
        self.joints = {joint.get("name", ""): joint for joint in self.root.findall("joint")}
        self.parent_joint = {}
        for joint in self.joints.values():
            child = joint.find("child")
            if child is not None:
                self.parent_joint[child.get("link", "")] = joint

    def path_to(self, link: str) -> list[ET.Element]:
        """Joints from the root link to ``link``, root first."""
        chain = []
        while link in self.parent_joint:
            joint = self.parent_joint[link]
            chain.append(joint)
            link = joint.find("parent").get("link", "")  # type: ignore[union-attr]
            if len(chain) > len(self.joints):
                msg = f"{self.path}: the joints form a loop through link {link!r}"
                raise UrdfError(msg, path=self.path)
        return chain[::-1]


def link_names(path: str | Path) -> list[str]:
    """Names of a URDF's links, in file order.

    Raises:
        UrdfError: The file cannot be read or is not a URDF.
    """
    return list(_Urdf(Path(path)).links)


def _limit(joint: ET.Element, key: str) -> float | None:
    limit = joint.find("limit")
    value = None if limit is None else limit.get(key)
    return None if value is None else float(value)


def _mass(link: ET.Element) -> float:
    mass = link.find("inertial/mass")
    return 0.0 if mass is None else float(mass.get("value", "0"))


def _fix_joint(joint: ET.Element, position: float) -> None:
    """Turn a movable joint into a fixed one at ``position`` [rad or m], same child placement."""
    axis = _floats(joint.find("axis").get("xyz") if joint.find("axis") is not None else None, 3, 0.0)
    if not np.any(axis):
        axis = np.array([1.0, 0.0, 0.0])  # URDF's default axis
    axis = axis / np.linalg.norm(axis)
    if joint.get("type") == "prismatic":
        motion = pin.SE3(np.eye(3), axis * position)
    else:
        motion = pin.SE3(pin.AngleAxis(position, axis).matrix(), np.zeros(3))
    _set_origin(joint, _origin(joint) * motion)
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for element in joint.findall(tag):
            joint.remove(element)


def prepare_urdf(
    path: str | Path,
    ee_frame: str,
    fixed_joints: Mapping[str, float] | None = None,
    package_dirs: Iterable[str | Path] = (),
) -> tuple[str, tuple[str, ...], UrdfReport]:
    """Prepare the one URDF text both models are built from (see the module docstring).

    Args:
        path: The URDF file.
        ee_frame: The end-effector link.
        fixed_joints: Positions to hold joints off the end-effector's path at
            [rad or m]; default the point of each one's range nearest zero.
        package_dirs: Extra folders ``package://`` paths are looked up in.

    Returns:
        ``(text, joint_names, report)``: the URDF text, the actuated joints
        (root to tip) and what was changed.

    Raises:
        FrameNotFound: ``ee_frame`` is not a link of the URDF (the message
            lists the links).
        UrdfError: The file cannot be read, a joint is refused (named), a mesh
            file is missing, or a ``fixed_joints`` name is not a joint off the path.
    """
    path = Path(path)
    urdf = _Urdf(path)
    if ee_frame not in urdf.links:
        raise FrameNotFound(str(ee_frame), list(urdf.links))
    chain = urdf.path_to(ee_frame)
    on_path = {j.get("name") for j in chain}
    held = dict(fixed_joints or {})
    off_path = [name for name, j in urdf.joints.items() if j.get("type") in _MOVABLE and name not in on_path]
    unknown = sorted(set(held) - set(off_path))
    if unknown:
        msg = (f"fixed_joints names {', '.join(unknown)}, not a movable joint off the path to {ee_frame!r}; "
               f"those are: {', '.join(off_path) or 'none'}")
        raise UrdfError(msg, path=path, joint=unknown[0])
    for name, joint in urdf.joints.items():
        if joint.get("type") in _REFUSED and name in on_path:
            msg = f"{path.name}: joint {name!r} is {joint.get('type')}; only fixed-base arms are supported"
            raise UrdfError(msg, path=path, joint=name)

    report_fixed: dict[str, float] = {}
    for name in off_path:
        joint = urdf.joints[name]
        lower, upper = _limit(joint, "lower"), _limit(joint, "upper")
        default = 0.0
        if joint.get("type") != "continuous":
            default = float(np.clip(0.0, lower or 0.0, upper or 0.0))
        position = float(held.get(name, default))
        _fix_joint(joint, position)
        report_fixed[name] = position
        logger.info("%s: joint %r is off the path to %r: fixed at %g", path.name, name, ee_frame, position)

    joint_names, continuous, dropped, meshes = [], {}, [], []
    for joint in chain:
        name, kind = joint.get("name", ""), joint.get("type")
        if kind not in _MOVABLE:
            continue
        if joint.find("mimic") is not None:
            master = joint.find("mimic").get("joint")  # type: ignore[union-attr]
            msg = (f"{path.name}: joint {name!r} mimics joint {master!r} "
                   f"on the path to {ee_frame!r}; a coupled joint cannot be torque-controlled on its own")
            raise UrdfError(msg, path=path, joint=name)
        for key in ("effort", "velocity"):
            value = _limit(joint, key)
            if value is None or not value > 0.0:
                msg = (f"{path.name}: joint {name!r} has no positive {key} limit (<limit {key}=...>), "
                       f"which a torque-controlled joint needs")
                raise UrdfError(msg, path=path, joint=name)
        if kind == "continuous":
            lower, upper = _limit(joint, "lower"), _limit(joint, "upper")
            has_range = lower is not None and upper is not None and lower < upper
            span = (lower, upper) if has_range else CONTINUOUS_RANGE
            joint.set("type", "revolute")
            joint.find("limit").set("lower", repr(span[0]))  # type: ignore[union-attr]
            joint.find("limit").set("upper", repr(span[1]))  # type: ignore[union-attr]
            continuous[name] = (float(span[0]), float(span[1]))
            logger.warning("%s: continuous joint %r given the range [%g, %g] rad", path.name, name, *span)
        elif _limit(joint, "lower") is None or _limit(joint, "upper") is None:
            msg = f"{path.name}: joint {name!r} is {kind} without a range (<limit lower upper>)"
            raise UrdfError(msg, path=path, joint=name)
        child = joint.find("child").get("link", "")  # type: ignore[union-attr]
        if child not in urdf.links or _mass(urdf.links[child]) <= 0.0:
            msg = (f"{path.name}: joint {name!r} moves link {child!r}, which has no <inertial> mass; "
                   f"MuJoCo needs mass on every moving body: give it an <inertial>")
            raise UrdfError(msg, path=path, joint=name)
        for dynamics in joint.findall("dynamics"):
            stated = {k: float(v) for k, v in dynamics.attrib.items() if float(v) != 0.0}
            if stated:
                values = ", ".join(f"{k}={v:g}" for k, v in stated.items())
                dropped.append(f"joint {name}: dynamics {values}")
            joint.remove(dynamics)
        joint_names.append(name)
    if len(joint_names) < 2:
        # (Pinocchio hands a one-joint arm's 6 x 1 Jacobians back as vectors.)
        msg = (f"{path.name}: {len(joint_names)} movable joint(s) between the root link and {ee_frame!r} "
               f"({', '.join(joint_names) or 'none'}); an arm needs two or more")
        raise UrdfError(msg, path=path)

    roots = package_roots(path, package_dirs)
    for link_name, link in urdf.links.items():
        for visual in link.findall("visual"):
            link.remove(visual)
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename", "")
            resolved = resolve_mesh(filename, path, roots)
            if resolved is None:
                msg = (f"{path.name}: link {link_name!r}: mesh {filename!r} not found "
                       f"(searched {len(roots)} folders)")
                raise UrdfError(msg, path=path)
            if resolved.suffix.lower() not in MUJOCO_MESH_FORMATS:
                link.remove(collision)
                meshes.append(f"link {link_name}: collision mesh {resolved.name} (MuJoCo reads STL and OBJ)")
                continue
            mesh.set("filename", resolved.as_posix())
    if dropped:
        logger.info("%s: the plant has no joint friction or damping; left out: %s",
                    path.name, "; ".join(dropped))
    if meshes:
        logger.warning("%s: left out of the plant (robot.dropped): %s", path.name, "; ".join(meshes))
    dropped += meshes

    for element in urdf.root.findall("mujoco"):
        urdf.root.remove(element)
    urdf.root.insert(0, ET.fromstring(f"<mujoco>{_MUJOCO_COMPILER}</mujoco>"))
    text = ET.tostring(urdf.root, encoding="unicode")
    report = UrdfReport(path=path, fixed_joints=report_fixed, continuous_joints=continuous,
                        dropped=tuple(dropped))
    return text, tuple(joint_names), report


def from_urdf(
    path: str | Path,
    ee_frame: str,
    *,
    home: Any = None,
    joint_damping: Any = None,
    armature: Any = None,
    acceleration_limits: Any = None,
    torque_rate: Any = None,
    dt: float = DEFAULT_TIMESTEP,
    circle: Circle | None = None,
    fixed_joints: Mapping[str, float] | None = None,
    package_dirs: Iterable[str | Path] = (),
    push_body: str | None = None,
    name: str | None = None,
) -> Robot:
    """Build a fixed-base, torque-controlled arm from a URDF, in Pinocchio and MuJoCo.

    The module docstring says what is read from the URDF and what is changed
    (every change is logged and what the plant leaves out is listed in
    ``robot.dropped``). Each parameter left ``None`` gets its computed default.

    Args:
        path: The URDF file.
        ee_frame: The end-effector link; the controlled frame of the tasks, a
            Pinocchio frame and a MuJoCo site of that name, with the sensors
            ``flange_force`` and ``flange_torque``.
        home: Home configuration, shape ``(n_v,)`` [rad]; default :func:`default_home`.
        joint_damping: Default joint damping of the tasks, baselines and brake,
            scalar or ``(n_v,)`` [N·m·s/rad]; default :func:`default_joint_damping`.
        armature: Rotor inertia at each joint, in both models, scalar or
            ``(n_v,)`` [kg·m²]; default :func:`default_armature`.
        acceleration_limits: Deceleration for the viability bounds, scalar or
            ``(n_v,)`` [rad/s²]; default :func:`default_acceleration_limits`.
        torque_rate: Torque-rate limit [N·m/s], scalar or ``(n_v,)``; default
            :func:`default_torque_rate`.
        dt: Control period and simulation step [s].
        circle: The robot's reachable circle; default :func:`default_circle`.
        fixed_joints: Positions for the movable joints off the end effector's
            path [rad or m] (default: each range's point nearest zero).
        package_dirs: Extra folders to resolve ``package://`` paths in.
        push_body: MuJoCo body the push scenario pushes; default the
            end-effector link.
        name: Robot name; default the URDF's ``<robot name>``.

    Raises:
        FrameNotFound: ``ee_frame`` is not a link (the message lists them).
        UrdfError: The URDF is refused (:func:`prepare_urdf`).
        TaskDefinitionError: A parameter has the wrong shape or range.
        NotWithinLimits: ``home`` puts a joint outside its range.
    """
    dt = scalar("dt", dt, minimum=0.0, strict_minimum=True, maximum=0.1)
    text, joint_names, report = prepare_urdf(path, ee_frame, fixed_joints, package_dirs)
    pin_model = pin.buildModelFromXML(text)
    pin_names = tuple(pin_model.names[1:])
    if pin_names != joint_names or pin_model.nq != pin_model.nv:
        msg = f"{report.path.name}: Pinocchio's joints {pin_names} are not the path's {joint_names}"
        raise UrdfError(msg, path=report.path)
    nv = pin_model.nv
    limits = joint_limits_from_pinocchio(pin_model, joint_names)
    armature = default_armature(limits.tau_max) if armature is None else nonnegative_vector("armature", armature, nv)
    pin_model.armature[:] = armature
    pin_model.damping[:] = 0.0

    home = default_home(pin_model, ee_frame, limits) if home is None else vector("home", home, nv)
    for i, joint in enumerate(joint_names):
        if not limits.q_lower[i] <= home[i] <= limits.q_upper[i]:
            raise NotWithinLimits(joint, float(home[i]), float(limits.q_lower[i]), float(limits.q_upper[i]))
    circle = default_circle(pin_model, ee_frame, home) if circle is None else circle
    spec = mujoco.MjSpec.from_string(text)
    spec.modelname = name or report.path.stem
    spec.option.timestep = dt
    add_arm(spec, joint_names, limits.tau_max, armature, ee_frame, ee_frame)
    length = arm_length(pin_model, ee_frame)
    direction = np.array([1.1, -1.05, 0.63]) / np.linalg.norm([1.1, -1.05, 0.63])  # the Panda's view
    target = np.asarray(circle.center)
    add_scene(spec, target + 1.2 * length * direction, target, floor_size=max(2.0, 2.0 * length))
    try:
        mj_model = spec.compile()
    except ValueError as error:
        msg = f"{report.path.name}: MuJoCo refuses the model: {error}"
        raise UrdfError(msg, path=report.path) from None
    check_motors(spec.modelname, mj_model, joint_names, limits)
    rate = default_torque_rate(limits.tau_max) if torque_rate is None else torque_rate
    return Robot(
        name=name or pin_model.name or report.path.stem,
        pin_model=pin_model,
        mj_model=mj_model,
        joint_names=joint_names,
        limits=limits,
        home=home,
        ee_frame=ee_frame,
        push_body=push_body or ee_frame,
        joint_damping=default_joint_damping(limits.tau_max) if joint_damping is None else joint_damping,
        acceleration_limits=(
            default_acceleration_limits(pin_model, limits) if acceleration_limits is None else acceleration_limits
        ),
        torque_rate_limit=positive_vector("torque_rate", rate, nv),
        dt=dt,
        circle=circle,
        dropped=report.dropped,
    )
