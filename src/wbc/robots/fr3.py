"""The Franka Research 3 (FR3) with its hand, from the MuJoCo Menagerie MJCF shipped in ``assets/fr3``.

One source of truth: ``assets/fr3/fr3.xml`` is the model the protocol
simulator (``franka-sim``, through ``$FR3_MJCF``) runs, the model Pinocchio
reads (``buildModelFromMJCF``: the same inertias and armature) and the base of
the MuJoCo scene (:func:`fr3_spec` adds motors, a floor, the flange site and
its sensors). The hand is rigid (fingers welded open), so both models have the
seven arm joints. The MJCF keeps the Menagerie's joint damping and Coulomb
friction: MuJoCo simulates them, as the protocol simulator does; the
controller's model (Pinocchio) has neither, as a real arm's controller has not.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import scalar
from wbc.exceptions import WbcError
from wbc.robot import JointLimits, Robot

#: Folder of the shipped FR3 model (MJCF, collision meshes, licence).
FR3_ASSETS = Path(__file__).resolve().parent / "assets" / "fr3"

#: Names of the seven arm joints, base to wrist (the MJCF's).
FR3_JOINTS = tuple(f"fr3_joint{i}" for i in range(1, 8))

#: End-effector frame: the flange, 0.107 m along link 7's z axis (Franka's ``link8``).
FR3_EE_FRAME = "attachment_site"

#: Body the push acts on (the hand).
FR3_PUSH_BODY = "hand"

#: Flange offset from link 7 along its z axis [m] (FR3 datasheet, ``fr3_joint8``).
FLANGE_OFFSET = 0.107

#: Franka's ready pose, the FR3's home [rad] (0, -π/4, 0, -3π/4, 0, π/2, π/4).
FR3_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

#: Joint ranges from the FR3 datasheet [rad] (the MJCF's ranges).
FR3_Q_LOWER = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
FR3_Q_UPPER = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])

#: Joint velocity limits from the FR3 datasheet [rad/s].
FR3_VELOCITY_LIMITS = np.array([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26])

#: Joint torque limits from the FR3 datasheet [N·m].
FR3_TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])

#: Torque-rate limit of the FR3 (datasheet; the robot's ``controller_torque_discontinuity`` reflex) [N·m/s].
FR3_TORQUE_RATE = 1000.0

#: Joint acceleration limits from the FR3 datasheet [rad/s²].
FR3_ACCELERATION_LIMITS = np.full(7, 10.0)

#: Control period of the FR3's FCI (1 kHz) [s].
FR3_TIMESTEP = 0.001

#: Joint damping the tasks, baselines and brake use by default on the FR3: the
#: course lab's, as on the Panda (a control gain, not the plant's friction) [N·m·s/rad].
FR3_JOINT_DAMPING = np.array([5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0])

#: A circle inside the FR3's workspace, reachable from :data:`FR3_HOME`: the
#: lab's (centre [m], radius [m], laps per second [Hz]); the FR3's reach is the Panda's.
FR3_CIRCLE = ((0.4, 0.0, 0.5), 0.10, 0.25)


def fr3_mjcf() -> Path:
    """Return the path of the shipped FR3 MJCF (the file ``$FR3_MJCF`` gives the simulator).

    Raises:
        WbcError: The file is missing (a broken installation).
    """
    path = FR3_ASSETS / "fr3.xml"
    if not path.is_file():
        msg = f"the FR3 model {path} is missing; reinstall wbc"
        raise WbcError(msg)
    return path


def _pinocchio_model() -> pin.Model:
    model = pin.buildModelFromMJCF(str(fr3_mjcf()))
    names = [model.names[i] for i in range(1, model.njoints)]
    if tuple(names) != FR3_JOINTS:
        msg = f"the FR3 MJCF's joints are {names}, expected {list(FR3_JOINTS)}"
        raise WbcError(msg)
    model.damping[:] = 0.0  # the controller's model: rigid bodies and rotor inertia only
    model.friction[:] = 0.0
    link7 = model.getJointId("fr3_joint7")
    model.addFrame(
        pin.Frame(
            FR3_EE_FRAME, link7, model.frames[model.getFrameId("fr3_link7")].parentFrame,
            pin.SE3(np.eye(3), np.array([0.0, 0.0, FLANGE_OFFSET])), pin.FrameType.OP_FRAME,
        )
    )
    return model


def fr3_spec(timestep: float = FR3_TIMESTEP) -> mujoco.MjSpec:
    """Build the torque-driven MuJoCo scene of the FR3 as an editable spec.

    The scene is the shipped MJCF (its inertias, armature, joint damping and
    Coulomb friction unchanged) on a floor, with a light, a camera, one motor
    per joint (named as the joint, limited to the datasheet's torques), the
    site ``attachment_site`` at the flange and a force and a torque sensor
    there (``flange_force``, ``flange_torque``, site frame).

    Args:
        timestep: Simulation step [s].
    """
    spec = mujoco.MjSpec.from_file(str(fr3_mjcf()))
    spec.modelname = "fr3"
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05],
        rgba=[0.78, 0.8, 0.83, 1.0], contype=1, conaffinity=1,
    )
    world.add_light(name="key", pos=[0.8, -0.8, 2.5], dir=[-0.3, 0.3, -1.0])
    world.add_camera(name="front", pos=[1.45, -1.05, 1.05], xyaxes=[0.6, 0.8, 0.0, -0.3, 0.22, 0.93])
    flange = spec.body("fr3_link7")
    flange.add_site(name=FR3_EE_FRAME, pos=[0.0, 0.0, FLANGE_OFFSET], size=[0.005, 0.005, 0.005])
    sensors = ((mujoco.mjtSensor.mjSENS_FORCE, "flange_force"), (mujoco.mjtSensor.mjSENS_TORQUE, "flange_torque"))
    for kind, name in sensors:
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FR3_EE_FRAME)
    for name, tau_max in zip(FR3_JOINTS, FR3_TORQUE_LIMITS, strict=True):
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[1.0] + [0.0] * 9, ctrllimited=True, ctrlrange=[-tau_max, tau_max],
        )
    return spec


def fr3(timestep: float = FR3_TIMESTEP, spec: mujoco.MjSpec | None = None) -> Robot:
    """Return the FR3 with its Pinocchio and MuJoCo models.

    Args:
        timestep: Simulation and control period [s]; the FCI's is 1 ms.
        spec: A scene built on :func:`fr3_spec`, or ``None`` for the default scene.

    Returns:
        The robot, with the datasheet's joint ranges, velocity and torque
        limits (:data:`FR3_Q_LOWER`, :data:`FR3_VELOCITY_LIMITS`,
        :data:`FR3_TORQUE_LIMITS`), acceleration and torque-rate limits
        (:data:`FR3_ACCELERATION_LIMITS`, :data:`FR3_TORQUE_RATE`), the lab's
        joint damping (:data:`FR3_JOINT_DAMPING`), :data:`FR3_HOME`, and
        ``timestep`` as its control period.

    Raises:
        WbcError: The MJCF's joint ranges or motor ranges differ from the datasheet's.
    """
    timestep = scalar("timestep", timestep, minimum=0.0, strict_minimum=True, maximum=0.1)
    if spec is None:
        spec = fr3_spec(timestep)
    mj_model = spec.compile()
    pin_model = _pinocchio_model()
    limits = JointLimits(
        q_lower=FR3_Q_LOWER.copy(), q_upper=FR3_Q_UPPER.copy(),
        v_max=FR3_VELOCITY_LIMITS.copy(), tau_max=FR3_TORQUE_LIMITS.copy(),
    )
    ranges = (pin_model.lowerPositionLimit, pin_model.upperPositionLimit)
    if not (np.allclose(ranges[0], FR3_Q_LOWER) and np.allclose(ranges[1], FR3_Q_UPPER)):
        msg = "the FR3 MJCF's joint ranges differ from the datasheet's"
        raise WbcError(msg)
    for i, name in enumerate(FR3_JOINTS):
        if not np.isclose(mj_model.actuator(name).ctrlrange[1], FR3_TORQUE_LIMITS[i]):
            msg = f"MuJoCo motor {name} range {mj_model.actuator(name).ctrlrange} differs from the datasheet's torque"
            raise WbcError(msg)
    return Robot(
        name="fr3",
        pin_model=pin_model,
        mj_model=mj_model,
        joint_names=FR3_JOINTS,
        limits=limits,
        home=FR3_HOME.copy(),
        ee_frame=FR3_EE_FRAME,
        push_body=FR3_PUSH_BODY,
        joint_damping=FR3_JOINT_DAMPING.copy(),
        acceleration_limits=FR3_ACCELERATION_LIMITS.copy(),
        torque_rate_limit=np.full(len(FR3_JOINTS), FR3_TORQUE_RATE),
        dt=timestep,
    )
