r"""Floating-base robots: the Unitree Go2 and G1 from example-robot-data's URDFs.

Both models come from one URDF text (mesh paths made absolute): Pinocchio's
with a free-flyer root joint, MuJoCo's with a free joint added on the root
body (compiler ``discardvisual``, no inertia rebalancing, no fusing of the
fixed links, so every link is a body of both), torque motors at the URDF's
effort limits and a floor.

The two simulators disagree on the floating base's coordinates, and the
mapping lives here only (:meth:`wbc.Robot.to_mujoco`,
:meth:`wbc.Robot.from_mujoco`, :meth:`wbc.Robot.velocity_map`):

* Configuration: Pinocchio's is ``[p, quat_xyzw, q_j]``, MuJoCo's
  ``[p, quat_wxyz, q_j]`` (``p`` the base origin in the world).
* Velocity: Pinocchio's free-flyer velocity is ``[v_B, w_B]``, both in the
  base frame; MuJoCo's is ``[v_W, w_B]``: the base origin's linear velocity in
  the world frame, the angular velocity in the base frame. So
  :math:`\dot q_{mj} = T \nu` with :math:`T = \mathrm{diag}(R, I_3, I_{n_j})`.
* Dynamics: the kinetic energies agree, so :math:`M_{pin} = T^\top M_{mj} T`;
  generalised forces map as :math:`\tau_{pin} = T^\top \tau_{mj}`, and the
  bias picks up the derivative of :math:`T`:
  :math:`h_{pin} = T^\top (c_{mj} + M_{mj} \dot T \nu)` with
  :math:`\dot T \nu = [R (w_B \times v_B), 0, 0]`.
* Jacobians: :math:`J_{pin} = J_{mj} T`.

``tests/test_legged_models.py`` checks all of it on random floating-base
states to 1e-12 relative.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError, UrdfError
from wbc.robot import JointLimits, Robot
from wbc.robots.meshes import example_robot_data_urdf, package_roots, resolve_mesh

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["FloatingBaseRobot", "g1", "go2", "legged_from_urdf", "stance", "talos"]

#: example-robot-data's files of the shipped legged robots.
GO2_URDF = "go2_description/urdf/go2.urdf"
GO2_SRDF = "go2_description/srdf/go2.srdf"
G1_URDF = "g1_description/urdf/g1_29dof_rev_1_0.urdf"
#: PAL's Talos: the reduced model (nv 38, the grippers' fingers locked) and the full one (nv 50), each
#: with its feet's collision a box (the soles), and the SRDF's ``half_sitting`` pose.
TALOS_URDF = "talos_data/robots/talos_reduced_box.urdf"
TALOS_FULL_URDF = "talos_data/robots/talos_full_v2_box.urdf"
TALOS_SRDF = "talos_data/srdf/talos.srdf"

#: The Go2's point feet (the centres of its foot spheres: the ``*_foot`` links).
GO2_FEET = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
#: The G1's feet: one rigid sole each (a 6-D contact per foot).
G1_FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
#: Talos's feet: the links whose box collision is the sole.
TALOS_FEET = ("leg_left_6_link", "leg_right_6_link")

#: The G1's knees bent for its stance [rad] (straight knees are a singularity of the legs).
G1_KNEE = 0.6

#: How far a box foot's lowest corner is set into the floor in the standing pose [m]: MuJoCo's
#: box-plane collision reports no contact at a distance of exactly zero (a sphere's does).
BOX_CONTACT_DEPTH = 1e-6

#: The joint damping of a legged robot's brake (the contact QP's last fallback rung) [N·m·s/rad].
BRAKE_DAMPING = 1.0


#: The former name of a floating-base robot: every robot is a :class:`wbc.Robot` now
#: (``robot.floating`` says which base it has). Kept one release for old imports.
FloatingBaseRobot = Robot


def stance(robot: Robot) -> np.ndarray:
    """The balance stance, Pinocchio's coordinates ``(n_q,)``: the Go2's SRDF pose; the G1 with bent knees (:data:`G1_KNEE`) and elbows, its soles on the floor."""
    if robot.name != "g1":
        return robot.standing.copy()
    from wbc.contacts import foot_contacts  # the soles' geometry: contacts import this module

    model = robot.pin_model
    q = robot.standing.copy()
    for side in ("left", "right"):
        for joint, angle in (("hip_pitch", -G1_KNEE / 2.0), ("knee", G1_KNEE), ("ankle_pitch", -G1_KNEE / 2.0)):
            j = model.joints[model.getJointId(f"{side}_{joint}_joint")]
            q[j.idx_q] = angle
    for side, elbow in (("left", 0.3), ("right", 0.3)):
        j = model.joints[model.getJointId(f"{side}_elbow_joint")]
        q[j.idx_q] = elbow
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    contacts = foot_contacts(robot)
    for contact in contacts:
        contact.bind(model)
    q[2] -= min(contact.point(model, data)[0][2] for contact in contacts)
    return q


def _standing_from_srdf(model: pin.Model, srdf: Path, state: str) -> np.ndarray:
    """The SRDF's ``group_state`` named ``state`` as a configuration of ``model`` (the root as x y z qx qy qz qw)."""
    root = ET.parse(srdf).getroot()
    for group in root.iter("group_state"):
        if group.get("name") != state:
            continue
        q = pin.neutral(model)
        for joint in group.iter("joint"):
            name, values = joint.get("name", ""), np.array([float(x) for x in joint.get("value", "").split()])
            if not model.existJointName(name):
                msg = f"{srdf.name}: state {state!r} names joint {name!r}, which the URDF does not have"
                raise UrdfError(msg, path=srdf)
            j = model.joints[model.getJointId(name)]
            q[j.idx_q : j.idx_q + j.nq] = values
        return q
    msg = f"{srdf.name} has no group_state {state!r}"
    raise UrdfError(msg, path=srdf)


