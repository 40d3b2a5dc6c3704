"""Input checks (``wbc._validation``) and the :class:`wbc.gains.Gains` value object.

Every refusal is a :class:`wbc.TaskDefinitionError` (also a ``ValueError``)
whose message starts with the parameter's name.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc import FrameNotFound, SolverNotAvailable, TaskDefinitionError, WbcError
from wbc._validation import nonnegative_vector, readonly, scalar, vector
from wbc.baselines import ClosedFormOSC, JTImpedance
from wbc.baselines.hybrid import ClosedFormHybrid
from wbc.baselines.mink_ik import MinkIKPD
from wbc.gains import Gains
from wbc.ik import solve_position_ik
from wbc.limits import JointPositionLimit, JointVelocityLimit, TorqueLimit
from wbc.qp_controller import QPController
from wbc.stack import Stack, stack_of
from wbc.apps.scenario import Push, Scenario
from wbc.apps.sim import MujocoSim
from wbc.stacks import impedance_controller, osc_controller
from wbc.tasks import (
    HybridForceTask,
    ImpedanceTask,
    JointDampingTask,
    OSCTask,
    PostureTask,
    critical_damping,
)
from wbc.trajectory import Circle, Fixed

NAN, INF = float("nan"), float("inf")


def refused(name):
    """Expect a TaskDefinitionError whose message starts with ``name``."""
    return pytest.raises(TaskDefinitionError, match=rf"^{name} ")


def test_task_definition_error_is_a_value_error_and_a_wbc_error():
    assert issubclass(TaskDefinitionError, ValueError)
    assert issubclass(TaskDefinitionError, WbcError)


# --- vector --------------------------------------------------------------------


def test_vector_returns_a_new_float_array():
    source = [1, 2, 3]
    out = vector("target", source, 3)
    assert out.dtype == np.float64
    assert out.shape == (3,)
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0])
    array = np.arange(3.0)
    assert vector("target", array, 3) is not array, "must copy: callers may keep the argument"
    assert vector("target", np.arange(5.0)).shape == (5,), "size=None accepts any length"


@pytest.mark.parametrize(
    "value",
    [
        [1.0, 2.0],
        [1.0, 2.0, 3.0, 4.0],
        np.zeros((3, 1)),
        np.zeros((1, 3)),
        1.0,
        [],
        [1.0, NAN, 3.0],
        [1.0, 2.0, INF],
        [-INF, 0.0, 0.0],
        ["a", "b", "c"],
        "abc",
        None,
        [[1.0], [2.0, 3.0]],
        {"x": 1},
    ],
)
def test_vector_refuses(value):
    with refused("target"):
        vector("target", value, 3)


def test_vector_messages_say_what_was_expected():
    with pytest.raises(TaskDefinitionError, match=r"shape \(3,\), got shape \(2,\)"):
        vector("target", [1.0, 2.0], 3)
    with pytest.raises(TaskDefinitionError, match="finite"):
        vector("target", [1.0, NAN, 3.0], 3)


def test_vector_message_stays_short_for_huge_input():
    with pytest.raises(TaskDefinitionError) as info:
        vector("target", [NAN] * 10_000, 10_000)
    assert len(str(info.value)) < 200


# --- scalar --------------------------------------------------------------------


def test_scalar_accepts_numbers_within_bounds():
    assert scalar("dt", 1) == 1.0
    assert isinstance(scalar("dt", np.float32(0.5)), float)
    assert scalar("dt", 0.0, minimum=0.0) == 0.0
    assert scalar("dt", 0.1, maximum=0.1) == pytest.approx(0.1, abs=0)


@pytest.mark.parametrize(
    ("value", "bounds"),
    [
        (NAN, {}),
        (INF, {}),
        (-INF, {}),
        (True, {}),
        (False, {}),
        (None, {}),
        ("fast", {}),
        ([1.0], {}),
        (-1e-12, {"minimum": 0.0}),
        (0.0, {"minimum": 0.0, "strict_minimum": True}),
        (-5.0, {"minimum": 0.0, "strict_minimum": True}),
        (0.2, {"maximum": 0.1}),
        (INF, {"minimum": 0.0}),
    ],
)
def test_scalar_refuses(value, bounds):
    with refused("timestep"):
        scalar("timestep", value, **bounds)


def test_scalar_messages_give_the_bound():
    with pytest.raises(TaskDefinitionError, match=r"> 0, got 0"):
        scalar("timestep", 0.0, minimum=0.0, strict_minimum=True)
    with pytest.raises(TaskDefinitionError, match=r">= 0, got -1"):
        scalar("timestep", -1.0, minimum=0.0)
    with pytest.raises(TaskDefinitionError, match=r"<= 0.1, got 0.2"):
        scalar("timestep", 0.2, maximum=0.1)


# --- nonnegative_vector --------------------------------------------------------


def test_nonnegative_vector_broadcasts_scalars():
    np.testing.assert_array_equal(nonnegative_vector("kq", 2.0, 7), np.full(7, 2.0))
    np.testing.assert_array_equal(nonnegative_vector("kq", np.float64(0.0), 3), np.zeros(3))
    np.testing.assert_array_equal(nonnegative_vector("kq", [0.0, 1.0, 2.0], 3), [0.0, 1.0, 2.0])


@pytest.mark.parametrize(
    "value",
    [-1.0, NAN, INF, True, [1.0, -1.0, 1.0], [1.0, 1.0], [1.0, NAN, 1.0], [INF, 1.0, 1.0], np.ones((3, 3)), "x"],
)
def test_nonnegative_vector_refuses(value):
    with refused("kq"):
        nonnegative_vector("kq", value, 3)


def test_readonly():
    array = np.zeros(3)
    assert readonly(array) is array
    with pytest.raises(ValueError, match="read-only"):
        array[0] = 1.0


# --- Gains ---------------------------------------------------------------------


def test_gains_broadcast_and_are_read_only():
    gains = Gains(100.0, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(gains.stiffness, [100.0] * 3)
    np.testing.assert_array_equal(gains.damping, [1.0, 2.0, 3.0])
    assert Gains(1.0, 1.0, size=6).stiffness.shape == (6,)
    with pytest.raises(ValueError, match="read-only"):
        gains.stiffness[0] = 0.0
    with pytest.raises(AttributeError):
        gains.stiffness = np.ones(3)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("stiffness", "damping", "name"),
    [
        (-1.0, 1.0, "stiffness"),
        ([1.0, -1.0, 1.0], 1.0, "stiffness"),
        (NAN, 1.0, "stiffness"),
        (INF, 1.0, "stiffness"),
        ([1.0, 1.0], 1.0, "stiffness"),
        (np.ones((3, 1)), 1.0, "stiffness"),
        (True, 1.0, "stiffness"),
        (1.0, -1.0, "damping"),
        (1.0, [1.0, NAN, 1.0], "damping"),
        (1.0, INF, "damping"),
        (1.0, [1.0] * 4, "damping"),
        (1.0, False, "damping"),
    ],
)
def test_gains_refuse(stiffness, damping, name):
    with refused(name):
        Gains(stiffness, damping)


@pytest.mark.parametrize(
    ("stiffness", "mass"),
    [(1500.0, 1.0), (400.0, 2.5), ([100.0, 400.0, 900.0], [1.0, 4.0, 0.25]), (0.0, 3.0), (50.0, 0.0)],
)
def test_critically_damped_is_two_sqrt_k_m(stiffness, mass):
    gains = Gains.critically_damped(stiffness, mass)
    K = np.broadcast_to(np.asarray(stiffness, dtype=float), (3,))
    m = np.broadcast_to(np.asarray(mass, dtype=float), (3,))
    np.testing.assert_allclose(gains.stiffness, K, rtol=0, atol=0, err_msg="stiffness is kept as given")
    np.testing.assert_allclose(gains.damping, 2.0 * np.sqrt(K * m), rtol=1e-15, atol=0, err_msg="D = 2 sqrt(K m)")


def test_critically_damped_default_is_the_labs_rule():
    gains = Gains.critically_damped(1500.0)
    np.testing.assert_allclose(gains.damping, [2.0 * math.sqrt(1500.0)] * 3, rtol=1e-15, err_msg="Kd = 2 sqrt(Kp)")


def test_critically_damped_gives_a_damping_ratio_of_one():
    """For m x'' + D x' + K x = 0 the discriminant D² - 4 K m vanishes."""
    K, m = 730.0, 3.7
    D = float(Gains.critically_damped(K, m, size=1).damping[0])
    assert D**2 - 4.0 * K * m == pytest.approx(0.0, abs=1e-9 * K * m)


