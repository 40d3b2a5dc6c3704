"""The contact QP (wbc.contact_qp) against closed forms and physical laws written independently here.

* With no inequality active, the QP's answer is the closed-form contact
  inverse dynamics (:class:`wbc.ContactInverseDynamics`, and the projected
  least squares written here with numpy for the stabilised contacts and the
  G1's soles) to 1e-9.
* Pinocchio's articulated-body algorithm (``aba``) gives back the QP's
  acceleration from its torque and forces; the contacts (the sole's centre
  as a frame added to a copy of the model) do not accelerate beyond their
  stabilisation.
* Newton-Euler: the contact wrenches equal the rate of centroidal momentum
  plus the weight (Pinocchio's ``computeCentroidalMomentumTimeVariation``).
* The sole's 17 rows are the cone of the wrenches four corner forces in
  their pyramids make (a linear programme finds the corner forces of every
  wrench the rows accept; the wrench of any corner forces passes the rows).
* When an inequality is active, the answer keeps every row; when nothing can
  hold, the fallback gives finite torques within the limits.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog

import wbc
from wbc.baselines import ContactInverseDynamics
from wbc.contacts import PointContact, SoleContact, foot_contacts
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.tasks.contact_force_task import ContactForceTask
from wbc.tasks.joint_posture_task import JointPostureTask

GRAVITY = 9.81
#: The agreement the closed-form checks ask for (relative to the largest entry, or 1).
TOL = 1e-9


@cache
def legged(name):
    return {"go2": wbc.go2, "g1": wbc.g1}[name]()


def contact_qp(stack, contacts, *args, **options):
    """The one controller on a stack holding ``contacts`` (what wbc.ContactQPController built)."""
    for contact in contacts:
        stack.add_contact(contact)
    return wbc.QPController(stack, *args, **options)


def near_stance(robot, rng, joints=0.05, speed=0.1, tilt=0.05, shift=0.01):
    """A state near the standing pose: the base tilted by about ``tilt`` rad, the joints off by ``joints`` rad."""
    q = robot.standing.copy()
    q[:3] += rng.normal(0.0, shift, 3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(0.0, tilt, 3))).coeffs()
    q[7:] += rng.normal(0.0, joints, robot.na)
    return q, rng.normal(0.0, speed, robot.nv)


def closed_form_stack(robot, contacts, stiffness, compiled=True):
    """The QP that is the closed form: the contacts on top, the configuration PD next, least-norm forces last."""
    stack = wbc.Stack(robot, limits=[])
    stack.add(JointPostureTask(robot, kp=stiffness, base=True), priority=0)
    stack.add(ContactForceTask(robot), priority=1)
    return contact_qp(stack, contacts, compiled=compiled)


#: The closed-form checks run on both paths: the compiled step (whose kernel has the posture over the base) and
#: the numpy one.
PATHS = pytest.mark.parametrize(("compiled", "kkt"), [(True, "compiled-kkt"), (False, "kkt")])


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def frames_kinematics(model, q, v, a=None):
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv) if a is None else a)
    pin.computeJointJacobians(model, data)
    pin.updateFramePlacements(model, data)
    return data


def satisfied(controller, x):
    """Whether ``x`` keeps every inequality row of the last step (to 1e-9 relative)."""
    C, lower, upper = controller.formulation.inequalities(controller.last_state)
    Cx = C @ x
    slack = 1e-9 * (1.0 + np.abs(Cx))
    return bool(np.all(Cx >= lower - slack) and np.all(Cx <= upper + slack))


@PATHS
def test_without_an_active_inequality_the_qp_is_the_closed_form_contact_inverse_dynamics(rng, compiled, kkt):
    r = legged("go2")
    stiffness = rng.uniform(50.0, 400.0, r.nv)
    qp = closed_form_stack(r, [PointContact(f, mu=1.0, min_normal_force=0.0) for f in r.feet], stiffness, compiled)
    law = ContactInverseDynamics(r, kp=stiffness)
    inactive = 0
    for k in range(30):
        q, v = near_stance(r, rng)
        tau = qp(q, v, 0.0)
        tau_law = law(q, v, 0.0)
        x_law = np.concatenate([law.acceleration, law.forces.ravel()])
        assert qp.qp_failures == 0
        if not satisfied(qp, x_law):
            # A limit binds the closed form's answer: the QP's keeps every row instead.
            assert qp.last_path not in ("kkt", "compiled-kkt")
            assert satisfied(qp, qp.last_x)
            continue
        inactive += 1
        assert qp.last_path == kkt  # the first step too: the compiled step anchors the contacts itself
        forces = np.concatenate([qp.forces[f] for f in r.feet])
        assert rel(qp.last_ddq, law.acceleration) < TOL
        assert rel(forces, law.forces.ravel()) < TOL
        assert rel(tau, tau_law) < TOL
    assert inactive >= 15, f"only {inactive} of 30 states left every inequality inactive"


def projected_least_squares(robot, q, v, J, rhs, a_ref):
    """The stabilised closed form with numpy: a = a_ref projected onto J a = rhs, then least-norm base forces."""
    model, data = robot.pin_model, robot.pin_model.createData()
    Jp = np.linalg.pinv(J)
    a = a_ref + Jp @ (rhs - J @ a_ref)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    full = M @ a + pin.rnea(model, data, q, v, np.zeros(robot.nv))
    f = np.linalg.lstsq(J[:, :6].T, full[:6], rcond=None)[0]
    return a, f, full[6:] - J[:, 6:].T @ f


def contact_frames(robot, contacts):
    """A copy of the model with a frame at each contact point (a sole's centre, a foot's lowest point).

    Pinocchio's own frame kinematics there are an independent route to the contacts' point shift.
    """
    model = pin.Model(robot.pin_model)
    ids = []
    for contact in contacts:
        parent = model.frames[model.getFrameId(contact.frame)]
        placement = parent.placement * pin.SE3(np.eye(3), contact.offset)
        ids.append(model.addFrame(pin.Frame(f"{contact.frame}_contact", parent.parentJoint, placement, pin.OP_FRAME)))
    return model, ids


@PATHS
@pytest.mark.parametrize("name", ["go2", "g1"])
def test_stabilised_contacts_and_soles_match_the_projected_least_squares(name, rng, compiled, kkt):
    r = legged(name)
    kp = 25.0
    contacts = foot_contacts(r, mu=1.0, min_normal_force=0.0, kp=kp)
    # Gentle gains: the G1's soles are 5 cm wide, a stiff whole-configuration PD asks for more than they hold.
    stiffness = rng.uniform(5.0, 30.0, r.nv)
    qp = closed_form_stack(r, contacts, stiffness, compiled)
    model, frame_ids = contact_frames(r, contacts)
    inactive = 0
    for k in range(12):
        # The contacts anchor at the first state: the later ones are off their anchors.
        # The least-norm wrench puts much of the base's moment in the soles' torques (a lever of 1 against
        # their 12 cm apart): a small tilt keeps their centres of pressure inside 5 cm wide soles.
        gentle = name == "g1"
        q, v = near_stance(r, rng, joints=0.01 if gentle else 0.02, speed=0.01 if gentle else 0.05, tilt=0.005 if gentle else 0.05,
                           shift=0.002 if gentle else 0.01)
        qp(q, v, 0.0)
        data = frames_kinematics(model, q, v)
        # The Jacobians and the stabilised right side, by the copy of the model with the sole frames.
        J_rows, rhs = [], []
        for contact, fid in zip(contacts, frame_ids, strict=True):
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[: contact.size]
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            drift = acc.vector[: contact.size] if contact.size == 6 else acc.linear
            pose = data.oMf[fid]
            error = pose.translation - contact.anchor[0]
            if contact.size == 6:
                error = np.concatenate([error, pin.log3(pose.rotation @ contact.anchor[1].T)])
            J_rows.append(J)
            rhs.append(-drift - kp * error - contact.kd * (J @ v))
        J, rhs = np.vstack(J_rows), np.concatenate(rhs)
        a_ref = stiffness * pin.difference(r.pin_model, q, r.standing) - 2.0 * np.sqrt(stiffness) * v
        a, f, tau = projected_least_squares(r, q, v, J, rhs, a_ref)
        if not satisfied(qp, np.concatenate([a, f])):
            continue
        inactive += 1
        assert qp.last_path == kkt  # the first step too: the compiled step anchors the contacts itself
        forces = np.concatenate([qp.forces[c.name] for c in contacts])
        assert rel(qp.last_ddq, a) < TOL
        assert rel(forces, f) < TOL
        assert rel(qp.formulation.torque(qp.last_state, qp.last_x), tau) < TOL
    assert inactive >= 6, f"only {inactive} of 12 states left every inequality inactive"


@pytest.mark.parametrize("name", ["go2", "g1"])
def test_aba_gives_back_the_acceleration_and_the_contact_wrenches_are_the_centroidal_rate_plus_weight(name, rng):
    r = legged(name)
    contacts = foot_contacts(r, mu=0.8)
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r, kp=100.0, base=True), priority=0)
    stack.add(ContactForceTask(r), priority=1)
    qp = contact_qp(stack, contacts)
    model = r.pin_model
    sole_model, frame_ids = contact_frames(r, contacts)
    for _ in range(8):
        q, v = near_stance(r, rng)
        qp.reset()
        tau = qp(q, v, 0.0)
        assert qp.qp_failures == 0
        a = qp.last_ddq
        data = frames_kinematics(sole_model, q, v)
        # The QP's own torque, before the clip to the limits (a solver meets a binding limit to its tolerance).
        planned = qp.formulation.torque(qp.last_state, qp.last_x)
        assert np.all(np.abs(planned) <= r.tau_max * (1.0 + 1e-6))
        assert np.all(np.abs(tau) <= r.tau_max)
        generalized = np.concatenate([np.zeros(6), planned])
        points, wrenches = [], []
        for contact, fid in zip(contacts, frame_ids, strict=True):
            J = pin.getFrameJacobian(sole_model, data, fid, pin.LOCAL_WORLD_ALIGNED)[: contact.size]
            w = qp.forces[contact.name]
            generalized = generalized + J.T @ w
            points.append(data.oMf[fid].translation.copy())
            wrenches.append(np.concatenate([w[:3], w[3:] if contact.size == 6 else np.zeros(3)]))
        a_aba = pin.aba(model, model.createData(), q, v, generalized)
        assert rel(a_aba, a) < TOL
        # Newton-Euler about the centre of mass.
        cdata = model.createData()
        dh = pin.computeCentroidalMomentumTimeVariation(model, cdata, q, v, a)
        com = cdata.com[0]
        force = sum(w[:3] for w in wrenches)
        moment = sum(np.cross(p - com, w[:3]) + w[3:] for p, w in zip(points, wrenches, strict=True))
        weight = np.array([0.0, 0.0, r.mass * GRAVITY])
        scale = max(1.0, float(np.max(np.abs(force))))
        assert float(np.max(np.abs(force - dh.linear - weight))) < TOL * scale
        assert float(np.max(np.abs(moment - dh.angular))) < TOL * scale
        # Every inequality holds: friction inside the cone, the normal force above its minimum.
        for contact in contacts:
            w = qp.forces[contact.name]
            assert contact.friction_ratio(w) <= 1.0 + 1e-9
            assert contact.normal_force(w) >= contact.min_normal_force - 1e-9
            if isinstance(contact, SoleContact):
                cop = contact.centre_of_pressure(w)
                assert abs(cop[0]) <= contact.half_length + 1e-9
                assert abs(cop[1]) <= contact.half_width + 1e-9


def test_the_sole_rows_are_the_cone_of_four_corner_forces(rng):
    sole = SoleContact("left_ankle_roll_link", half_length=0.085, half_width=0.025, mu=0.7, min_normal_force=0.0)
    C, _ = sole.local_rows()
    assert C.shape == (17, 6)
    mu, X, Y = sole.friction, sole.half_length, sole.half_width
    corners = [np.array([sx * X, sy * Y, 0.0]) for sx in (1.0, -1.0) for sy in (1.0, -1.0)]
    G = np.zeros((6, 12))  # corner forces -> wrench about the sole's centre
    pyramid = np.zeros((20, 12))
    for i, p in enumerate(corners):
        G[:3, 3 * i : 3 * i + 3] = np.eye(3)
        G[3:, 3 * i : 3 * i + 3] = pin.skew(p)
        pyramid[5 * i : 5 * i + 5, 3 * i : 3 * i + 3] = [[0, 0, 1], [-1, 0, mu], [1, 0, mu], [0, -1, mu], [0, 1, mu]]
    for _ in range(500):
        fz = rng.uniform(0.0, 1.0, 4)
        tangential = rng.choice([-1.0, 1.0], (4, 2)) * mu * fz[:, None]  # on the pyramid's edges
        tangential *= rng.uniform(0.0, 1.0, (4, 1)) if rng.random() < 0.5 else 1.0
        w = G @ np.column_stack([tangential, fz]).ravel()
        assert np.min(C @ w) >= -1e-12
    accepted = 0
    while accepted < 200:
        w = rng.normal(size=6) * [0.3, 0.3, 1.0, 0.05, 0.1, 0.05]
        if np.min(C @ w) < 0.0:
            continue
        accepted += 1
        lp = linprog(np.zeros(12), A_ub=-pyramid, b_ub=np.zeros(20), A_eq=G, b_eq=w, bounds=[(None, None)] * 12)
        assert lp.status == 0, f"no corner forces make the accepted wrench {w}"
    # And a wrench just outside one yaw row is refused by it.
    w = np.array([0.0, 0.0, 1.0, 0.0, 0.0, mu * (X + Y) * 1.01])
    assert np.min(C @ w) < 0.0


def test_a_lifted_foot_leaves_the_qp_and_the_others_hold(rng):
    r = legged("go2")
    contacts = foot_contacts(r)
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r, kp=100.0, base=True), priority=0)
    stack.add(ContactForceTask(r), priority=1)
    qp = contact_qp(stack, contacts)
    q, v = r.standing.copy(), np.zeros(r.nv)
    qp(q, v, 0.0)
    assert qp.sizes["variables"] == r.nv + 12
    qp.set_contact_active("FL_foot", False)
    qp(q, v, 0.0)
    assert set(qp.forces) == {"FR_foot", "RL_foot", "RR_foot"}
    # Torque rows, joint-position rows, and five friction rows per foot.
    assert qp.sizes == {"variables": r.nv + 9, "equalities": 6 + 9, "inequalities": 2 * r.na + 3 * 5}
    assert qp.qp_failures == 0
    model, frame_ids = contact_frames(r, contacts)
    data = frames_kinematics(model, q, v, qp.last_ddq)
    for contact, fid in zip(contacts[1:], frame_ids[1:], strict=True):
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.max(np.abs(acc.linear)) < 1e-9, contact.name
    total = sum(qp.forces.values())
    dh = pin.computeCentroidalMomentumTimeVariation(r.pin_model, r.pin_model.createData(), q, v, qp.last_ddq)
    np.testing.assert_allclose(total, dh.linear + np.array([0.0, 0.0, r.mass * GRAVITY]), rtol=0, atol=1e-8)
    qp.set_contact_active("FL_foot", True)
    qp(q, v, 0.0)
    assert set(qp.forces) == set(r.feet)


def test_when_the_qp_cannot_hold_the_relaxed_rung_then_the_brake_hand_finite_torques_within_the_limits(monkeypatch):
    r = legged("go2")
    # A minimum normal force of 2 kN per foot: the knees cannot push that hard.
    contacts = [PointContact(f, min_normal_force=2000.0) for f in r.feet]
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r, kp=100.0), priority=0)
    qp = contact_qp(stack, contacts)
    tau = qp(r.standing, np.zeros(r.nv), 0.0)
    # The relaxed QP (no minimum normal force, no joint-position rows) holds the robot.
    assert qp.status.level == "relaxed"
    assert qp.last_path == "relaxed"
    assert "qp:" in qp.status.reason
    assert qp.qp_failures == 1
    assert qp.fallbacks == {"relaxed": 1, "brake": 0}
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= r.tau_max)
    for contact in contacts:
        f = qp.forces[contact.name]
        assert contact.normal_force(f) >= -1e-9
        assert contact.friction_ratio(f) <= 1.0 + 1e-9

    # A solver that finds nothing: the brake holds the last torque with joint damping, clipped.
    def nothing(*args, **kwargs):
        msg = "no solution (test)"
        raise wbc.NoSolutionFound(msg)

    monkeypatch.setattr(qp.qp, "solve_assembled", nothing)
    v = np.zeros(r.nv)
    v[6:] = 1e4  # absurd joint speeds: the damping term alone would exceed every limit
    braked = qp(r.standing, v, 0.001)
    assert qp.status.level == "brake"
    assert qp.fallbacks == {"relaxed": 1, "brake": 1}
    assert qp.qp_failures == 2
    assert np.all(np.isfinite(braked))
    assert np.all(np.abs(braked) <= r.tau_max)
    # No QP gave forces: the step carries those rigid contacts would exert under the brake, never NaN.
    assert qp.forces and all(np.all(np.isfinite(f)) for f in qp.forces.values())


def test_bad_contacts_and_stacks_are_named():
    r = legged("go2")
    with pytest.raises(TaskDefinitionError, match="mu must be > 0"):
        PointContact("FL_foot", mu=0.0)
    with pytest.raises(TaskDefinitionError, match="min_normal_force must be >= 0"):
        PointContact("FL_foot", min_normal_force=-1.0)
    with pytest.raises(TaskDefinitionError, match="kp must be >= 0"):
        PointContact("FL_foot", kp=-1.0)
    with pytest.raises(TaskDefinitionError, match="normal must be a non-zero vector"):
        PointContact("FL_foot", normal=[0.0, 0.0, 0.0])
    with pytest.raises(TaskDefinitionError, match="half_width must be > 0"):
        SoleContact("left_ankle_roll_link", half_length=0.1, half_width=0.0)
    with pytest.raises(TaskDefinitionError, match="offset must have shape"):
        SoleContact("left_ankle_roll_link", half_length=0.1, half_width=0.02, offset=[0.0])
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r), priority=0)
    with pytest.raises(FrameNotFound, match="'toe'"):
        contact_qp(stack, [PointContact("toe")])
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r), priority=0)
    with pytest.raises(TaskDefinitionError, match="at least one contact"):
        contact_qp(stack, [])
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r), priority=0)
    with pytest.raises(TaskDefinitionError, match="distinct names"):
        contact_qp(stack, [PointContact("FL_foot"), PointContact("FL_foot")])
    stack = wbc.Stack(r, limits=[])
    stack.add(JointPostureTask(r), priority=0)
    qp = contact_qp(stack, foot_contacts(r))
    with pytest.raises(TaskDefinitionError, match="no contact 'hand'"):
        qp.set_contact_active("hand", False)
    with pytest.raises(TaskDefinitionError, match=r"q must have shape \(19,\)"):
        qp(np.zeros(18), np.zeros(r.nv), 0.0)
    with pytest.raises(TaskDefinitionError, match="kp must be >= 0"):
        JointPostureTask(r, kp=-1.0)


def bodies_angular_momentum(model, q, v):
    """The bodies' angular momentum about the centre of mass, summed body by body here (world axes)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    com = pin.centerOfMass(model, data, q, v)
    total = np.zeros(3)
    for i in range(1, model.njoints):
        inertia, placement = model.inertias[i], data.oMi[i]
        R = placement.rotation
        c = placement.act(inertia.lever)  # the body's centre of mass in the world
        velocity = data.v[i]  # body frame
        omega = R @ velocity.angular
        vc = R @ (velocity.linear + np.cross(velocity.angular, inertia.lever))
        total += inertia.mass * np.cross(c - com, vc) + R @ inertia.inertia @ R.T @ omega
    return total