def _standing_on_the_floor(mj_model: mujoco.MjModel, q: np.ndarray, feet: Sequence[str]) -> np.ndarray:
    """``q`` with its base raised or lowered so that the lowest foot geom just touches the floor (z = 0)."""
    q = q.copy()
    mj_data = mujoco.MjData(mj_model)
    mj_data.qpos[:3] = q[:3]
    mj_data.qpos[3:7] = [q[6], q[3], q[4], q[5]]
    mj_data.qpos[7:] = q[7:]
    mujoco.mj_kinematics(mj_model, mj_data)
    lowest = np.inf
    for foot in feet:
        body = mj_model.body(foot).id
        for g in range(mj_model.ngeom):
            if mj_model.geom_bodyid[g] != body or mj_model.geom_conaffinity[g] == 0:
                continue
            lowest = min(lowest, _geom_lowest_point(mj_model, mj_data, g))
    q[2] -= lowest
    return q


def _geom_lowest_point(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> float:
    """The lowest world z of geom ``g``: a mesh's lowest vertex, a sphere's bottom, else its bounding box."""
    R = d.geom_xmat[g].reshape(3, 3)
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = m.geom_dataid[g]
        start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        vertices = m.mesh_vert[start : start + count]
        return float(np.min((vertices @ R.T)[:, 2] + d.geom_xpos[g][2]))
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(d.geom_xpos[g][2] - m.geom_size[g][0])
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:  # its lowest corner (Talos's soles), a hair lower
        R = d.geom_xmat[g].reshape(3, 3)
        return float(d.geom_xpos[g][2] - np.abs(R[2]) @ m.geom_size[g]) + BOX_CONTACT_DEPTH
    return float(d.geom_xpos[g][2] - m.geom_rbound[g])


def legged_from_urdf(
    name: str,
    urdf: str | Path,
    feet: Sequence[str],
    standing: np.ndarray | None = None,
    dt: float = 0.001,
    friction: float = 0.8,
    impratio: float = 100.0,
    cone: str = "elliptic",
    srdf: str | Path | None = None,
    state: str = "standing",
    on_the_floor: bool = False,
) -> Robot:
    """A floating-base robot from a URDF: Pinocchio's model with a free flyer, MuJoCo's with a free joint.

    Args:
        name: Short name.
        urdf: The URDF file (``package://`` mesh paths are resolved as for
            :func:`wbc.robots.from_urdf`).
        feet: The contact links.
        standing: The standing configuration (Pinocchio's coordinates); ``None``
            for the SRDF's ``state`` if ``srdf`` is given, else the neutral
            joints with the base set so the lowest foot geom touches the floor.
        dt: Control period and the plant's timestep [s].
        friction: Sliding friction of the floor and the feet (MuJoCo's
            ``friction[0]``; a contact takes the larger of its two geoms').
        impratio: MuJoCo's ratio of frictional to normal constraint impedance
            (``opt.impratio``). MuJoCo's friction is a soft constraint: at its
            default 1 a Go2 foot loaded at 0.63 of its friction limit crept
            3 mm in 50 ms of a 100 N push. Values over 1 make the friction
            constraints harder than the normal ones, which MuJoCo's
            documentation describes as preventing slip. The sliding limit
            itself stays ``friction``.
        cone: MuJoCo's friction cone, ``"elliptic"`` (Coulomb's) or
            ``"pyramidal"`` (``opt.cone``). With ``impratio`` 100 a pyramidal
            cone made the Go2's loaded feet lose their normal force for single
            steps under a push (9-13 steps of a run, the QP planning 20 N and
            more); the elliptic cone with ``impratio`` 100 (what MuJoCo's
            model gallery sets for its quadrupeds) did not.
        srdf: An SRDF file holding the standing pose as a ``group_state``.
        state: That ``group_state``'s name.
        on_the_floor: Whether the SRDF's pose has its base raised or lowered so
            the lowest foot geom touches the floor (for an SRDF whose base sits
            at the origin, as Talos's).

    Raises:
        UrdfError: The file cannot be read, a mesh is missing, or a foot is not a link.
    """
    path = Path(urdf)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        msg = f"cannot read the URDF {str(path)!r}: {error.strerror}"
        raise UrdfError(msg, path=path) from None
    roots = package_roots(path)

    def absolute(match: re.Match[str]) -> str:
        found = resolve_mesh(match.group(1), path, roots)
        if found is None:
            msg = f"{path.name}: mesh {match.group(1)!r} not found"
            raise UrdfError(msg, path=path)
        return f'filename="{found}"'

    # Comments, simulator plug-ins (``<gazebo>``, whose ``filename`` attributes name shared libraries)
    # and ROS transmissions are neither a model's nor a plant's: dropped before the meshes are resolved.
    text = re.sub(r"<!--.*?-->|<gazebo\b.*?</gazebo>|<transmission\b.*?</transmission>", "", text, flags=re.DOTALL)
    text = re.sub(r'filename="([^"]+)"', absolute, text)
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    for foot in feet:
        if not model.existFrame(foot):
            msg = f"{path.name}: no link {foot!r} for a foot"
            raise UrdfError(msg, path=path)

    joint_names = tuple(model.names[j] for j in range(2, model.njoints))
    spec = _mujoco_spec(text)
    if _spec_joints(spec) != joint_names:
        # Pinocchio walks the tree with each link's children in the order of their joints' names
        # (urdfdom keeps the joints in a map), MuJoCo in the file's order: the joints sorted by name
        # give MuJoCo Pinocchio's order (Talos's are not sorted in its URDF; the Go2's and G1's are).
        spec = _mujoco_spec(_joints_sorted_by_name(text))
    spec.option.timestep = dt
    spec.option.impratio = scalar("impratio", impratio, minimum=0.0, strict_minimum=True)
    cones = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
    if cone not in cones:
        msg = f"cone must be one of {sorted(cones)}, got {cone!r}"
        raise TaskDefinitionError(msg)
    spec.option.cone = cones[cone]
    base = spec.worldbody.first_body()
    base.add_freejoint()
    effort = np.array([model.effortLimit[model.joints[j].idx_v] for j in range(2, model.njoints)])
    for joint, tau in zip(joint_names, effort, strict=True):
        spec.add_actuator(
            name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-tau, tau], ctrllimited=True,
        )
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], friction=[friction, 0.005, 0.0001],
    )
    for geom in spec.geoms:
        geom.friction = [friction, 0.005, 0.0001]
        if geom.name != "floor":
            # The robot's geoms touch the floor only: contype 0 and conaffinity 1 against the floor's 1 and 1
            # (the Go2's base and thigh hulls overlap in its standing pose; a link never pushes on another).
            geom.contype, geom.conaffinity = 0, 1
    mj_model = spec.compile()

    mj_joints = tuple(mj_model.joint(j).name for j in range(1, mj_model.njnt))
    if mj_joints != joint_names:
        msg = f"{path.name}: MuJoCo's joint order {mj_joints} differs from Pinocchio's {joint_names}"
        raise UrdfError(msg, path=path)
    idx = [model.joints[j].idx_q for j in range(2, model.njoints)]
    idv = [model.joints[j].idx_v for j in range(2, model.njoints)]
    if standing is not None:
        q_standing = vector("standing", standing, model.nq)
    elif srdf is not None:
        q_standing = _standing_from_srdf(model, Path(srdf), state)
        if on_the_floor:
            q_standing = _standing_on_the_floor(mj_model, q_standing, feet)
    else:
        q_standing = _standing_on_the_floor(mj_model, pin.neutral(model), feet)
    base_frame = mj_model.body(1).name  # the root link: the body the free joint moves
    limits = JointLimits(
        q_lower=np.array(model.lowerPositionLimit[idx]),
        q_upper=np.array(model.upperPositionLimit[idx]),
        v_max=np.array(model.velocityLimit[idv]),
        tau_max=effort,
    )
    return Robot(
        name, model, mj_model, joint_names, limits, q_standing, base_frame, base_frame,
        joint_damping=np.full(len(joint_names), BRAKE_DAMPING), acceleration_limits=None,
        torque_rate_limit=None, dt=dt, feet=tuple(feet), base_frame=base_frame,
    )


