"""The MuJoCo side of an arm's plant: the scene (floor, light, camera, flange sensors) and the motors."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from wbc.exceptions import WbcError
from wbc.robot import JointLimits

if TYPE_CHECKING:
    from collections.abc import Sequence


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
