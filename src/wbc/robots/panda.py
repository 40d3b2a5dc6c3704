"""The Franka Emika Panda, from example-robot-data's URDF and meshes.

One source of truth: the URDF that the ``example-robot-data`` package installs
is read once, its finger joints are fixed (the controller sees the 7 arm
joints), and the same text is handed to Pinocchio (control model) and to
MuJoCo's URDF importer (simulation model, completed with :class:`mujoco.MjSpec`).
"""

from __future__ import annotations

import re
from functools import cache
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import scalar
from wbc.robot import Robot, joint_limits_from_pinocchio
from wbc.robots.meshes import example_robot_data_urdf
from wbc.robots.scene import add_arm, add_scene, check_motors

if TYPE_CHECKING:
    from pathlib import Path

#: The lab's start configuration [rad].
PANDA_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])

#: Names of the seven arm joints, base to wrist.
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))

#: End-effector frame: the flange (``panda_link8``), named as in the lab.
EE_FRAME = "attachment_site"

#: Body the lab's push acts on (the hand, at its centre of mass).
PUSH_BODY = "panda_hand"

#: Joint damping of the course lab's impedance law, the default of every task,
#: baseline and brake on the Panda [N·m·s/rad].
PANDA_JOINT_DAMPING = np.array([5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0])

#: The Panda's joint acceleration limits from Franka's datasheet (the
#: deceleration the viability bounds count on) [rad/s²].
PANDA_ACCELERATION_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])

#: The Panda's torque-rate limit (Franka's datasheet: 1000 N·m/s per joint).
PANDA_TORQUE_RATE = 1000.0

#: Rotor inertia reflected at each joint, in both models [kg·m²].
DEFAULT_ARMATURE = 0.1

#: Default simulation and control period (the Panda's 1 kHz control rate) [s].
DEFAULT_TIMESTEP = 0.001

#: The motors' ranges: the URDF's effort limits, 87 N·m on joints 1-4, 12 N·m on 5-7 [N·m].
_PANDA_TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])

_URDF_PREFIX = "package://example-robot-data/robots/panda_description/"
_FINGER_OPENING = 0.04  # fingers held open [m]


def panda_description_dir() -> Path:
    """Return the ``panda_description`` folder installed by example-robot-data.

    Raises:
        WbcError: example-robot-data is not installed.
    """
    return example_robot_data_urdf("panda_description/urdf/panda.urdf").parent.parent


@cache
def panda_urdf() -> str:
    """Return the Panda URDF with absolute mesh paths and fixed, open fingers.

    The two prismatic finger joints become fixed joints at the open position
    (their 15 g each stay in the hand's inertia), so both models have exactly
    the seven arm joints.
    """
    root = panda_description_dir()
    text = (root / "urdf" / "panda.urdf").read_text()
    text = text.replace(_URDF_PREFIX, f"{root.as_posix()}/")
    text = re.sub(r"<mimic[^>]*/>", "", text)

    def fix_finger(match: re.Match[str]) -> str:
        block = match.group(0).replace('type="prismatic"', 'type="fixed"')
        sign = -1.0 if "finger_joint2" in block else 1.0
        block = block.replace('xyz="0 0 0.0584"', f'xyz="0 {sign * _FINGER_OPENING} 0.0584"')
        return re.sub(r"<(axis|limit|dynamics)[^>]*/>", "", block)

    text = re.sub(
        r'<joint name="panda_finger_joint[12]" type="prismatic">.*?</joint>',
        fix_finger,
        text,
        flags=re.DOTALL,
    )
    return text.replace(
        '<robot name="panda" xmlns:xacro="http://www.ros.org/wiki/xacro">',
        '<robot name="panda"><mujoco><compiler discardvisual="true" '
        'fusestatic="false" strippath="false" balanceinertia="false"/></mujoco>',
    )


def _pinocchio_model(armature: float) -> pin.Model:
    model = pin.buildModelFromXML(panda_urdf())
    model.armature[:] = armature
    model.damping[:] = 0.0
    link8 = model.frames[model.getFrameId("panda_link8")]
    model.addFrame(
        pin.Frame(EE_FRAME, link8.parentJoint, link8.placement, pin.FrameType.OP_FRAME)
    )
    return model


def panda_spec(timestep: float = DEFAULT_TIMESTEP, armature: float = DEFAULT_ARMATURE) -> mujoco.MjSpec:
    """Build the torque-driven MuJoCo scene of the Panda as an editable spec.

    The scene has the arm and hand on a floor, a light, a camera framing the
    lab's circle, one motor per joint (limits: the Panda's torque limits), the
    site ``attachment_site`` at the flange, and a force and a torque sensor at
    that site (``flange_force``, ``flange_torque``: the wrench the hand exerts
    on the flange, in the site frame). Robot geoms collide with the world but
    not with each other.

    Args:
        timestep: Simulation step [s].
        armature: Rotor inertia added at every joint [kg·m²].
    """
    spec = mujoco.MjSpec.from_string(panda_urdf())
    spec.modelname = "panda"
    spec.option.timestep = timestep
    add_arm(spec, PANDA_JOINTS, _PANDA_TAU_MAX, np.full(len(PANDA_JOINTS), armature), "panda_link8", EE_FRAME)
    for name in ("panda_hand", "panda_leftfinger", "panda_rightfinger"):
        for geom in spec.body(name).geoms:
            geom.rgba = [0.25, 0.25, 0.28, 1.0]
    add_scene(spec, eye=[1.45, -1.05, 1.05], target=[0.35, 0.0, 0.42])
    return spec


def panda(
    timestep: float = DEFAULT_TIMESTEP,
    armature: float = DEFAULT_ARMATURE,
    spec: mujoco.MjSpec | None = None,
) -> Robot:
    """Return the Panda with its Pinocchio and MuJoCo models.

    Args:
        timestep: Simulation and control period [s].
        armature: Rotor inertia at every joint, modelled identically in
            Pinocchio and MuJoCo [kg·m²].
        spec: A scene built on :func:`panda_spec` (for instance with a table
            added), or ``None`` for the default scene.

    Returns:
        The robot. Its torque limits (87 N·m on joints 1-4, 12 N·m on 5-7),
        velocity limits and joint ranges come from the URDF; its joint
        damping (the lab's), acceleration and torque-rate limits (Franka's
        datasheet) from the constants above; its control period is
        ``timestep``.
    """
    timestep = scalar("timestep", timestep, minimum=0.0, strict_minimum=True, maximum=0.1)
    armature = scalar("armature", armature, minimum=0.0)
    if spec is None:
        spec = panda_spec(timestep, armature)
    mj_model = spec.compile()
    pin_model = _pinocchio_model(armature)
    limits = joint_limits_from_pinocchio(pin_model, PANDA_JOINTS)
    check_motors("panda", mj_model, PANDA_JOINTS, limits)
    return Robot(
        name="panda",
        pin_model=pin_model,
        mj_model=mj_model,
        joint_names=PANDA_JOINTS,
        limits=limits,
        home=PANDA_HOME.copy(),
        ee_frame=EE_FRAME,
        push_body=PUSH_BODY,
        joint_damping=PANDA_JOINT_DAMPING.copy(),
        acceleration_limits=PANDA_ACCELERATION_LIMITS.copy(),
        torque_rate_limit=np.full(len(PANDA_JOINTS), PANDA_TORQUE_RATE),
        dt=timestep,
    )