@pytest.mark.parametrize("name", ["go2", "g1"])
def test_the_angular_momentum_task_has_the_bodies_momentum_and_its_rate(name):
    """L summed over the bodies; the rows' A qdd + drift against L's finite difference along the motion."""
    robot = legged(name)
    model = robot.pin_model
    task = wbc.AngularMomentumTask(robot, kd=0.0)
    rng = np.random.default_rng(3)
    contacts = foot_contacts(robot)
    for contact in contacts:
        contact.bind(model)
    for _ in range(5):
        q, v = near_stance(robot, rng, speed=0.5)
        a = rng.normal(0.0, 1.0, robot.nv)
        state = wbc.floating_state.FloatingState(robot, model.createData(), q, v, contacts)
        L = task.momentum(state)
        np.testing.assert_allclose(L, bodies_angular_momentum(model, q, v), rtol=0, atol=1e-12 * max(1.0, np.abs(L).max()))
        r = task.compute_residual(state, 0.0)
        rate = r.A[:, : robot.nv] @ a - r.b  # with D = 0: A_g qdd + dA_g v
        dt = 1e-6
        ahead = bodies_angular_momentum(model, pin.integrate(model, q, v * dt + 0.5 * a * dt * dt), v + a * dt)
        behind = bodies_angular_momentum(model, pin.integrate(model, q, -v * dt + 0.5 * a * dt * dt), v - a * dt)
        np.testing.assert_allclose(rate, (ahead - behind) / (2 * dt), rtol=0, atol=1e-5 * max(1.0, np.abs(rate).max()))


