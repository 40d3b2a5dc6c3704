r"""One gain vocabulary (docs/gains.md): ``kp`` [1/s²] and ``kd`` [1/s] on every acceleration task.

* Each acceleration task takes ``kp``/``kd``; ``kd=None`` is :math:`2\sqrt{k_p}`, the double root of
  :math:`s^2 + k_d s + k_p`; the defaults are the numbers the tasks had.
* The older keywords and attributes ``stiffness``/``damping`` still work with a ``DeprecationWarning``
  naming the new name, and give the same parameter row (what the compiled step reads) and the same
  residual; both names at once are an error.
* ``set_kp``/``set_kd``: a critical ``kd`` follows ``kp``, a set one stays; the row sees the change.
* ``PostureTask``: ``stiffness`` [N·m/rad] on a fixed base (``kp`` refused), ``kp`` on a floating one.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.exceptions import TaskDefinitionError
from wbc.floating_state import FloatingState
from wbc.robots.legged import stance
from wbc.tasks.sole_orientation_task import SoleOrientationTask
from wbc.walker import Walker

ROTATION = pin.utils.rpyToMatrix(0.1, -0.05, 0.3)


@cache
def go2():
    return wbc.go2()


def _swing(robot, **kw):
    task = wbc.SwingFootTask(robot, "FL_foot", **kw)
    task.set_target([0.2, 0.15, 0.05], [0.1, 0.0, 0.2], [0.0, 0.0, -1.0])
    return task


#: name -> (make(robot, **gains), the task's default kp [1/s²])
TASKS = {
    "BaseOrientationTask": (lambda r, **kw: wbc.BaseOrientationTask(r, target=ROTATION, **kw), 400.0),
    "FramePositionTask": (lambda r, **kw: wbc.FramePositionTask(r, "FL_foot", target=[0.2, 0.1, 0.1], **kw), 100.0),
    "SwingFootTask": (_swing, 400.0),
    "SoleOrientationTask": (lambda r, **kw: SoleOrientationTask(r, "FL_foot", target=ROTATION, **kw), 400.0),
    "PostureTask": (lambda r, **kw: wbc.PostureTask(r, **kw), 10.0),
    "PostureTask base": (lambda r, **kw: wbc.PostureTask(r, base=True, **kw), 10.0),
    "JointPostureTask": (lambda r, **kw: wbc.JointPostureTask(r, **kw), 100.0),
}


def row(task):
    out = np.zeros(task.compiled_spec().n_params)
    task.compiled_inputs(0.0, None, out)
    return out


def state(robot, rng):
    q = stance(robot).copy()
    q[:3] += rng.normal(0.0, 0.02, 3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(0.0, 0.1, 3))).coeffs()
    q[7:] = np.clip(q[7:] + rng.normal(0.0, 0.1, robot.na), robot.q_lower + 0.05, robot.q_upper - 0.05)
    v = rng.normal(0.0, 0.5, robot.nv)
    return FloatingState(robot, robot.pin_model.createData(), q, v, [])


@pytest.mark.parametrize("name", TASKS)
def test_defaults_are_the_old_numbers_and_kd_is_critical(name):
    make, default = TASKS[name]
    task = make(go2())
    np.testing.assert_array_equal(task.kp, default)
    np.testing.assert_array_equal(task.kd, 2.0 * math.sqrt(default))
    kp = 250.0
    kd = float(np.ravel(make(go2(), kp=kp).kd)[0])
    # s² + kd s + kp: one double root, -kd/2, at kd = 2 sqrt(kp) (critical), by the discriminant and numerically
    assert kd**2 - 4.0 * kp == pytest.approx(0.0, abs=1e-9)
    roots = np.roots([1.0, kd, kp])
    np.testing.assert_allclose(roots, [-math.sqrt(kp)] * 2, rtol=1e-6)


@pytest.mark.parametrize("name", TASKS)
def test_older_keywords_warn_and_give_the_same_row_and_residual(name, rng):
    make, _ = TASKS[name]
    robot = go2()
    new = make(robot, kp=250.0, kd=7.0)
    with pytest.warns(DeprecationWarning, match=r"stiffness= is deprecated, use kp= \[1/s²\]"):
        old_kp = make(robot, stiffness=250.0, kd=7.0)
    with pytest.warns(DeprecationWarning, match=r"damping= is deprecated, use kd= \[1/s\]"):
        old_kd = make(robot, kp=250.0, damping=7.0)
    for old in (old_kp, old_kd):
        np.testing.assert_array_equal(row(old), row(new))
        s = state(robot, rng)
        np.testing.assert_array_equal(old.compute_residual(s, 0.0).b, new.compute_residual(s, 0.0).b)
    np.testing.assert_array_equal(np.ravel(new.kp), 250.0)
    np.testing.assert_array_equal(np.ravel(new.kd), 7.0)


@pytest.mark.parametrize("name", TASKS)
def test_both_names_at_once_are_an_error(name):
    make, _ = TASKS[name]
    with pytest.raises(TaskDefinitionError, match=r"takes kp \[1/s²\]; stiffness is its older name: pass one"):
        make(go2(), kp=1.0, stiffness=2.0)
    with pytest.raises(TaskDefinitionError, match=r"takes kd \[1/s\]; damping is its older name: pass one"):
        make(go2(), kd=1.0, damping=2.0)


@pytest.mark.parametrize("name", TASKS)
def test_setters_a_critical_kd_follows_kp_a_set_one_stays(name):
    make, _ = TASKS[name]
    task = make(go2(), kp=100.0)
    revision = task.revision
    task.set_kp(900.0)
    assert task.revision > revision
    np.testing.assert_array_equal(task.kd, 60.0)  # 2 sqrt(900)
    task.set_kd(5.0)
    task.set_kp(400.0)
    np.testing.assert_array_equal(task.kd, 5.0)
    task.set_kd(None)
    np.testing.assert_array_equal(task.kd, 40.0)
    task.kp = 1600.0  # the property: as set_kp
    np.testing.assert_array_equal(task.kd, 80.0)
    np.testing.assert_array_equal(row(task), row(make(go2(), kp=1600.0)))
    with pytest.raises(TaskDefinitionError, match="kp must be >= 0"):
        task.set_kp(-1.0)
    with pytest.raises(TaskDefinitionError, match="kd must be"):
        task.set_kd(float("nan"))


@pytest.mark.parametrize("name", TASKS)
def test_older_attributes_and_setters_warn_and_act_on_kp_kd(name):
    make, _ = TASKS[name]
    task = make(go2(), kp=100.0, kd=3.0)
    with pytest.warns(DeprecationWarning, match=r"stiffness is deprecated, use kp"):
        np.testing.assert_array_equal(task.stiffness, task.kp)
    with pytest.warns(DeprecationWarning, match=r"damping is deprecated, use kd"):
        np.testing.assert_array_equal(task.damping, task.kd)
    with pytest.warns(DeprecationWarning, match=r"stiffness is deprecated, use kp"):
        task.stiffness = 400.0
    np.testing.assert_array_equal(task.kp, 400.0)
    with pytest.warns(DeprecationWarning, match=r"set_stiffness\(\) is deprecated, use set_kp\(\)"):
        task.set_stiffness(900.0)
    with pytest.warns(DeprecationWarning, match=r"set_damping\(\) is deprecated, use set_kd\(\)"):
        task.set_damping(4.0)
    np.testing.assert_array_equal(row(task), row(make(go2(), kp=900.0, kd=4.0)))


def test_a_warning_points_at_the_callers_line():
    with pytest.warns(DeprecationWarning) as caught:
        wbc.BaseOrientationTask(go2(), stiffness=300.0)
    assert caught[0].filename == __file__
    task = wbc.JointPostureTask(go2())
    with pytest.warns(DeprecationWarning) as caught:
        task.stiffness = 300.0
    assert caught[0].filename == __file__


def test_the_closed_form_posture_law_takes_kp_too(rng):
    """The floating posture's oracle (wbc.baselines.ContactInverseDynamics): kp/kd, stiffness/damping deprecated."""
    from wbc.baselines.contact_inverse_dynamics import ContactInverseDynamics

    robot = go2()
    kp = rng.uniform(50.0, 400.0, robot.nv)
    law = ContactInverseDynamics(robot, kp=kp)
    np.testing.assert_array_equal(law.kd, 2.0 * np.sqrt(kp))
    with pytest.warns(DeprecationWarning, match=r"ContactInverseDynamics: stiffness= is deprecated, use kp="):
        old = ContactInverseDynamics(robot, stiffness=kp)
    q, v = stance(robot), rng.normal(0.0, 0.3, robot.nv)
    np.testing.assert_array_equal(old(q, v, 0.0), law(q, v, 0.0))
    with pytest.raises(TaskDefinitionError, match="pass one of them, not both"):
        ContactInverseDynamics(robot, kp=kp, stiffness=kp)


