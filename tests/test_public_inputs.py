"""Every public constructor and setter against random bad values (issue 16, item 5).

Hypothesis draws values of every kind (finite, huge, infinite, NaN, wrong
shapes, wrong types, empty) for one parameter of one public entry point at a
time: robots, tasks, limits, the QP controller through :class:`wbc.Stack`,
references and scenarios. Each call must either raise a :class:`wbc.WbcError`
whose message names the parameter, or build something whose first control
step is a finite torque within the robot's limits. Never another exception,
never a NaN torque.

``SITES`` x ``EXAMPLES`` is above 2,000 examples in all (43 entry points x 70,
derandomized: the same examples every run; ``WBC_INPUT_EXAMPLES`` draws more).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

import wbc
from wbc.apps.scenario import Push, Scenario
from wbc.exceptions import WbcError

#: Examples per entry point (``WBC_INPUT_EXAMPLES`` to change).
EXAMPLES = int(os.environ.get("WBC_INPUT_EXAMPLES", "70"))

_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)

#: Values of every kind; shapes from scalars to (8, 8, 8), empty ones included.
BAD = st.one_of(
    _floats,
    st.integers(-(10**6), 10**6),
    st.sampled_from([None, "", "abc", [], (), {}, True, False, 1 + 2j, object(), [None, None, None]]),
    arrays(np.float64, array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=8), elements=_floats),
    st.lists(_floats, max_size=9),
    st.lists(st.text(max_size=2), min_size=1, max_size=7),
    st.lists(st.lists(_floats, max_size=3), min_size=1, max_size=3),
)


@pytest.fixture(scope="module")
def arm():
    return wbc.panda()


def _controller(robot, *tasks, limits=None):
    stack = wbc.Stack(robot, limits)
    for priority, task in enumerate(tasks):
        stack.add(task, priority=priority)
    if len(tasks) == 1:
        stack.add(wbc.JointDampingTask(robot), priority=1)
    return wbc.QPController(stack)


def _impedance(robot, **kw):
    return _controller(robot, wbc.ImpedanceTask(robot, reference=wbc.Circle(), **kw))


def _osc(robot, **kw):
    return _controller(robot, wbc.OSCTask(robot, reference=wbc.Circle(), **kw))


def _posture(robot, **kw):
    return _controller(robot, wbc.PostureTask(robot, **kw), wbc.JointDampingTask(robot))


def _with_limit(robot, limit):
    return _controller(robot, wbc.ImpedanceTask(robot, reference=wbc.Circle()),
                       limits=[wbc.TorqueLimit(robot), limit])


def _setter(make, call):
    def build(robot, value):
        controller, task = make(robot)
        call(task, value)
        return controller

    return build


def _imp_task(robot):
    task = wbc.ImpedanceTask(robot, reference=wbc.Circle())
    return _controller(robot, task), task


def _imp_target(robot):
    task = wbc.ImpedanceTask(robot, reference=None)
    return _controller(robot, task), task


def _osc_task(robot):
    task = wbc.OSCTask(robot, reference=wbc.Circle())
    return _controller(robot, task), task


def _posture_task(robot):
    task = wbc.PostureTask(robot)
    return _controller(robot, task, wbc.JointDampingTask(robot)), task


def _hybrid_task(robot):
    task = wbc.HybridForceTask.on_surface(robot, (0.0, 0.0, 1.0), reference=wbc.Circle())
    task.set_force_target(0.0)
    task.set_measured_wrench(np.zeros(6))
    return _controller(robot, task), task


def _weighted(robot, value):
    stack = wbc.Stack(robot)
    stack.add(wbc.ImpedanceTask(robot, reference=wbc.Circle()), priority=0, weight=value)
    stack.add(wbc.JointDampingTask(robot), priority=1)
    return wbc.QPController(stack)


def _prioritised(robot, value):
    stack = wbc.Stack(robot)
    stack.add(wbc.ImpedanceTask(robot, reference=wbc.Circle()), priority=value)
    return wbc.QPController(stack)


def _solver(robot, value):
    stack = wbc.Stack(robot)
    stack.add(wbc.ImpedanceTask(robot, reference=wbc.Circle()), priority=0)
    return wbc.QPController(stack, value)


def _reference(make):
    return lambda robot, value: _controller(robot, wbc.ImpedanceTask(robot, reference=make(value)))


def _jt(robot, **kw):
    return wbc.JTImpedance(robot, wbc.Circle(), **kw)


def _robot(make):
    def build(robot, value):
        built = make(value)
        return _controller(built, wbc.ImpedanceTask(built, reference=built.circle))

    return build


class _State:
    """A controller called with a bad q, v or t (the state the loop hands it)."""

    def __init__(self, which):
        self.which = which

    def __call__(self, robot, value):
        return ("state", self.which, value)


#: (parameter named in the error, build(robot, value) -> a controller, a Scenario/Push, or a state to step).
SITES = {
    "robot dt": ("dt", _robot(lambda v: wbc.ur5(dt=v))),
    "panda timestep": ("timestep", _robot(lambda v: wbc.panda(timestep=v))),
    "panda armature": ("armature", _robot(lambda v: wbc.panda(armature=v))),
    "ImpedanceTask stiffness": ("stiffness", lambda r, v: _impedance(r, stiffness=v)),
    "ImpedanceTask damping": ("damping", lambda r, v: _impedance(r, damping=v)),
    "ImpedanceTask joint_damping": ("joint_damping", lambda r, v: _impedance(r, joint_damping=v)),
    "ImpedanceTask orientation_stiffness": (
        "orientation_stiffness", lambda r, v: _impedance(r, orientation_stiffness=v)),
    "ImpedanceTask.set_target": ("position", _setter(_imp_target, lambda t, v: t.set_target(v))),
    "ImpedanceTask.set_stiffness": ("stiffness", _setter(_imp_task, lambda t, v: t.set_stiffness(v))),
    "OSCTask stiffness": ("stiffness", lambda r, v: _osc(r, stiffness=v)),
    "OSCTask damping_ratio": ("damping_ratio", lambda r, v: _osc(r, damping_ratio=v)),
    "OSCTask damping": ("damping", lambda r, v: _osc(r, damping=v)),
    "OSCTask.set_damping_ratio": ("damping_ratio", _setter(_osc_task, lambda t, v: t.set_damping_ratio(v))),
    "OSCTask.set_orientation_target": (
        "rotation", _setter(_osc_task, lambda t, v: t.set_orientation_target(v))),
    "PostureTask target": ("target", lambda r, v: _posture(r, target=v)),
    "PostureTask stiffness": ("stiffness", lambda r, v: _posture(r, stiffness=v)),
    "PostureTask damping": ("damping", lambda r, v: _posture(r, damping=v)),
    "PostureTask.set_target": ("target", _setter(_posture_task, lambda t, v: t.set_target(v))),
    "JointDampingTask damping": (
        "damping", lambda r, v: _controller(r, wbc.ImpedanceTask(r, reference=wbc.Circle()),
                                            wbc.JointDampingTask(r, damping=v))),
    "HybridForceTask.set_force_target": ("force", _setter(_hybrid_task, lambda t, v: t.set_force_target(v))),
    "HybridForceTask.set_measured_wrench": (
        "wrench", _setter(_hybrid_task, lambda t, v: t.set_measured_wrench(v))),
    "TorqueLimit tau_max": ("tau_max", lambda r, v: _controller(
        r, wbc.ImpedanceTask(r, reference=wbc.Circle()), limits=[wbc.TorqueLimit(r, tau_max=v)])),
    "TorqueLimit rate": ("rate", lambda r, v: _controller(
        r, wbc.ImpedanceTask(r, reference=wbc.Circle()), limits=[wbc.TorqueLimit(r, rate=v)])),
    "JointPositionLimit a_max": ("a_max", lambda r, v: _with_limit(r, wbc.JointPositionLimit(r, a_max=v))),
    "JointPositionLimit margin": ("margin", lambda r, v: _with_limit(r, wbc.JointPositionLimit(r, margin=v))),
    "JointVelocityLimit v_max": ("v_max", lambda r, v: _with_limit(r, wbc.JointVelocityLimit(r, v_max=v))),
    "Stack.add weight": ("weight", _weighted),
    "Stack.add priority": ("priority", _prioritised),
    "QPController solver": ("solver", _solver),
    "Circle center": ("center", _reference(lambda v: wbc.Circle(center=v))),
    "Circle radius": ("radius", _reference(lambda v: wbc.Circle(radius=v))),
    "Circle frequency_hz": ("frequency_hz", _reference(lambda v: wbc.Circle(frequency_hz=v))),
    "Fixed position": ("position", _reference(lambda v: wbc.Fixed(v))),
    "Line period": ("period", _reference(lambda v: wbc.Line((0.4, 0.0, 0.5), (0.5, 0.0, 0.5), v))),
    "MinimumJerk end": ("end", _reference(lambda v: wbc.MinimumJerk((0.4, 0.0, 0.5), v, 1.0))),
    "JTImpedance stiffness": ("stiffness", lambda r, v: _jt(r, stiffness=v)),
    "Push force": ("push force", lambda r, v: Push(force=v)),
    "Push start": ("push start", lambda r, v: Push(start=v)),
    "Scenario duration": ("duration", lambda r, v: Scenario(duration=v)),
    "Scenario q0": ("q0", lambda r, v: Scenario(q0=v)),
    "controller q": ("q", _State("q")),
    "controller v": ("v", _State("v")),
    "controller t": ("t", _State("t")),
}


def _step_is_safe(robot, controller):
    tau = np.asarray(controller(robot.home, np.zeros(robot.nv), 0.0))
    assert tau.shape == (robot.nv,)
    assert np.all(np.isfinite(tau)), f"a NaN torque: {tau}"
    if isinstance(controller, wbc.JTImpedance):
        return  # the lab's law has no limits: it commands what it computes, the motors clip
    torque_limits = [lim for lim in controller.stack.limits if isinstance(lim, wbc.TorqueLimit)]
    limit = torque_limits[0].tau_max if torque_limits else robot.limits.tau_max
    assert np.all(np.abs(tau) <= limit * (1 + 1e-9) + 1e-9), f"torque {tau} beyond the limits {limit}"


@pytest.mark.parametrize("site", list(SITES))
def test_bad_values_are_refused_by_name_or_give_a_safe_torque(arm, site):
    name, build = SITES[site]
    reached = {"refused": 0, "stepped": 0}

    @settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(value=BAD)
    def check(value):
        try:
            built = build(arm, value)
            if isinstance(built, tuple) and built[0] == "state":
                controller = _impedance(arm)
                q, v, t = arm.home.copy(), np.zeros(arm.nv), 0.0
                args = {"q": q, "v": v, "t": t}
                args[built[1]] = built[2]
                tau = np.asarray(controller(args["q"], args["v"], args["t"]))
                assert np.all(np.isfinite(tau)), f"a NaN torque: {tau}"
                reached["stepped"] += 1
                return
        except WbcError as error:
            assert name in str(error), f"{site}: {value!r} refused without naming {name!r}: {error}"  # noqa: PT017
            reached["refused"] += 1
            return
        if isinstance(built, (Push, Scenario)):
            for field in ("force", "start", "duration", "q0"):
                value = getattr(built, field, None)
                if value is not None:
                    assert np.all(np.isfinite(value))
            reached["stepped"] += 1
            return
        _step_is_safe(built.robot, built)
        reached["stepped"] += 1

    check()
    assert reached["refused"] + reached["stepped"] >= min(EXAMPLES, 10), reached


def test_the_sites_cover_every_kind_of_public_entry_point():
    kinds = {site.split()[0].split(".")[0] for site in SITES}
    for kind in ("ImpedanceTask", "OSCTask", "PostureTask", "TorqueLimit", "JointPositionLimit", "Stack",
                 "QPController", "Circle", "Scenario", "Push", "controller"):
        assert kind in kinds
    assert len(SITES) * 70 >= 2000, "fewer than 2,000 examples in all at the default 70 per entry point"