def test_critically_damped_size():
    gains = Gains.critically_damped([1.0, 4.0, 9.0, 16.0, 25.0, 36.0], 1.0, size=6)
    np.testing.assert_allclose(gains.damping, [2.0, 4.0, 6.0, 8.0, 10.0, 12.0], rtol=1e-15)


@pytest.mark.parametrize(
    ("stiffness", "mass", "name"),
    [(-1.0, 1.0, "stiffness"), (NAN, 1.0, "stiffness"), (1.0, -1.0, "mass"), (1.0, [1.0, 1.0], "mass"),
     (1.0, INF, "mass"), (1.0, True, "mass")],
)
def test_critically_damped_refuses(stiffness, mass, name):
    with refused(name):
        Gains.critically_damped(stiffness, mass)


def test_with_damping_ratio():
    gains = Gains.with_damping_ratio([100.0, 400.0, 900.0], 0.7, mass=2.0)
    np.testing.assert_allclose(gains.damping, 2.0 * 0.7 * np.sqrt(np.array([100.0, 400.0, 900.0]) * 2.0), rtol=1e-15)
    for ratio in (-0.1, NAN, INF, 10.5, True):
        with refused("damping_ratio"):
            Gains.with_damping_ratio(100.0, ratio)


# --- the library's edges: every public constructor and setter -------------------
#
# Each case builds or calls one public entry point with one bad argument and
# checks the error class and that the message names the parameter and shows
# the value received (or, for frames and bodies, lists the valid names).