@pytest.mark.parametrize("compiled", [True, False])
def test_the_qp_damps_the_angular_momentum_as_its_task_asks_when_level_0_holds(compiled):
    """Level 0 holds the CoM and L's rate D (L_d - L) together exactly, on the compiled step and the numpy path.

    Checked on the steps whose level 0 is solved as equalities (the closed form, or equality-first
    when a limit binds below it), against the bodies' momentum differenced along the QP's motion.
    """
    robot = legged("go2")
    stack = wbc.Stack(robot, limits=[])
    momentum = wbc.AngularMomentumTask(robot, kd=20.0)
    com = wbc.CoMTask(robot, stiffness=2000.0)
    stack.add(com, priority=0)
    stack.add(momentum, priority=0)
    stack.add(JointPostureTask(robot, kp=100.0), priority=1)
    stack.add(ContactForceTask(robot), priority=1, weight=1e-5)
    controller = contact_qp(stack, foot_contacts(robot), "daqp-native", compiled=compiled)
    assert controller.compiled_reason == ("" if compiled else "compiled=False")
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(40):
        controller.reset()
        com.target = None  # held where each state has it
        q, v = near_stance(robot, rng, speed=0.2)
        controller(q, v, 0.0)
        if controller.last_path.removeprefix("compiled-") not in ("kkt", "equality-first"):
            continue
        checked += 1
        ddq = controller.last_ddq
        r = momentum.compute_residual(controller.last_state, 0.0)
        rate = r.A[:, : robot.nv] @ ddq
        np.testing.assert_allclose(rate, r.b, rtol=0, atol=TOL * max(1.0, np.abs(r.b).max()))
        # The rate along the QP's motion, by the bodies' momentum differenced: D (L_d - L) = -20 L.
        model, dt = robot.pin_model, 1e-6
        ahead = bodies_angular_momentum(model, pin.integrate(model, q, v * dt + 0.5 * ddq * dt * dt), v + ddq * dt)
        behind = bodies_angular_momentum(model, pin.integrate(model, q, -v * dt + 0.5 * ddq * dt * dt), v - ddq * dt)
        L = bodies_angular_momentum(model, q, v)
        np.testing.assert_allclose((ahead - behind) / (2 * dt), -20.0 * L, rtol=0, atol=1e-5 * max(1.0, np.abs(L).max()))
    assert checked >= 10