def test_angular_momentum_task_kd():
    robot = go2()
    task = wbc.AngularMomentumTask(robot)
    np.testing.assert_array_equal(task.kd, 10.0)
    with pytest.warns(DeprecationWarning, match=r"AngularMomentumTask: damping= is deprecated, use kd= \[1/s\]"):
        old = wbc.AngularMomentumTask(robot, damping=[1.0, 2.0, 3.0])
    new = wbc.AngularMomentumTask(robot, kd=[1.0, 2.0, 3.0])
    out_old, out_new = np.zeros(old.compiled_spec().n_params), np.zeros(new.compiled_spec().n_params)
    old.compiled_inputs(0.0, None, out_old)
    new.compiled_inputs(0.0, None, out_new)
    np.testing.assert_array_equal(out_old, out_new)
    with pytest.warns(DeprecationWarning, match="damping is deprecated, use kd"):
        np.testing.assert_array_equal(old.damping, [1.0, 2.0, 3.0])
    with pytest.raises(TaskDefinitionError, match="pass one of them, not both"):
        wbc.AngularMomentumTask(robot, kd=1.0, damping=1.0)
    with pytest.raises(TaskDefinitionError, match="kd must be >= 0"):
        task.set_kd(-1.0)


def test_posture_task_names_its_gains_by_the_robots_kind(robot):
    """A fixed base: stiffness [N·m/rad], kp refused in one line naming stiffness; a floating base: kp."""
    arm = wbc.PostureTask(robot, stiffness=20.0)
    np.testing.assert_array_equal(arm.stiffness, 20.0)  # no warning (pytest turns one into an error)
    np.testing.assert_array_equal(arm.damping, robot.joint_damping)  # the robot's, not a critical one
    fixed = r"PostureTask on a fixed base takes stiffness \[N·m/rad\] and damping \[N·m·s/rad\]"
    for kw in ({"kp": 20.0}, {"kd": 1.0}):
        with pytest.raises(TaskDefinitionError, match=fixed):
            wbc.PostureTask(robot, **kw)
    with pytest.raises(AttributeError, match=fixed):
        _ = arm.kp
    with pytest.raises(TaskDefinitionError, match=fixed):
        arm.set_kp(1.0)
    with pytest.raises(TaskDefinitionError, match=r"JointPostureTask is a floating base's posture \[1/s²\]"):
        wbc.JointPostureTask(robot)
    assert "stiffness=" in repr(arm) and "kp=" in repr(wbc.PostureTask(go2()))
    with pytest.warns(DeprecationWarning, match=r"PostureTask on a floating base: stiffness= is deprecated, use kp="):
        wbc.PostureTask(go2(), stiffness=20.0)


def test_walker_keywords():
    robot = go2()
    walker = Walker(robot, orientation_kp=300.0, swing_kp=1200.0, posture_kp=40.0, compiled=False)
    assert walker.orientation_task.kp == 300.0
    assert all(float(t.kp[0]) == 1200.0 for t in walker.swing_tasks)
    posture = next(t for t in walker.controller.stack.tasks if isinstance(t, wbc.JointPostureTask))
    np.testing.assert_array_equal(posture.kp, 40.0)
    with pytest.warns(DeprecationWarning, match=r"Walker: swing_stiffness= is deprecated, use swing_kp="):
        old = Walker(robot, swing_stiffness=1200.0, compiled=False)
    assert all(float(t.kp[0]) == 1200.0 for t in old.swing_tasks)
    with pytest.raises(TaskDefinitionError, match="pass one of them, not both"):
        Walker(robot, posture_kp=1.0, posture_stiffness=1.0, compiled=False)