CIRCLE = Circle()
NOT_A_ROTATION = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]

# (id, call(robot), message regex). The regex starts at the message's start.
EDGES = [
    # states
    ("compute_state q shape", lambda r: r.compute_state(np.zeros(6), np.zeros(7)),
     r"q must have shape \(7,\), got shape \(6,\)"),
    ("compute_state q nan", lambda r: r.compute_state(np.full(7, NAN), np.zeros(7)), r"q must be finite, got .*nan"),
    ("compute_state v inf", lambda r: r.compute_state(r.home, np.full(7, INF)), r"v must be finite, got .*inf"),
    ("compute_state v 2-D", lambda r: r.compute_state(r.home, np.zeros((7, 1))),
     r"v must have shape \(7,\), got shape \(7, 1\)"),
    ("compute_state q complex", lambda r: r.compute_state(r.home + 1j, np.zeros(7)), r"q must be a real vector, got complex"),
    ("check_state q strings", lambda r: r.check_state(["a"] * 7, np.zeros(7)), r"q must be a numeric vector, got \['a'"),
    # targets
    ("set_target position nan", lambda r: ImpedanceTask(r).set_target([0.4, NAN, 0.5]),
     r"position must be finite, got \[0.4, nan, 0.5\]"),
    ("set_target velocity shape", lambda r: OSCTask(r).set_target([0.4, 0.0, 0.5], velocity=[0.0, 0.0]),
     r"velocity must have shape \(3,\), got shape \(2,\)"),
    ("set_target acceleration inf", lambda r: OSCTask(r).set_target([0.4, 0.0, 0.5], acceleration=[INF, 0, 0]),
     r"acceleration must be finite, got \[inf, 0, 0\]"),
    ("set_orientation_target", lambda r: OSCTask(r).set_orientation_target(NOT_A_ROTATION),
     r"rotation must be a rotation matrix .*got \[\[1.0, 0.0, 0.0\], \[0.0, 2.0"),
    ("posture target shape", lambda r: PostureTask(r, target=np.zeros(6)), r"target must have shape \(7,\), got shape \(6,\)"),
    ("posture set_target nan", lambda r: PostureTask(r).set_target(np.full(7, NAN)), r"target must be finite, got array\(\[nan"),
    ("hybrid force target negative", lambda r: HybridForceTask(r).set_force_target(-5.0),
     r"force target must be >= 0 on linear force axes .*got \[-5.0\]"),
    ("hybrid force target shape", lambda r: HybridForceTask(r).set_force_target([1.0, 2.0]),
     r"force target must have shape \(1,\), got shape \(2,\)"),
    ("hybrid measured wrench nan", lambda r: HybridForceTask(r).set_measured_wrench([0, 0, NAN, 0, 0, 0]),
     r"measured wrench must be finite, got \[0, 0, nan"),
    ("closed-form hybrid force target", lambda r: ClosedFormHybrid(r, CIRCLE).set_force_target([INF]),
     r"force target must be finite, got \[inf\]"),
    ("closed-form hybrid wrench shape", lambda r: ClosedFormHybrid(r, CIRCLE).set_measured_wrench(np.zeros(3)),
     r"measured wrench must have shape \(6,\), got shape \(3,\)"),
    ("Fixed nan", lambda r: Fixed([NAN, 0.0, 0.5]), r"position must be finite, got \[nan, 0.0, 0.5\]"),
    ("Circle center inf", lambda r: Circle(center=[0.4, INF, 0.5]), r"center must be finite, got \[0.4, inf, 0.5\]"),
    ("Circle radius negative", lambda r: Circle(radius=-0.1), r"radius must be >= 0, got -0.1"),
    ("Circle frequency nan", lambda r: Circle(frequency_hz=NAN), r"frequency_hz must be finite, got nan"),
    ("task reference not callable", lambda r: ImpedanceTask(r, reference=[0.4, 0.0, 0.5]),
     r"reference must be a reference callable as reference\(t\) .*got \[0.4, 0.0, 0.5\]"),
    ("JT reference None", lambda r: JTImpedance(r, None), r"reference must be a reference callable .*got None"),
    ("OSC reference number", lambda r: ClosedFormOSC(r, 3.0), r"reference must be a reference callable .*got 3.0"),
    ("mink reference", lambda r: MinkIKPD(r, "circle"), r"reference must be a reference callable .*got 'circle'"),
    # gains and weights
    ("Gains size", lambda r: Gains(1.0, 1.0, size=0), r"size must be an integer >= 1, got 0"),
    ("task weight nan", lambda r: Stack(r).add(OSCTask(r), weight=NAN), r"weight must be finite, got nan"),
    ("task weight zero", lambda r: Stack(r).add(ImpedanceTask(r), weight=0.0), r"weight must be > 0, got 0"),
    ("task priority negative", lambda r: Stack(r).add(PostureTask(r), priority=-1),
     r"priority must be a non-negative integer, got -1"),
    ("task priority float", lambda r: Stack(r).add(OSCTask(r), priority=0.5),
     r"priority must be a non-negative integer, got 0.5"),
    ("impedance stiffness negative", lambda r: ImpedanceTask(r, -1500.0),
     r"stiffness must be >= 0 in every entry, got \[-1500.0, -1500.0, -1500.0\]"),
    ("impedance stiffness 6 axes", lambda r: ImpedanceTask(r, [1500.0] * 6),
     r"stiffness must have shape \(3,\), got shape \(6,\)"),
    ("impedance orientation stiffness", lambda r: ImpedanceTask(r, orientation_stiffness=[1.0, 1.0]),
     r"orientation_stiffness must have shape \(3,\), got shape \(2,\)"),
    ("impedance orientation damping alone", lambda r: ImpedanceTask(r, orientation_damping=1.0),
     r"orientation_damping needs orientation_stiffness"),
    ("task stiffness setter", lambda r: OSCTask(r).set_stiffness([1.0, 2.0]),
     r"stiffness must be a scalar or shape \(3,\), got shape \(2,\)"),
    ("task stiffness attribute", lambda r: setattr(ImpedanceTask(r), "stiffness", -1.0),
     r"stiffness must be >= 0 in every entry, got \[-1.0"),
    ("posture damping setter", lambda r: PostureTask(r).set_damping([NAN] * 7), r"damping must be finite"),
    ("impedance joint damping nan", lambda r: ImpedanceTask(r, joint_damping=[1.0] * 6 + [NAN]),
     r"joint_damping must be finite, got \[1.0, .*nan\]"),
    ("osc stiffness negative", lambda r: OSCTask(r, [100.0, -1.0, 100.0]),
     r"stiffness must be >= 0 in every entry, got \[100.0, -1.0, 100.0\]"),
    ("osc stiffness inf", lambda r: OSCTask(r, INF), r"stiffness must be finite, got inf"),
    ("osc damping ratio high", lambda r: OSCTask(r, damping_ratio=12.0), r"damping_ratio must be <= 10, got 12"),
    ("osc damping ratio negative", lambda r: OSCTask(r, damping_ratio=-0.5), r"damping_ratio must be >= 0, got -0.5"),
    ("osc damping ratio nan", lambda r: OSCTask(r, damping_ratio=NAN), r"damping_ratio must be finite, got nan"),
    ("osc damping shape", lambda r: OSCTask(r, damping=[1.0, 1.0]), r"damping must have shape \(3,\), got shape \(2,\)"),
    ("osc orientation stiffness", lambda r: OSCTask(r, orientation_stiffness=-1.0),
     r"orientation_stiffness must be >= 0 in every entry, got \[-1.0"),
    ("critical_damping ratio", lambda r: critical_damping(np.eye(3), np.ones(3), 10.5), r"ratio must be <= 10, got 10.5"),
    ("critical_damping ratio nan", lambda r: critical_damping(np.eye(3), np.ones(3), NAN), r"ratio must be finite, got nan"),
    ("critical_damping stiffness", lambda r: critical_damping(np.eye(3), [1.0, -2.0, 1.0]),
     r"stiffness must be >= 0 in every entry, got \[1.0, -2.0, 1.0\]"),
    ("critical_damping Lambda", lambda r: critical_damping(-np.eye(3), np.ones(3)),
     r"Lambda must be symmetric positive definite, got a \(3, 3\) matrix with lowest eigenvalue -1"),
    ("hybrid stiffness", lambda r: HybridForceTask(r, stiffness=-1.0), r"stiffness must be >= 0 in every entry, got \[-1.0"),
    ("hybrid damping ratio", lambda r: HybridForceTask(r, damping_ratio=11.0), r"damping_ratio must be <= 10, got 11"),
    ("hybrid force_kp", lambda r: HybridForceTask(r, force_kp=-1.0), r"force_kp must be >= 0, got -1"),
    ("hybrid axes", lambda r: HybridForceTask(r, axes=(1, 0, 0, 0, 0, 0)), r"axes must be 6 booleans .*got \(1, 0, 0"),
    ("hybrid task_rotation", lambda r: HybridForceTask(r, task_rotation=NOT_A_ROTATION),
     r"task_rotation must be a rotation matrix .*got \[\[1.0, 0.0, 0.0\], \[0.0, 2.0"),
    ("posture stiffness", lambda r: PostureTask(r, stiffness=-10.0), r"stiffness must be >= 0 in every entry, got \[-10.0"),
    ("joint damping nan", lambda r: JointDampingTask(r, NAN), r"damping must be finite, got nan"),
    ("JT kp negative", lambda r: JTImpedance(r, CIRCLE, stiffness=-1.0), r"stiffness must be >= 0 in every entry, got \[-1.0"),
    ("JT kd nan", lambda r: JTImpedance(r, CIRCLE, damping=[NAN, 1.0, 1.0]), r"damping must be finite, got \[nan, 1.0, 1.0\]"),
    ("JT kq shape", lambda r: JTImpedance(r, CIRCLE, joint_damping=[1.0] * 3), r"joint_damping must have shape \(7,\), got shape \(3,\)"),
    ("closed-form OSC damping ratio", lambda r: ClosedFormOSC(r, CIRCLE, damping_ratio=-1.0),
     r"damping_ratio must be >= 0, got -1"),
    ("closed-form OSC posture", lambda r: ClosedFormOSC(r, CIRCLE, posture=np.zeros(3)),
     r"posture must have shape \(7,\), got shape \(3,\)"),
    ("closed-form hybrid task_rotation", lambda r: ClosedFormHybrid(r, CIRCLE, task_rotation=NOT_A_ROTATION),
     r"task_rotation must be a rotation matrix .*got \[\[1.0, 0.0, 0.0\], \[0.0, 2.0"),
    ("closed-form hybrid orientation_target", lambda r: ClosedFormHybrid(r, CIRCLE, orientation_target=np.eye(2)),
     r"orientation_target must be a finite \(3, 3\) rotation matrix, got array"),
    ("closed-form hybrid damping ratio", lambda r: ClosedFormHybrid(r, CIRCLE, damping_ratio=INF),
     r"damping_ratio must be finite, got inf"),
    ("mink joint stiffness", lambda r: MinkIKPD(r, CIRCLE, joint_stiffness=-1.0),
     r"joint_stiffness must be >= 0 in every entry, got \[-1.0"),
    ("mink dt", lambda r: MinkIKPD(r, CIRCLE, dt=0.0), r"dt must be > 0, got 0"),
    # limits and the QP controller
    ("TorqueLimit negative", lambda r: TorqueLimit(r, tau_max=-1.0), r"tau_max must be >= 0 in every entry, got \[-1.0"),
    ("TorqueLimit shape", lambda r: TorqueLimit(r, tau_max=[1.0, 2.0]), r"tau_max must have shape \(7,\), got shape \(2,\)"),
    ("JointVelocityLimit nan", lambda r: JointVelocityLimit(r, v_max=NAN), r"v_max must be finite, got nan"),
    ("JointPositionLimit a_max", lambda r: JointPositionLimit(r, a_max=-1.0), r"a_max must be >= 0 in every entry"),
    ("JointPositionLimit margin", lambda r: JointPositionLimit(r, margin=-0.1), r"margin must be >= 0, got -0.1"),
    ("QPController dt", lambda r: QPController(stack_of(r, [OSCTask(r, reference=CIRCLE)]), dt=-0.001),
     r"dt must be > 0, got -0.001"),
    ("QPController safe damping",
     lambda r: QPController(stack_of(r, [OSCTask(r, reference=CIRCLE)]), safe_damping=-1.0),
     r"safe_damping must be >= 0 in every entry, got \[-1.0"),
    ("stack kp negative", lambda r: impedance_controller(r, CIRCLE, stiffness=-1500.0),
     r"stiffness must be >= 0 in every entry, got \[-1500.0"),
    ("osc stack kp nan", lambda r: osc_controller(r, CIRCLE, stiffness=NAN), r"stiffness must be finite, got nan"),
    ("stack posture stiffness negative", lambda r: impedance_controller(r, CIRCLE, posture_stiffness=-10.0),
     r"posture_stiffness must be >= 0 in every entry, got \[-10.0"),
    ("stack posture stiffness shape", lambda r: impedance_controller(r, CIRCLE, posture_stiffness=[1.0, 2.0]),
     r"posture_stiffness must have shape \(7,\), got shape \(2,\)"),
    ("osc stack posture stiffness nan", lambda r: osc_controller(r, CIRCLE, posture_stiffness=NAN),
     r"stiffness must be finite, got nan"),
    ("JTImpedance posture stiffness", lambda r: JTImpedance(r, CIRCLE, posture_stiffness=-1.0),
     r"posture_stiffness must be >= 0 in every entry"),
    # scenario, push, simulation, IK
    ("Push force shape", lambda r: Push(force=[1.0, 2.0]), r"push force must have shape \(3,\), got shape \(2,\)"),
    ("Push force nan", lambda r: Push(force=[NAN, 0.0, 0.0]), r"push force must be finite, got \[nan, 0.0, 0.0\]"),
    ("Push start negative", lambda r: Push(start=-1.0), r"push start must be >= 0, got -1"),
    ("Push duration inf", lambda r: Push(duration=INF), r"push duration must be finite, got inf"),
    ("Push offset shape", lambda r: Push(offset=[0.0]), r"push offset must have shape \(3,\), got shape \(1,\)"),
    ("Push body", lambda r: Push(body=3), r"push body must be a MuJoCo body name .*got 3"),
    ("Scenario duration", lambda r: Scenario(duration=0.0), r"duration must be > 0, got 0"),
    ("Scenario reference", lambda r: Scenario(reference="circle"), r"reference must be a reference callable .*got 'circle'"),
    ("Scenario push", lambda r: Scenario(push=30.0), r"push must be a wbc.apps.scenario.Push, got 30.0"),
    ("Scenario q0", lambda r: Scenario(q0=[NAN] * 7), r"q0 must be finite, got \[nan"),
    ("sim q0 shape", lambda r: MujocoSim(r, np.zeros(5)), r"q0 must have shape \(7,\), got shape \(5,\)"),
    ("IK position nan", lambda r: solve_position_ik(r, [NAN, 0.0, 0.5]), r"position must be finite, got \[nan, 0.0, 0.5\]"),
    ("IK tolerance", lambda r: solve_position_ik(r, [0.4, 0.0, 0.5], tolerance=0.0), r"tolerance must be > 0, got 0"),
    ("IK iterations", lambda r: solve_position_ik(r, [0.4, 0.0, 0.5], max_iterations=0),
     r"max_iterations must be an integer >= 1, got 0"),
]


