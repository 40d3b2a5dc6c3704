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
function of this module, documented and tested): :func:`default_armature`,
:func:`default_joint_damping`, :func:`default_acceleration_limits`,
:func:`default_torque_rate`, :func:`default_home` and :func:`default_circle`.
"""

from __future__ import annotations

import logging
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, positive_vector, scalar, vector
from wbc.exceptions import FrameNotFound, NotWithinLimits, UrdfError, WbcError
from wbc.robot import JointLimits, Robot, joint_limits_from_pinocchio
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping, Sequence

logger = logging.getLogger(__name__)

#: Range given to a continuous joint whose URDF states none: one turn each way [rad].
CONTINUOUS_RANGE = (-2.0 * math.pi, 2.0 * math.pi)

#: Default simulation and control period: 1 kHz, the Panda's control rate [s].
DEFAULT_TIMESTEP = 0.001

#: Mesh formats MuJoCo decodes (lower-case suffixes).
MUJOCO_MESH_FORMATS = (".stl", ".obj")

#: The Panda's figures the defaults are scaled from: its 87 N·m joints have the
#: lab's 0.1 kg·m² armature, 5 N·m·s/rad joint damping and, at Franka's
#: 1000 N·m/s torque-rate limit, ramp to full torque in 87 ms.
PANDA_REFERENCE_TORQUE = 87.0
PANDA_REFERENCE_ARMATURE = 0.1
PANDA_REFERENCE_TORQUE_RATE = 1000.0
#: The lab's joint damping [N·m·s/rad] at the Panda's 87 N·m and 12 N·m joints.
LAB_DAMPING_AT = ((87.0, 5.0), (12.0, 2.0))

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


@cache
def example_robot_data_dir() -> Path:
    """Return the ``share/example-robot-data/robots`` folder example-robot-data installs.

    Raises:
        WbcError: example-robot-data is not installed.
    """
    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        msg = "example-robot-data is not installed: pip install example-robot-data"
        raise WbcError(msg) from None
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def example_robot_data_urdf(relative: str) -> Path:
    """Return a URDF shipped by example-robot-data, e.g. ``"ur_description/urdf/ur5_robot.urdf"``.

    Raises:
        WbcError: example-robot-data is not installed, or has no such file.
    """
    path = example_robot_data_dir() / relative
    if not path.is_file():
        msg = f"{relative} not found under {example_robot_data_dir()}; reinstall example-robot-data"
        raise WbcError(msg)
    return path


def package_roots(urdf: Path, extra: Iterable[str | Path] = ()) -> list[Path]:
    """Folders a ``package://NAME/...`` path is looked up in, first match wins.

    The ``extra`` folders, the URDF's ancestors (a URDF inside its package),
    ``ROS_PACKAGE_PATH``, and example-robot-data's ``share`` and ``robots``
    folders (``package://example-robot-data/robots/...`` and
    ``package://ur_description/...`` both resolve there).
    """
    roots = [Path(p) for p in extra]
    roots += list(urdf.resolve().parents)
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    try:
        robots = example_robot_data_dir()
        roots += [robots.parent.parent, robots]
    except WbcError:
        pass
    return roots


def resolve_mesh(filename: str, urdf: Path, roots: Sequence[Path]) -> Path | None:
    """Return the file a URDF mesh ``filename`` names, or ``None`` if none exists.

    ``package://NAME/rest`` is ``ROOT/NAME/rest`` for the first of ``roots``
    where it exists; ``file://`` is stripped; a relative path is taken from the
    URDF's folder.
    """
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        for root in roots:
            candidate = root / rest
            if candidate.is_file():
                return candidate.resolve()
        return None
    path = Path(filename.removeprefix("file://"))
    path = path if path.is_absolute() else urdf.parent / path
    return path.resolve() if path.is_file() else None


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


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MuJoCo camera ``xyaxes`` looking from ``eye`` at ``target`` with the world's z up, shape ``(6,)``."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.concatenate([right, up])


def add_scene(
    spec: mujoco.MjSpec, eye: Sequence[float], target: Sequence[float], floor_size: float = 2.0
) -> None:
    """Add a checkered floor, a key light and the camera ``front`` (from ``eye`` at ``target`` [m]) to a spec."""
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.82, 0.84, 0.86], rgb2=[0.72, 0.74, 0.77], width=512, height=512,
    )
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[8, 8], reflectance=0.05)
    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[floor_size, floor_size, 0.05],
        material="floor", contype=1, conaffinity=1,
    )
    eye_arr, target_arr = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
    world.add_light(name="key", pos=[0.8, -0.8, 2.5], dir=[-0.3, 0.3, -1.0], castshadow=True)
    camera = world.add_camera(name="front", pos=eye_arr)
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = look_at(eye_arr, target_arr)
    camera.fovy = 45.0


def add_arm(
    spec: mujoco.MjSpec, joint_names: Sequence[str], tau_max: np.ndarray, armature: np.ndarray,
    ee_body: str, ee_site: str, site_pos: Sequence[float] = (0.0, 0.0, 0.0),
) -> None:
    """Make a spec's arm torque-driven, with the end-effector site and its sensors.

    Every joint gets ``armature`` [kg·m²] and no damping or friction loss; each
    of ``joint_names`` a motor of the same name limited to ``±tau_max`` [N·m];
    the body ``ee_body`` the site ``ee_site`` (at ``site_pos`` in the body
    frame [m]) with the sensors ``flange_force`` [N] and ``flange_torque``
    [N·m] (site frame). Robot geoms collide with the world, not with each other.
    """
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    armature_by_joint = dict(zip(joint_names, armature, strict=True))
    for joint in spec.joints:
        joint.armature = float(armature_by_joint.get(joint.name, 0.0))
        joint.damping = [0.0, 0.0, 0.0]
        joint.frictionloss = 0.0
    for geom in spec.geoms:
        geom.contype = 1
        geom.conaffinity = 0
        geom.rgba = [0.92, 0.92, 0.95, 1.0]
    spec.body(ee_body).add_site(
        name=ee_site, pos=list(site_pos), size=[0.005, 0.005, 0.005], rgba=[1, 0.2, 0.2, 1]
    )
    for sensor, kind in (("flange_force", mujoco.mjtSensor.mjSENS_FORCE),
                         ("flange_torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        spec.add_sensor(name=sensor, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=ee_site)
    for name, limit in zip(joint_names, tau_max, strict=True):
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[1.0] + [0.0] * 9, ctrllimited=True, ctrlrange=[-float(limit), float(limit)],
        )


def check_motors(
    robot_name: str, mj_model: mujoco.MjModel, joint_names: Sequence[str], limits: JointLimits
) -> None:
    """Refuse a plant whose motor ranges differ from the effort limits the controller is told.

    Raises:
        WbcError: A motor's range is not ``±tau_max`` of its joint.
    """
    for i, name in enumerate(joint_names):
        actuator = mj_model.actuator(name)
        if not np.isclose(actuator.ctrlrange[1], limits.tau_max[i]):
            msg = (f"{robot_name}: MuJoCo motor {name} range {actuator.ctrlrange} differs from "
                   f"the URDF effort limit {limits.tau_max[i]:g} N·m")
            raise WbcError(msg)


# --- Defaults for what a URDF does not state -----------------------------------------------------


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
