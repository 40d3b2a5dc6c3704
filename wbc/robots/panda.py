"""The Franka Emika Panda, from example-robot-data's URDF and meshes.

One source of truth: the URDF that the ``example-robot-data`` package installs
is read once, its finger joints are fixed (the controller sees the 7 arm
joints), and the same text is handed to Pinocchio (control model) and to
MuJoCo's URDF importer (simulation model, completed with :class:`mujoco.MjSpec`).
"""

from __future__ import annotations

import re
from functools import cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import scalar
from wbc.exceptions import WbcError
from wbc.robot import Robot, joint_limits_from_pinocchio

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

_URDF_PREFIX = "package://example-robot-data/robots/panda_description/"
_FINGER_OPENING = 0.04  # fingers held open [m]


def panda_description_dir() -> Path:
    """Return the ``panda_description`` folder installed by example-robot-data.

    Raises:
        WbcError: example-robot-data is not installed.
    """
    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        msg = "example-robot-data is not installed: pip install example-robot-data"
        raise WbcError(msg) from None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    path = root / "panda_description"
    if not (path / "urdf" / "panda.urdf").is_file():
        msg = f"panda.urdf not found under {path}; reinstall example-robot-data"
        raise WbcError(msg)
    return path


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


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.concatenate([right, up])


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
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for joint in spec.joints:
        joint.armature = armature
        joint.damping = [0.0, 0.0, 0.0]
        joint.frictionloss = 0.0
    for geom in spec.geoms:
        geom.contype = 1
        geom.conaffinity = 0
        geom.rgba = [0.92, 0.92, 0.95, 1.0]
    for name in ("panda_hand", "panda_leftfinger", "panda_rightfinger"):
        for geom in spec.body(name).geoms:
            geom.rgba = [0.25, 0.25, 0.28, 1.0]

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
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05],
        material="floor", contype=1, conaffinity=1,
    )
    world.add_light(name="key", pos=[0.8, -0.8, 2.5], dir=[-0.3, 0.3, -1.0], castshadow=True)
    eye, target = np.array([1.45, -1.05, 1.05]), np.array([0.35, 0.0, 0.42])
    camera = world.add_camera(name="front", pos=eye)
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = _look_at(eye, target)
    camera.fovy = 45.0

    flange = spec.body("panda_link8")
    flange.add_site(name=EE_FRAME, size=[0.005, 0.005, 0.005], rgba=[1, 0.2, 0.2, 1])
    spec.add_sensor(
        name="flange_force", type=mujoco.mjtSensor.mjSENS_FORCE,
        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=EE_FRAME,
    )
    spec.add_sensor(
        name="flange_torque", type=mujoco.mjtSensor.mjSENS_TORQUE,
        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=EE_FRAME,
    )
    limits = {"panda_joint5": 12.0, "panda_joint6": 12.0, "panda_joint7": 12.0}
    for name in PANDA_JOINTS:
        tau_max = limits.get(name, 87.0)
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[1.0] + [0.0] * 9, ctrllimited=True, ctrlrange=[-tau_max, tau_max],
        )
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
    for i, name in enumerate(PANDA_JOINTS):
        actuator = mj_model.actuator(name)
        if not np.isclose(actuator.ctrlrange[1], limits.tau_max[i]):
            msg = f"MuJoCo motor {name} range {actuator.ctrlrange} differs from the URDF effort limit"
            raise WbcError(msg)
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