@pytest.mark.parametrize(("call", "message"), [pytest.param(c, m, id=i) for i, c, m in EDGES])
def test_edges_refuse_bad_input_with_a_message_naming_parameter_and_value(robot, call, message):
    with pytest.raises(TaskDefinitionError, match=rf"^{message}") as info:
        call(robot)
    assert isinstance(info.value, WbcError)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("make", [
    pytest.param(lambda r: impedance_controller(r, CIRCLE), id="impedance"),
    pytest.param(lambda r: osc_controller(r, CIRCLE), id="osc"),
    pytest.param(lambda r: JTImpedance(r, CIRCLE), id="jt"),
    pytest.param(lambda r: ClosedFormOSC(r, CIRCLE), id="osc-closed-form"),
])
@pytest.mark.parametrize(("args", "message"), [
    pytest.param(lambda r: (np.zeros(8), np.zeros(7), 0.0), r"q must have shape \(7,\), got shape \(8,\)", id="q shape"),
    pytest.param(lambda r: (r.home, np.zeros(6), 0.0), r"v must have shape \(7,\), got shape \(6,\)", id="v shape"),
    pytest.param(lambda r: (np.where(np.arange(7) == 3, NAN, r.home), np.zeros(7), 0.0),
                 r"q must be finite, got array\(\[.*nan", id="q nan"),
    pytest.param(lambda r: (r.home, np.full(7, -INF), 0.0), r"v must be finite, got array\(\[-inf", id="v inf"),
    pytest.param(lambda r: (list(r.home), [0.0] * 6 + [NAN], 0.0), r"v must be finite, got \[0.0, .*nan\]", id="v list nan"),
    pytest.param(lambda r: (r.home, np.zeros(7), NAN), r"t must be finite, got nan", id="t nan"),
    pytest.param(lambda r: (r.home, np.zeros(7), INF), r"t must be finite, got inf", id="t inf"),
    pytest.param(lambda r: (r.home, np.zeros(7), "now"), r"t must be a number, got 'now'", id="t string"),
    pytest.param(lambda r: (r.home, np.zeros(7), None), r"t must be a number, got None", id="t None"),
    pytest.param(lambda r: (r.home, np.zeros(7), True), r"t must be a real number, got True", id="t bool"),
])
def test_controller_call_refuses_bad_states(robot, make, args, message):
    controller = make(robot)
    with pytest.raises(TaskDefinitionError, match=rf"^{message}"):
        controller(*args(robot))
    tau = controller(robot.home, np.zeros(7), 0)  # an int time is a time
    assert np.all(np.isfinite(tau)), "a refused call must leave the controller usable"


