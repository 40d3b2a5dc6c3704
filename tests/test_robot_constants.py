"""The shipped robot's constants, each pinned to the source it comes from.

Every number a controller relies on for the Panda is written here once more,
copied from its source rather than from wbc, and read back through the public
objects (the Robot, both of its models, and the limits built for it), so that
a changed constant, a unit slip or a mis-read URDF fails here by name.

Sources:

* Franka's datasheet for the Panda ("Robot and interface specifications" of
  the Franka Control Interface documentation), which libfranka encodes in
  ``include/franka/rate_limiting.h`` (``kMaxJointAcceleration``,
  ``kMaxTorqueRate``, ``kMaxJointVelocity``, each minus its 1e-3 margin
  ``kLimitEps``): joint acceleration, torque-rate and velocity limits, the
  1 kHz control rate.
* example-robot-data's ``panda_description/urdf/panda.urdf``, the model wbc
  loads: each joint's ``<limit effort velocity lower upper>``. Its efforts
  (87 N·m on joints 1-4, 12 N·m on 5-7) and ranges are also the datasheet's.
* The course lab (day 6, the impedance exercise): its ``Q_HOME`` start and its
  ``KQ_DAMP`` joint damping.
* MuJoCo Menagerie's ``franka_emika_panda/panda.xml``: the joint armature,
  ``<joint armature="0.1">`` in its ``panda`` default class.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.limits import JointPositionLimit, JointVelocityLimit, TorqueLimit, default_limits
from wbc.robots import panda

# --- Franka's datasheet / libfranka rate_limiting.h ---------------------------------
#: Joint acceleration limits [rad/s²] (libfranka ``kMaxJointAcceleration``).
DATASHEET_ACCELERATION = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
#: Torque-rate limit of every joint [N·m/s] (libfranka ``kMaxTorqueRate``).
DATASHEET_TORQUE_RATE = [1000.0] * 7
#: Joint velocity limits [rad/s] (libfranka ``kMaxJointVelocity``).
DATASHEET_VELOCITY = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
#: Control period of the Franka Control Interface, 1 kHz [s] (libfranka ``kDeltaT``).
DATASHEET_PERIOD = 1e-3

# --- example-robot-data panda.urdf, <limit> of panda_joint1..7 ----------------------
#: ``effort`` [N·m].
URDF_EFFORT = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
#: ``velocity`` [rad/s].
URDF_VELOCITY = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
#: ``lower`` and ``upper`` [rad].
URDF_LOWER = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
URDF_UPPER = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]

# --- the course lab (day 6) ---------------------------------------------------------
#: ``Q_HOME`` [rad].
LAB_HOME = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
#: ``KQ_DAMP`` [N·m·s/rad].
LAB_JOINT_DAMPING = [5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0]

# --- MuJoCo Menagerie franka_emika_panda/panda.xml ----------------------------------
#: ``<joint armature>`` of the ``panda`` class [kg·m²].
MENAGERIE_ARMATURE = 0.1

#: Every constant is an exact decimal copied from its source: compared to 1e-12.
EXACT = 1e-12


def same(actual, expected, what):
    np.testing.assert_allclose(np.asarray(actual, dtype=float), expected, rtol=0, atol=EXACT, err_msg=what)


@pytest.fixture(scope="module")
def shipped():
    """The Panda as ``wbc.robots.panda()`` ships it (default period and armature)."""
    return panda()


def test_acceleration_limits_are_the_datasheet(shipped):
    same(shipped.acceleration_limits, DATASHEET_ACCELERATION, "robot.acceleration_limits vs Franka's datasheet")


def test_torque_rate_limit_is_the_datasheet(shipped):
    same(shipped.torque_rate_limit, DATASHEET_TORQUE_RATE, "robot.torque_rate_limit vs Franka's datasheet")


def test_velocity_limits_are_the_urdf_and_the_datasheet(shipped):
    same(shipped.limits.v_max, URDF_VELOCITY, "robot.limits.v_max vs panda.urdf <limit velocity>")
    same(URDF_VELOCITY, DATASHEET_VELOCITY, "the URDF's velocities vs Franka's datasheet")


def test_torque_limits_are_the_urdf_in_both_models(shipped):
    same(shipped.limits.tau_max, URDF_EFFORT, "robot.limits.tau_max vs panda.urdf <limit effort>")
    same(shipped.pin_model.effortLimit, URDF_EFFORT, "Pinocchio's effortLimit vs panda.urdf")
    for i, name in enumerate(shipped.joint_names):
        same(shipped.mj_model.actuator(name).ctrlrange, [-URDF_EFFORT[i], URDF_EFFORT[i]],
             f"MuJoCo motor {name} ctrlrange vs panda.urdf")


def test_joint_ranges_are_the_urdf(shipped):
    same(shipped.limits.q_lower, URDF_LOWER, "robot.limits.q_lower vs panda.urdf <limit lower>")
    same(shipped.limits.q_upper, URDF_UPPER, "robot.limits.q_upper vs panda.urdf <limit upper>")
    for i, name in enumerate(shipped.joint_names):
        same(shipped.mj_model.joint(name).range, [URDF_LOWER[i], URDF_UPPER[i]], f"MuJoCo {name} range vs panda.urdf")


def test_home_and_joint_damping_are_the_labs(shipped):
    same(shipped.home, LAB_HOME, "robot.home vs the lab's Q_HOME")
    same(shipped.joint_damping, LAB_JOINT_DAMPING, "robot.joint_damping vs the lab's KQ_DAMP")


def test_armature_is_menageries_in_both_models(shipped):
    same(shipped.pin_model.armature, [MENAGERIE_ARMATURE] * 7, "Pinocchio armature vs Menagerie's panda.xml")
    dofs = [shipped.mj_model.joint(name).dofadr[0] for name in shipped.joint_names]
    same(shipped.mj_model.dof_armature[dofs], [MENAGERIE_ARMATURE] * 7, "MuJoCo armature vs Menagerie's panda.xml")


def test_control_period_is_the_fci_rate(shipped):
    assert shipped.dt == DATASHEET_PERIOD, f"robot.dt = {shipped.dt} s, the FCI runs at 1 kHz"
    assert shipped.mj_model.opt.timestep == DATASHEET_PERIOD, "the simulation steps at the control period"


def test_the_default_limits_use_these_constants(shipped):
    """What the controller actually enforces: the limits built for the robot read the same numbers."""
    limits = {type(limit): limit for limit in default_limits(shipped)}
    torque, position, velocity = limits[TorqueLimit], limits[JointPositionLimit], limits[JointVelocityLimit]
    same(torque.tau_max, URDF_EFFORT, "TorqueLimit.tau_max")
    same(torque.rate, DATASHEET_TORQUE_RATE, "TorqueLimit.rate")
    same(position.a_max, DATASHEET_ACCELERATION, "JointPositionLimit.a_max (the viability deceleration)")
    same(position.torque_rate, DATASHEET_TORQUE_RATE, "JointPositionLimit.torque_rate")
    same(velocity.v_max, URDF_VELOCITY, "JointVelocityLimit.v_max")
    same(velocity.deceleration, DATASHEET_ACCELERATION, "JointVelocityLimit.deceleration")
    same(velocity.torque_rate, DATASHEET_TORQUE_RATE, "JointVelocityLimit.torque_rate")