def test_the_deprecated_contact_controller_builds_the_one_controller():
    """wbc.ContactQPController(stack, contacts) still works one release: it warns, adds the contacts, and is a QPController."""
    r = legged("go2")
    stack = wbc.Stack(r)
    stack.add(JointPostureTask(r), priority=0)
    with pytest.warns(DeprecationWarning, match="stack.add_contact"):
        qp = wbc.ContactQPController(stack, foot_contacts(r))
    assert type(qp) is wbc.QPController
    assert [c.name for c in stack.contacts] == list(r.feet)
    assert qp(r.standing, np.zeros(r.nv), 0.0).shape == (r.na,)


def test_contacts_are_declared_on_the_stack_and_refused_where_they_do_not_fit():
    """Stack.add_contact binds and owns a contact; a fixed base, a second stack or a non-contact is refused."""
    r = legged("go2")
    stack = wbc.Stack(r)
    foot = stack.add_contact(PointContact("FL_foot"))
    assert stack.contacts == (foot,)
    assert stack.contact("FL_foot") is foot
    with pytest.raises(TaskDefinitionError, match="already in this stack"):
        stack.add_contact(foot)
    with pytest.raises(TaskDefinitionError, match="already in another stack"):
        wbc.Stack(r).add_contact(foot)
    with pytest.raises(TaskDefinitionError, match="must be a wbc.PointContact or wbc.SoleContact, got str"):
        stack.add_contact("FR_foot")
    with pytest.raises(TaskDefinitionError, match="contacts need a floating base; the panda is fixed"):
        wbc.Stack(wbc.panda()).add_contact(PointContact("panda_hand"))
    stack.set_contact_active("FL_foot", False)
    assert not foot.active
    with pytest.raises(TaskDefinitionError, match="no contact 'hand'"):
        stack.set_contact_active("hand", True)