FRAME_USERS = [
    pytest.param(lambda r: r.frame("panda_hand_tcpp"), id="Robot.frame"),
    pytest.param(lambda r: ImpedanceTask(r, frame="panda_hand_tcpp"), id="ImpedanceTask"),
    pytest.param(lambda r: OSCTask(r, frame="panda_hand_tcpp"), id="OSCTask"),
    pytest.param(lambda r: HybridForceTask(r, frame="panda_hand_tcpp"), id="HybridForceTask"),
    pytest.param(lambda r: JTImpedance(r, CIRCLE, frame="panda_hand_tcpp"), id="JTImpedance"),
    pytest.param(lambda r: ClosedFormOSC(r, CIRCLE, frame="panda_hand_tcpp"), id="ClosedFormOSC"),
    pytest.param(lambda r: ClosedFormHybrid(r, CIRCLE, frame="panda_hand_tcpp"), id="ClosedFormHybrid"),
    pytest.param(lambda r: MinkIKPD(r, CIRCLE, frame="panda_hand_tcpp"), id="MinkIKPD"),
]


@pytest.mark.parametrize("call", FRAME_USERS)
def test_unknown_frames_are_refused_with_the_available_ones(robot, call):
    with pytest.raises(FrameNotFound, match=r"^frame 'panda_hand_tcpp' not found .*available frames: ") as info:
        call(robot)
    error = info.value
    assert isinstance(error, WbcError)
    assert isinstance(error, ValueError)
    assert error.name == "panda_hand_tcpp"
    assert error.available == robot.frame_names
    for name in ("attachment_site", "panda_link7", "panda_hand"):
        assert name in str(error), f"{name} missing from the list of available frames"