def _mujoco_spec(text: str) -> mujoco.MjSpec:
    """MuJoCo's spec of a URDF text: collisions only, no inertia balancing, no fused static bodies."""
    compiler = '<mujoco><compiler discardvisual="true" balanceinertia="false" fusestatic="false" strippath="false"/></mujoco>'
    return mujoco.MjSpec.from_string(re.sub(r"(<robot[^>]*>)", r"\1" + compiler, text, count=1))


def _spec_joints(spec: mujoco.MjSpec) -> tuple[str, ...]:
    """The names of a spec's joints in MuJoCo's order (the tree walked depth first)."""
    return tuple(joint.name for joint in spec.joints)


def _joints_sorted_by_name(text: str) -> str:
    """The URDF text with its ``<joint>`` elements moved to the end, sorted by name."""
    pattern = re.compile(r"<joint\b[^>]*?(?:/>|>.*?</joint>)", re.DOTALL)
    joints = pattern.findall(text)
    named = sorted(joints, key=lambda j: re.search(r'name="([^"]+)"', j).group(1))  # type: ignore[union-attr]
    return pattern.sub("", text).replace("</robot>", "".join(named) + "</robot>")


def go2() -> Robot:
    """The Unitree Go2 (nv 18, 12 actuated joints, point feet), standing in its SRDF's ``standing`` pose."""
    return legged_from_urdf("go2", example_robot_data_urdf(GO2_URDF), GO2_FEET, srdf=example_robot_data_urdf(GO2_SRDF))


def g1() -> Robot:
    """The Unitree G1, 29 DOF (nv 35): its joints at zero, the pelvis set so the soles touch the floor."""
    return legged_from_urdf("g1", example_robot_data_urdf(G1_URDF), G1_FEET)


def talos(full: bool = False) -> Robot:
    """PAL's Talos in its SRDF's ``half_sitting`` pose on the floor: reduced (nv 38) or ``full`` (nv 50)."""
    urdf = TALOS_FULL_URDF if full else TALOS_URDF
    return legged_from_urdf("talos-full" if full else "talos", example_robot_data_urdf(urdf), TALOS_FEET,
                            srdf=example_robot_data_urdf(TALOS_SRDF), state="half_sitting", on_the_floor=True)