def test_a_floating_robot_is_a_robot_with_its_default_stack_and_registry_entries():
    """One robot type, one controller type: the Go2 is a wbc.Robot, wbc.Stack(go2) needs no limits, and the
    registry's legged entries build the same QPController as the arm's."""
    r = legged("go2")
    assert isinstance(r, wbc.Robot) and r.floating and (r.nq, r.nv, r.na) == (19, 18, 12)
    assert not wbc.panda().floating and wbc.panda().na == 7
    assert wbc.Stack(r).limits == []
    with pytest.raises(TaskDefinitionError, match="TorqueLimit is a fixed-base limit; the go2 floats"):
        wbc.TorqueLimit(r)
    assert {"go2-stand", "g1-stand", "g1-reach", "g1-momentum"} <= set(wbc.stacks.names(floating=True))
    assert type(wbc.stacks.controller("go2-stand")) is type(wbc.stacks.controller("osc")) is wbc.QPController
    with pytest.raises(TaskDefinitionError, match="'go2-stand' stands a floating-base robot on its feet; the panda"):
        wbc.stacks.controller("go2-stand", wbc.panda())
    with pytest.raises(TaskDefinitionError, match="'osc' is an arm's stack; the go2 floats"):
        wbc.stacks.controller("osc", r)
    stack = wbc.Stack(r)
    stack.add(JointPostureTask(r), priority=0)
    with pytest.raises(TaskDefinitionError, match="its stack needs at least one contact"):
        wbc.QPController(stack)