def test_unknown_push_body_lists_the_bodies(robot):
    sim = MujocoSim(robot)
    with pytest.raises(TaskDefinitionError, match=r"^body 'panda_hnd' not in the MuJoCo model; bodies: ") as info:
        sim.set_push([1.0, 0.0, 0.0], "panda_hnd")
    assert "panda_hand" in str(info.value)
    assert "panda_link7" in str(info.value)
    with pytest.raises(TaskDefinitionError, match=r"^body 3 not in the MuJoCo model"):
        sim.set_push([1.0, 0.0, 0.0], 3)  # a body id is not a name


def test_unknown_solvers_are_refused_with_the_available_ones(robot):
    with pytest.raises(SolverNotAvailable, match=r"^QP solver 'gurobo' is not available; available solvers: .*daqp"):
        MinkIKPD(robot, CIRCLE, solver="gurobo")
    with pytest.raises(SolverNotAvailable, match=r"^QP solver 'gurobo' is not available; available solvers: .*proxsuite"):
        QPController(stack_of(robot, [OSCTask(robot, reference=CIRCLE)]), solver="gurobo")


@pytest.mark.parametrize("value", [[1 + 2j, 0.0, 0.0], np.array([1.0, 0.0, 0.0], dtype=complex)])
def test_vector_refuses_complex(value):
    with refused("target"):
        vector("target", value, 3)
    with refused("radius"):
        scalar("radius", 1 + 0j)


def test_valid_input_passes_the_edges(robot):
    """The checks refuse only bad input: the defaults and typical values all build and run."""
    reference = Circle()
    for controller in (impedance_controller(robot, reference), osc_controller(robot, reference),
                       JTImpedance(robot, reference), ClosedFormOSC(robot, reference)):
        tau = controller(robot.home, np.zeros(7), 0.25)
        assert tau.shape == (7,)
        assert np.all(np.isfinite(tau))
    task = HybridForceTask(robot, reference=reference)
    task.set_force_target(10.0)
    task.set_measured_wrench(np.zeros(6))
    ClosedFormHybrid(robot, reference, task_rotation=np.eye(3), orientation_target=np.eye(3)).set_force_target(5.0)
    D = critical_damping(np.diag([1.0, 2.0, 3.0]), np.full(3, 100.0), 0.0)
    np.testing.assert_array_equal(D, np.zeros((3, 3)))
    Scenario(reference=reference, push=Push(body="panda_hand"), q0=robot.home)
    PostureTask(robot).set_target(robot.home)
