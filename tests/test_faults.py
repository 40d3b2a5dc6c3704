"""Plant faults (:mod:`wbc.apps.faults`): each against its closed form or MuJoCo's own figures."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.apps.faults import Faults, FaultyActuators, FaultySensors, plant_model
from wbc.apps.sim import MujocoSim
from wbc.robots.legged import stance


class _Recorder:
    """A driver that records the state it is given and returns zeros."""

    def __init__(self, na: int) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []
        self.na = na

    def reset(self) -> None:
        pass

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        pass

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        self.seen.append((q.copy(), v.copy()))
        return np.zeros(self.na)


@pytest.fixture(scope="module")
def go2() -> wbc.Robot:
    return wbc.go2()


def test_no_fault_changes_nothing(go2: wbc.Robot) -> None:
    f = Faults()
    assert not (f.sensing or f.actuating or f.modelling)
    controller, hooks, sim = f.apply(go2, "ctrl", [])
    assert controller == "ctrl" and hooks == [] and sim.model is go2.mj_model


def test_encoder_noise_and_bias_have_their_stated_statistics(go2: wbc.Robot) -> None:
    f = Faults(encoder_noise=(0.01, 0.1), encoder_bias=0.02, seed=3)
    inner = _Recorder(go2.na)
    sensors = FaultySensors(inner, go2, f, np.random.default_rng(f.seed))
    q, v = stance(go2), np.zeros(go2.nv)
    n = 4000
    for k in range(n):
        sensors(q, v, k * 1e-3)
    dq = np.array([s[0][7:] - q[7:] for s in inner.seen])
    dv = np.array([s[1][6:] for s in inner.seen])
    assert np.all(np.abs(sensors.bias) <= 0.02) and np.ptp(sensors.bias) > 0.01
    np.testing.assert_allclose(dq.mean(axis=0), sensors.bias, atol=4 * 0.01 / math.sqrt(n))
    np.testing.assert_allclose(dq.std(axis=0), 0.01, rtol=0.05)
    np.testing.assert_allclose(dv.std(axis=0), 0.1, rtol=0.05)
    base = np.array([s[0][:7] for s in inner.seen])
    assert np.array_equal(base, np.tile(q[:7], (n, 1)))  # no base fault: the base is the truth


def test_base_noise_is_a_rotation_of_the_stated_size_and_the_delay_is_exact(go2: wbc.Robot) -> None:
    f = Faults(base_noise=(0.02, 0.0, 0.0), base_delay=3)
    inner = _Recorder(go2.na)
    sensors = FaultySensors(inner, go2, f, np.random.default_rng(0))
    q0 = stance(go2)
    angles = []
    for k in range(2000):
        q = q0.copy()
        q[0] = 0.001 * k  # the base's position marks the step
        sensors(q, np.zeros(go2.nv), 0.0)
        seen = inner.seen[-1][0]
        assert seen[0] == pytest.approx(0.001 * max(0, k - 3))
        quat = seen[3:7]
        assert np.linalg.norm(quat) == pytest.approx(1.0)
        R = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
        angles.append(pin.log3(go2.base_rotation(q0).T @ R))
    # each axis of the rotation vector has the stated standard deviation
    np.testing.assert_allclose(np.std(angles, axis=0), 0.02, rtol=0.08)


def test_actuators_delay_lag_and_gain_match_the_closed_form() -> None:
    dt, tau_m = 1e-3, 0.01
    hook = FaultyActuators(Faults(control_delay=2, motor_tau=tau_m, torque_gain=0.8), dt)
    out = [hook.command(None, k, k * dt, np.array([0.0 if k == 0 else 1.0])) for k in range(200)]  # type: ignore[arg-type]
    out = np.array(out)[:, 0]
    assert out[0] == out[1] == out[2] == 0.0  # the step at k = 1 arrives at k = 3
    k = np.arange(3, 200)
    np.testing.assert_allclose(out[3:], 0.8 * (1.0 - np.exp(-(k - 2) * dt / tau_m)), rtol=1e-12)


def test_payload_moves_the_plants_mass_and_centre_of_mass_as_the_closed_form(go2: wbc.Robot) -> None:
    mass, offset = 2.0, np.array([0.05, -0.02, 0.04])
    model = plant_model(go2, Faults(payload=mass, payload_offset=tuple(offset)))
    assert go2.mj_model.body_mass.sum() == pytest.approx(go2.mass)  # the robot's own model is untouched
    q = stance(go2)
    before, after = MujocoSim(go2), MujocoSim(go2, model=model)
    for sim in (before, after):
        sim.reset(q)
    total0, total1 = before.model.body_mass.sum(), model.body_mass.sum()
    assert total1 == pytest.approx(total0 + mass)
    b = go2.mj_model.body(go2.base_frame).id
    point = before.data.xpos[b] + before.data.xmat[b].reshape(3, 3) @ offset
    expected = (total0 * before.data.subtree_com[0] + mass * point) / total1
    np.testing.assert_allclose(after.data.subtree_com[0], expected, atol=1e-12)
    # the base's inertia about its body origin gained m (|p|² E - p pᵀ) (parallel axes both ways)
    def about_origin(m: mujoco.MjModel) -> np.ndarray:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.body_iquat[b])
        R = R.reshape(3, 3)
        c = m.body_ipos[b]
        return R @ np.diag(m.body_inertia[b]) @ R.T + m.body_mass[b] * (c @ c * np.eye(3) - np.outer(c, c))
    gained = about_origin(model) - about_origin(go2.mj_model)
    np.testing.assert_allclose(gained, mass * (offset @ offset * np.eye(3) - np.outer(offset, offset)), atol=1e-12)


def test_mujocos_gravity_force_on_the_base_carries_the_payload(go2: wbc.Robot) -> None:
    sims = [MujocoSim(go2, model=plant_model(go2, Faults(payload=m))) if m else MujocoSim(go2) for m in (0.0, 3.0)]
    fz = []
    for sim in sims:
        mujoco.mj_forward(sim.model, sim.data)
        fz.append(float(sim.data.qfrc_bias[2]))  # the free joint's world z: the whole weight at rest (MuJoCo's RNE)
    assert fz[0] == pytest.approx(go2.mass * 9.81, rel=1e-9)
    assert fz[1] - fz[0] == pytest.approx(3.0 * 9.81, rel=1e-9)


def test_floor_friction_is_the_contacts_in_mujoco(go2: wbc.Robot) -> None:
    model = plant_model(go2, Faults(floor_mu=0.3))
    sim = MujocoSim(go2, model=model)
    sim.observe()
    sim.step(np.zeros(go2.na))
    assert sim.data.ncon > 0
    for i in range(sim.data.ncon):
        assert sim.data.contact[i].friction[0] == pytest.approx(0.3)
    assert go2.mj_model.geom_friction[0, 0] == pytest.approx(0.8)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"encoder_noise": (-0.1, 0.0)}, r"encoder_noise\[0\] must be finite and >= 0"),
    ({"base_noise": (0.0, 0.0)}, "base_noise 3"),
    ({"control_delay": 1.5}, "control_delay must be a whole number"),
    ({"base_delay": 5000}, "base_delay must be a whole number"),
    ({"torque_gain": 0.0}, "torque_gain must be > 0"),
    ({"motor_tau": math.nan}, "motor_tau must be finite"),
    ({"payload_offset": (0.0, math.inf, 0.0)}, "payload_offset must be finite"),
    ({"floor_mu": 0.0}, "floor_mu must be > 0"),
])
def test_bad_faults_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(wbc.TaskDefinitionError, match=match):
        Faults(**kwargs)


def test_fault_options_are_refused_in_one_line_where_they_do_not_apply(capsys: pytest.CaptureFixture[str]) -> None:
    from wbc.apps.cli import main

    assert main(["soak", "--robot", "panda", "--payload", "2", "--duration", "1"]) == 2
    assert "plant fault options are the legged soak's" in capsys.readouterr().err
    assert main(["balance", "--payload-offset", "0", "0", "0.1", "--duration", "1"]) == 2
    assert "--payload-offset places a --payload" in capsys.readouterr().err
    assert main(["balance", "--payload", "2", "--sweep", "/tmp/x"]) == 2
    assert "--sweep runs without plant faults" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["walk", "--control-delay", "1.5"])
    assert "argument --control-delay: not an integer: '1.5'" in capsys.readouterr().err


@pytest.mark.slow
def test_a_faulted_balance_run_reports_its_faults_and_the_payload_loads_mujocos_feet(
        capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from wbc.apps.cli import main

    runs = {}
    for payload in ("0", "3"):
        assert main(["balance", "--duration", "1", "--payload", payload, "--encoder-noise", "0.005", "0.05",
                     "--control-delay", "1", "--json"]) == 0
        runs[payload] = json.loads(capsys.readouterr().out)
    assert runs["3"]["faults"]["payload"] == 3.0 and runs["3"]["faults"]["control_delay"] == 1
    assert not runs["3"]["fell"] and not runs["0"]["fell"]
    # the QP does not know the payload: MuJoCo's feet carry 3 kg more than the QP plans, on the quiet steps
    gap = runs["3"]["qp_mujoco_normal_gap_quiet_max_n"]
    assert gap > runs["0"]["qp_mujoco_normal_gap_quiet_max_n"]


def test_the_estimator_feeds_the_controller_the_filters_state_close_to_the_truth(go2: wbc.Robot) -> None:
    from wbc.apps.estimated_base import EstimatedBase
    from wbc.apps.runner import Runner
    from wbc.balance_stack import balance_controller

    controller = balance_controller(go2)
    fed: list[np.ndarray] = []

    class Spy:
        def reset(self) -> None:
            controller.reset()

        def start(self, q: np.ndarray, v: np.ndarray) -> None:
            controller.start(q, v)

        def __call__(self, q: np.ndarray, v: np.ndarray, t: float):
            fed.append(np.concatenate([q[:3], go2.base_rotation(q) @ v[:3]]))
            return controller.step(q, v, t)

    estimated = EstimatedBase(Spy(), go2, seed=1)
    push = __import__("wbc.apps.balance", fromlist=["directed_push"]).directed_push(
        80.0, (0.0, 1.0, 0.0), go2.base_frame, 0.2, 0.1)
    Runner(go2, estimated, [estimated.readings, push], sim=MujocoSim(go2)).run(800)
    readings = estimated.readings
    np.testing.assert_allclose(np.array(fed), np.array(readings.estimate), atol=1e-12)  # the filter's, not MuJoCo's
    gap = np.array(readings.estimate) - np.array(readings.truth)
    assert np.max(np.abs(gap[:, 3:])) > 1e-4  # not the truth passed through
    errors = readings.errors()
    assert errors["estimate_velocity_err_rms_mps"] < 0.02
    assert errors["estimate_position_err_max_m"] < 0.01