def test_a_brake_step_reports_the_forces_rigid_contacts_would_exert_never_nan():
    """No QP solves (each foot asked for 1000 N, more than the robot weighs; chain without the relaxed rung): the
    brake's step carries the forces of the rigid-contact dynamics under its torque, as Pinocchio's forwardDynamics."""
    from wbc import QPController, Stack
    from wbc.robots.legged import go2, stance
    from wbc.status import Rung
    from wbc.tasks import CoMTask, ContactForceTask

    robot = go2()
    stack = Stack(robot)
    stack.add(CoMTask(robot), priority=0)
    stack.add(ContactForceTask(robot), priority=1, weight=1e-5)
    for contact in foot_contacts(robot, min_normal_force=1000.0):
        stack.add_contact(contact)
    controller = QPController(stack, fallback_chain=("brake",))
    q, v = stance(robot), np.zeros(robot.nv)
    v[1] = 0.2
    controller.reset()
    controller.start(q, v)
    result = controller.step(q, v, 0.0)
    assert result.rung is Rung.BRAKE
    forces = np.concatenate([result.forces[c.name] for c in controller.contacts])
    assert forces.shape == (12,) and np.all(np.isfinite(forces))
    state = controller.formulation.last_state
    data = robot.pin_model.createData()
    pin.forwardDynamics(robot.pin_model, data, q, v, np.concatenate([np.zeros(6), result.tau]), state.Jc,
                        -state.contact_rhs, 0.0)
    np.testing.assert_allclose(forces, data.lambda_c, rtol=0, atol=1e-9 * max(1.0, np.abs(data.lambda_c).max()))


def test_the_registry_builds_a_legged_stack_for_the_robot_given_by_keyword():
    robot = legged("g1")
    controller = wbc.stacks.controller("g1-stand", robot=robot)  # the robot by keyword, as the docs write it
    assert type(controller) is wbc.QPController
    assert controller.robot is robot
