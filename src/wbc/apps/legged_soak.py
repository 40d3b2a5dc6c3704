r"""The legged soak (``wbc soak --robot go2|g1``): minutes of random pushes and commands, every step checked.

A soak runs the Go2 or the G1 standing (the balance stack,
:func:`wbc.balance_stack.balance_controller`) or walking (the Go2's
:class:`wbc.walker.Walker` trotting or walking, the G1's
:class:`wbc.biped_walker.BipedWalker`) on the MuJoCo plant through the one
loop (:class:`wbc.apps.runner.Runner`), under a random schedule drawn from
its seed as the run goes (:class:`SoakDraws`):

* **pushes**: after :data:`SETTLE_S` of a start, one after another with a
  quiet gap drawn in :data:`GAP_RANGE_S` after each push's end; the
  direction uniform in the horizontal plane, the force uniform in the
  robot's :data:`FORCE_RANGE_N`, the length uniform in
  :data:`PUSH_DURATION_RANGE_S`, the body drawn from :data:`PUSH_BODIES`
  (at its centre of mass). The starts are not tied to the gait, so pushes
  fall in swing as often as the gait swings (each push records
  ``during_swing``: a foot was out of contact at its first step);
* **velocity commands** (the Go2's trot and walk): a new command every
  :data:`COMMAND_HOLD_RANGE_S`, each component uniform in the walk app's
  envelope (:data:`wbc.apps.walk.MAX_VX`, ``MAX_VY``, ``MAX_YAW_RATE``). The
  G1 plans its footsteps from one command when it starts
  (:func:`wbc.apps.biped_walk.make_walker`): it draws one per start, in
  :data:`G1_COMMAND_RANGE`.

**Every step is checked** (:class:`SoakChecks`): a torque or state that is
not finite (a NaN step; the plant then gets the last finite torque), the
commanded torque over its limit, a joint past its range, the friction ratio
:math:`\|f_t\| / (\mu f_z)` of each loaded contact force the QP gave
(:data:`wbc.balance_stack.MU`; over 1 is outside the cone), the normal force
of each contact in full stance under
:data:`wbc.balance_stack.MIN_NORMAL_FORCE` (both of the QP's forces: on the
steps the QP or its relaxed rung solved), a step whose torque came from a
fallback rung (a QP failure, counted per rung), and a fall (:func:`fallen`).

**After a fall** the soak counts it, resets the robot to its stance with a
fresh controller (the schedule goes on from the fall's time, the next push
no sooner than :data:`SETTLE_S` after the reset), and runs on to the end.

**The envelope**: a push of impulse :math:`F T` up to the robot's and
gait's :data:`ENVELOPE_NS` is one the controller is meant to survive. A push
is survived once :data:`RECOVERY_S` after its end passed with no fall and the
robot is settled: a walker that plans a DCM (the G1's) has had its DCM within
:data:`SETTLED_DCM_M` of its plan for :data:`SETTLED_S` (the walker's own
measure of being off its plan, :data:`wbc.biped_walker.ADJUST_THRESHOLD_M`:
it re-aims its swings past it); the others are settled at once. A fall is the
push's the robot had not yet survived (the latest, if more than one); it
counts in ``falls_within_envelope`` when every push not yet survived was
within the envelope, or there was none. Each fall also records the time since
the last push's end (``since_push_end_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.faults import Faults
from wbc.apps.runner import Hook, Runner
from wbc.apps.sim import MujocoSim
from wbc.balance_stack import MIN_NORMAL_FORCE, MU, balance_controller
from wbc.biped_walker import ADJUST_THRESHOLD_M, BipedStep
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import ContactState
from wbc.status import FALLBACK_CHAIN, Rung

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

#: The gaits of each robot's soak.
GAITS = {"go2": ("stand", "trot", "walk"), "g1": ("stand", "walk")}
#: Quiet time after each start (the run's, a reset's) before the first push [s].
SETTLE_S = 2.0
#: The quiet gap after a push's end before the next push starts [s] (at least :data:`RECOVERY_S`).
GAP_RANGE_S = (2.0, 4.0)
#: A push's length [s].
PUSH_DURATION_RANGE_S = (0.05, 0.2)
#: A push's force [N], per robot: up to about twice the envelope's impulse at the longest push.
FORCE_RANGE_N = {"go2": (10.0, 120.0), "g1": (10.0, 150.0)}
#: The bodies pushed, per robot (each at its centre of mass).
PUSH_BODIES = {"go2": ("base",), "g1": ("pelvis", "torso_link")}
#: The impulse [N·s] each robot and gait is meant to survive from any horizontal direction. From the
#: measured pushes (docs/balance.md, docs/walking.md): the Go2 stood 15 N·s lateral and trotted
#: through 12 N·s; the G1 stood 10 N·s forward and backward and walked through 8 N·s frontal
#: (40 N x 0.2 s) but fell to the same lateral; each bound here is below the weakest direction.
ENVELOPE_NS = {("go2", "stand"): 8.0, ("go2", "trot"): 6.0, ("go2", "walk"): 6.0,
               ("g1", "stand"): 6.0, ("g1", "walk"): 3.0}
#: A push is survived no sooner than this after its end [s] (and once the robot is settled).
RECOVERY_S = 2.0
#: Settled: a biped walker's DCM within this of its plan [m] (its swings' re-aim threshold) for :data:`SETTLED_S`.
SETTLED_DCM_M = ADJUST_THRESHOLD_M
SETTLED_S = 0.5
#: A new velocity command every so long (the Go2's trot and walk) [s].
COMMAND_HOLD_RANGE_S = (2.0, 5.0)
#: The G1's command per start: vx, vy [m/s] and yaw rate [rad/s], each uniform in ``(low, high)``.
G1_COMMAND_RANGE = ((0.0, 0.3), (-0.05, 0.05), (-0.3, 0.3))
#: Fallen: the base below this share of its standing height, or tilted past :data:`FALL_TILT_DEG`.
FALL_HEIGHT_SHARE = 0.5
FALL_TILT_DEG = 60.0
#: Tolerances of the checks: a torque over its limit [N·m], a friction ratio over 1 [-], a normal force
#: under its minimum [N] (the QP's solution is met to its solver's precision, ~1e-9).
TAU_TOL_NM, FRICTION_TOL, NORMAL_TOL_N = 1e-6, 1e-6, 1e-6
#: A contact force counts in the friction ratio when its normal force is above this [N].
LOADED_N = 0.5
#: The checks, in the order :attr:`SoakChecks.first_failure` names them.
CHECKS = ("nan", "torque_limit", "joint_limit", "friction", "normal_force", "qp_failure", "fall")


@dataclass
class SoakPush:
    """One push of the soak: drawn, then its outcome once the run saw it.

    Attributes:
        start: When it starts, soak time [s].
        duration: Its length [s].
        force: World-frame force ``(3,)`` [N].
        body: The MuJoCo body pushed.
        within_envelope: Whether its impulse is within :data:`ENVELOPE_NS`.
        during_swing: Whether a foot was out of contact at its first step (``None``: not reached).
        outcome: ``"survived"``, ``"fell"`` or ``"unfinished"`` (the run ended first).
    """

    start: float
    duration: float
    force: np.ndarray
    body: str
    within_envelope: bool
    during_swing: bool | None = None
    outcome: str = "unfinished"

    @property
    def end(self) -> float:
        """When it ends [s]."""
        return self.start + self.duration

    @property
    def impulse(self) -> float:
        """Its impulse :math:`\\|F\\| T` [N·s]."""
        return float(np.linalg.norm(self.force)) * self.duration

    def as_dict(self) -> dict[str, Any]:
        """The push as the JSON's ``push_list`` row."""
        return {"start_s": self.start, "duration_s": self.duration, "force_n": [float(x) for x in self.force],
                "magnitude_n": float(np.linalg.norm(self.force)), "impulse_ns": self.impulse, "body": self.body,
                "within_envelope": self.within_envelope, "during_swing": self.during_swing, "outcome": self.outcome}


class SoakDraws:
    """The soak's random schedule, drawn from one generator as the run reaches it (reproducible from the seed).

    Args:
        robot: ``"go2"`` or ``"g1"``.
        gait: One of the robot's :data:`GAITS`.
        seed: The generator's seed.
        force_range: The pushes' force range [N]; default the robot's :data:`FORCE_RANGE_N`.
    """

    def __init__(self, robot: str, gait: str, seed: int, force_range: tuple[float, float] | None = None) -> None:
        self.robot, self.gait = robot, gait
        self.rng = np.random.default_rng(seed)
        self.force_range = FORCE_RANGE_N[robot] if force_range is None else force_range
        self.envelope = ENVELOPE_NS[(robot, gait)]

    def push(self, earliest: float) -> SoakPush:
        """The next push, starting a random gap after ``earliest`` [s]."""
        rng = self.rng
        start = earliest + rng.uniform(*GAP_RANGE_S)
        duration = rng.uniform(*PUSH_DURATION_RANGE_S)
        angle = rng.uniform(0.0, 2.0 * math.pi)
        magnitude = rng.uniform(*self.force_range)
        bodies = PUSH_BODIES[self.robot]
        body = bodies[int(rng.integers(len(bodies)))]
        force = magnitude * np.array([math.cos(angle), math.sin(angle), 0.0])
        return SoakPush(float(start), float(duration), force, body, magnitude * duration <= self.envelope)

    def command(self) -> tuple[np.ndarray, float]:
        """The next velocity command ``(vx, vy, yaw rate)`` and how long it holds [s]."""
        rng = self.rng
        if self.robot == "g1":
            return np.array([rng.uniform(*r) for r in G1_COMMAND_RANGE]), math.inf
        from wbc.apps.walk import MAX_VX, MAX_VY, MAX_YAW_RATE

        command = np.array([rng.uniform(-MAX_VX, MAX_VX), rng.uniform(-MAX_VY, MAX_VY),
                            rng.uniform(-MAX_YAW_RATE, MAX_YAW_RATE)])
        return command, float(rng.uniform(*COMMAND_HOLD_RANGE_S))

    def ranges(self) -> dict[str, Any]:
        """The ranges the schedule draws from (the JSON's ``schedule``)."""
        from wbc.apps.walk import MAX_VX, MAX_VY, MAX_YAW_RATE

        walking = self.gait != "stand"
        commands: dict[str, Any] | None = None
        if walking and self.robot == "go2":
            commands = {"vx_mps": [-MAX_VX, MAX_VX], "vy_mps": [-MAX_VY, MAX_VY],
                        "yaw_rate_rad_s": [-MAX_YAW_RATE, MAX_YAW_RATE], "hold_s": list(COMMAND_HOLD_RANGE_S)}
        elif walking:
            commands = {"vx_mps": list(G1_COMMAND_RANGE[0]), "vy_mps": list(G1_COMMAND_RANGE[1]),
                        "yaw_rate_rad_s": list(G1_COMMAND_RANGE[2]), "hold_s": "one per start"}
        return {"settle_s": SETTLE_S, "gap_s": list(GAP_RANGE_S), "push_duration_s": list(PUSH_DURATION_RANGE_S),
                "force_n": list(self.force_range), "direction": "uniform in the horizontal plane",
                "bodies": list(PUSH_BODIES[self.robot]), "envelope_ns": self.envelope, "recovery_s": RECOVERY_S,
                "settled_dcm_m": SETTLED_DCM_M, "settled_s": SETTLED_S,
                "commands": commands}


def fallen(robot: Robot, q: np.ndarray, standing_height: float) -> bool:
    """Whether the base is below :data:`FALL_HEIGHT_SHARE` of ``standing_height`` [m] or tilted past :data:`FALL_TILT_DEG`."""
    R = robot.base_rotation(q)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(R[2, 2])))))
    return bool(q[2] < FALL_HEIGHT_SHARE * standing_height or tilt > FALL_TILT_DEG)


@dataclass
class Segment:
    """One start of the robot: its driver for the runner, its hooks, and where its contacts stand."""

    driver: Any
    hooks: list[Hook]
    contacts: list[Any]
    walker: Any = None
    driver_hook: Any = None

    def states(self) -> tuple[np.ndarray, np.ndarray]:
        """Each contact's full stance (in the QP at full bound) and its being out of contact, ``(n,)`` bool each."""
        n = len(self.contacts)
        if self.walker is None:
            return np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
        last = self.driver_hook.last
        if last is None:
            return np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
        states = last.events.state
        full = np.array([s is ContactState.STANCE for s in states]) & (np.asarray(last.events.force_scale) >= 1.0)
        swing = np.array([s in (ContactState.SWING, ContactState.DESCENDING) for s in states])
        return full, swing

    def dcm_error(self) -> float | None:
        """The biped walker's DCM error at its last step [m]; ``None`` for a controller that plans no DCM."""
        last = None if self.driver_hook is None else self.driver_hook.last
        if not isinstance(last, BipedStep):
            return None
        return math.hypot(float(last.dcm[0] - last.dcm_ref[0]), float(last.dcm[1] - last.dcm_ref[1]))


def build_segment(robot: Robot, gait: str, command: np.ndarray, duration: float) -> Segment:
    """A fresh controller for one start: the balance stack standing, the walker walking ``command`` [m/s, rad/s]."""
    if gait == "stand":
        controller = balance_controller(robot)
        return Segment(controller, [], list(controller.contacts))
    from wbc.apps.walk import Measurements, WalkerDriver

    if robot.name == "g1":
        from wbc.apps.biped_walk import BipedScenario, make_walker

        walker: Any = make_walker(robot, BipedScenario(speed=(float(command[0]), float(command[1])),
                                                       yaw_rate=float(command[2]), duration=duration))
    else:
        from wbc.apps.walk import GAIT_START_S, GAITS as WALK_GAITS
        from wbc.walker import Walker

        walker = Walker(robot, WALK_GAITS[gait](), start=GAIT_START_S)
        walker.set_command(*(float(x) for x in command))
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    driver = WalkerDriver(walker, measurements)
    return Segment(driver, [measurements], list(walker.contacts), walker, driver)


class SoakChecks(Hook):
    """The soak's part of each start's loop: the pushes and commands due, the checks of every step, the fall.

    One object for the whole soak; :meth:`begin` hands it each start. The
    per-step figures are kept in preallocated arrays of the soak's steps.
    """

    def __init__(self, robot: Robot, draws: SoakDraws, steps: int, standing_height: float) -> None:
        self.robot, self.draws = robot, draws
        self.standing_height = standing_height
        n = steps
        self.t = np.zeros(n)
        self.base_z, self.tilt = np.zeros(n), np.zeros(n)
        self.tau_over, self.joint_over = np.zeros(n), np.zeros(n)
        self.friction, self.normal = np.full(n, np.nan), np.full(n, np.nan)
        self.push_n = np.zeros(n)
        self.rung = np.zeros(n, dtype=np.int8)  # index in the Rung enum's order
        self.commands = np.zeros((n, 3))
        self.n = 0
        self.pushes: list[SoakPush] = []
        self.falls: list[dict[str, Any]] = []
        self.resets: list[float] = []
        self.nan_steps = 0
        self.fallbacks = {rung.value: 0 for rung in FALLBACK_CHAIN}
        self.qp_failures = 0
        #: ``{"t", "check", "push"}`` of the first step a check failed (the push a :class:`SoakPush` or ``None``).
        self.first_failure: dict[str, Any] | None = None
        self.safe = np.zeros(robot.na)
        self.t0 = 0.0
        self.segment: Segment | None = None
        self.fell = False
        self.current_command = np.zeros(3)
        self.command_until = -math.inf
        self.armed = -1
        self.settled_since: float | None = None  # soak time since which the robot has been settled [s]

    def settled(self, now: float) -> bool:
        """Whether the robot has been settled for :data:`SETTLED_S` at soak time ``now`` [s]."""
        return self.settled_since is not None and now - self.settled_since >= SETTLED_S - 1e-9

    def begin(self, t0: float, segment: Segment, command: np.ndarray, command_until: float) -> None:
        """Start a segment at soak time ``t0`` [s]: the next push no sooner than :data:`SETTLE_S` after it."""
        self.t0, self.segment, self.fell = t0, segment, False
        self.current_command, self.command_until = command, command_until
        self.armed = -1
        self.settled_since = None
        if t0 > 0.0:
            self.resets.append(t0)
        if self.pushes and self.pushes[-1].start >= t0:  # drawn, not yet begun: drawn anew after the settling
            self.pushes.pop()
        earliest = max(t0 + SETTLE_S - GAP_RANGE_S[0], self.pushes[-1].end if self.pushes else 0.0)
        self.pushes.append(self.draws.push(earliest))

    def _push_at(self, now: float) -> SoakPush | None:
        push = self.pushes[-1]
        return push if push.start <= now + 1e-12 < push.end else None

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Arm the push in force, draw the next one and the next command when due."""
        now = self.t0 + t
        segment = self.segment
        if (segment is not None and segment.walker is not None and self.robot.name != "g1"
                and now >= self.command_until):
            self.current_command, hold = self.draws.command()
            self.command_until = now + hold
            segment.walker.set_command(*(float(x) for x in self.current_command))
        for push in self._open(now):
            if now >= push.end + RECOVERY_S and self.settled(now):
                push.outcome = "survived"
        last = self.pushes[-1]
        if now >= last.end:
            self.pushes.append(self.draws.push(last.end))
        push = self._push_at(now)
        if push is not None:
            if self.armed != len(self.pushes) - 1:
                runner.sim.set_push(push.force, push.body)
                self.armed = len(self.pushes) - 1
            runner.push_active = True

    def command(self, runner: Runner, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """Send the torque if finite, else the last finite one."""
        tau = np.asarray(tau, dtype=float)
        if np.all(np.isfinite(tau)):
            self.safe = tau
        return self.safe

    def _fail(self, now: float, check: str) -> None:
        if self.first_failure is not None:
            return
        self.first_failure = {"t": now, "check": check, "push": self._attributed(now)}

    def _open(self, now: float) -> list[SoakPush]:
        """The pushes begun by ``now`` [s] and not yet survived (in force, or the robot not yet settled).

        Pushes are decided in their order (a fall decides every open one), so the open ones are the list's tail.
        """
        pushes = []
        for push in reversed(self.pushes):
            if push.outcome != "unfinished":
                break
            if push.start <= now + 1e-12:
                pushes.append(push)
        return pushes[::-1]

    def _attributed(self, now: float) -> SoakPush | None:
        """The latest push at ``now`` [s] the robot has not survived yet, else ``None``."""
        pushes = self._open(now)
        return pushes[-1] if pushes else None

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Check step ``k``: NaN, torque and joint limits, friction, normal force, the rung, a fall."""
        now = self.t0 + t
        i = self.n
        if i >= self.t.size:
            return
        self.n += 1
        robot, result, segment = self.robot, runner.result, self.segment
        if segment is None:  # not begun (:meth:`begin`)
            return
        self.t[i] = now
        self.base_z[i] = q[2]
        R = robot.base_rotation(q) if np.all(np.isfinite(q)) else np.full((3, 3), np.nan)
        self.tilt[i] = math.degrees(math.acos(max(-1.0, min(1.0, float(R[2, 2]))))) if np.isfinite(R[2, 2]) else math.nan
        self.commands[i] = self.current_command
        push = self._push_at(now)
        self.push_n[i] = 0.0 if push is None else float(np.linalg.norm(push.force))
        full, swing = segment.states()
        if push is not None and push.during_swing is None:
            push.during_swing = bool(np.any(swing))
        error = segment.dcm_error()
        if error is not None and not error <= SETTLED_DCM_M:
            self.settled_since = None
        elif self.settled_since is None:
            self.settled_since = now
        tau = np.asarray(tau, dtype=float)
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            self.nan_steps += 1
            self._fail(now, "nan")
        with np.errstate(invalid="ignore"):
            over = float(np.nanmax(np.abs(tau) - robot.tau_max, initial=-math.inf))
            joints = q[7:]
            out = float(np.nanmax(np.maximum(joints - robot.q_upper, robot.q_lower - joints), initial=-math.inf))
        self.tau_over[i], self.joint_over[i] = over, out
        if over > TAU_TOL_NM:
            self._fail(now, "torque_limit")
        if out > 0.0:
            self._fail(now, "joint_limit")
        rung = result.rung if result is not None else Rung.QP
        self.rung[i] = list(Rung).index(rung)
        if rung in FALLBACK_CHAIN:
            self.fallbacks[rung.value] += 1
            self.qp_failures += 1
            self._fail(now, "qp_failure")
        # The friction and normal-force checks read the QP's forces: a JT or brake step solved no QP, its forces
        # are those rigid contacts would exert under its torque (a falling robot's, pulling on the floor).
        forces = result.forces if result is not None and rung in (Rung.QP, Rung.RELAXED) else {}
        ratios, normals = [], []
        for j, contact in enumerate(segment.contacts):
            f = forces.get(contact.name)
            if f is None:
                continue
            fz = float(f[2])
            if fz > LOADED_N:
                ratios.append(math.hypot(float(f[0]), float(f[1])) / (MU * fz))
            if full[j]:
                normals.append(fz)
        if ratios:
            self.friction[i] = max(ratios)
            if self.friction[i] > 1.0 + FRICTION_TOL:
                self._fail(now, "friction")
        if normals:
            self.normal[i] = min(normals)
            if self.normal[i] < MIN_NORMAL_FORCE - NORMAL_TOL_N:
                self._fail(now, "normal_force")
        if not np.all(np.isfinite(q)) or fallen(robot, q, self.standing_height):
            pushes = self._open(now)
            for p in pushes:
                p.outcome = "fell"
            begun = [p for p in self.pushes if p.start <= now + 1e-12]
            self.falls.append({"t_s": now, "push": pushes[-1] if pushes else None,
                               "within_envelope": all(p.within_envelope for p in pushes),
                               "since_push_end_s": now - begun[-1].end if begun else None})
            self._fail(now, "fall")
            self.fell = True
            runner.stop()


@dataclass
class LeggedSoakLog:
    """What a legged soak saw: the checks' figures, the pushes, the falls, every step's figures."""

    robot: str
    gait: str
    seed: int
    duration: float
    dt: float
    checks: SoakChecks
    ranges: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """The steps' soak times [s]."""
        return self.checks.t[: self.checks.n]

    def metrics(self) -> dict[str, Any]:
        """The JSON's figures (``wbc soak --robot go2|g1 --json``)."""
        c, n = self.checks, self.checks.n
        pushes = [p for p in c.pushes if p.start < (c.t[n - 1] if n else 0.0) + self.dt / 2]
        survived = [p.impulse for p in pushes if p.outcome == "survived"]
        first = None if c.first_failure is None else {
            **c.first_failure, "push": None if c.first_failure["push"] is None else c.first_failure["push"].as_dict()}
        falls = [{**f, "push": None if f["push"] is None else f["push"].as_dict()} for f in c.falls]
        normal, friction = c.normal[:n], c.friction[:n]
        return {
            "robot": self.robot, "gait": self.gait, "seed": self.seed, "duration_s": self.duration,
            "simulated_s": n * self.dt,
            "nan_steps": int(c.nan_steps),
            "max_tau_over_limit_nm": float(max(0.0, np.max(c.tau_over[:n], initial=0.0))),
            "max_joint_over_range_rad": float(max(0.0, np.max(c.joint_over[:n], initial=0.0))),
            "fallbacks": dict(c.fallbacks),
            "pushes": len(pushes),
            "pushes_during_swing": sum(1 for p in pushes if p.during_swing),
            "pushes_within_envelope": sum(1 for p in pushes if p.within_envelope),
            "max_friction_ratio": float(np.nanmax(friction)) if np.isfinite(friction).any() else None,
            "min_normal_force_n": float(np.nanmin(normal)) if np.isfinite(normal).any() else None,
            "qp_failures": int(c.qp_failures),
            "falls": len(c.falls),
            "falls_within_envelope": sum(1 for f in c.falls if f["within_envelope"]),
            "largest_push_survived_ns": max(survived) if survived else None,
            "first_failure": first,
            "fall_list": falls,
            "schedule": self.ranges,
            "push_list": [p.as_dict() for p in pushes],
            **self.meta,
        }

    def save(self, path: str) -> str:
        """Every step's figures, the pushes and the falls in an ``.npz`` file."""
        c, n = self.checks, self.checks.n
        pushes = [p for p in c.pushes if p.start <= (c.t[n - 1] if n else 0.0)]
        np.savez_compressed(
            path, t=c.t[:n], base_z=c.base_z[:n], tilt_deg=c.tilt[:n], tau_over_limit_nm=c.tau_over[:n],
            joint_over_range_rad=c.joint_over[:n], friction_ratio=c.friction[:n], min_normal_force_n=c.normal[:n],
            push_force_n=c.push_n[:n], rung=np.array([list(Rung)[r].value for r in c.rung[:n]]),
            command=c.commands[:n],
            push_start=np.array([p.start for p in pushes]), push_duration=np.array([p.duration for p in pushes]),
            push_force=np.array([p.force for p in pushes]).reshape(-1, 3),
            push_body=np.array([p.body for p in pushes]), push_outcome=np.array([p.outcome for p in pushes]),
            push_within_envelope=np.array([p.within_envelope for p in pushes]),
            fall_t=np.array([f["t_s"] for f in c.falls]), reset_t=np.array(c.resets),
        )
        return path


def legged_soak(robot_name: str, gait: str, duration: float, seed: int = 0, hooks: Sequence[Hook] = (),
                force_range: tuple[float, float] | None = None, faults: Faults | None = None) -> LeggedSoakLog:
    """Run the legged soak (see the module's text) and return its log.

    Args:
        robot_name: ``"go2"`` or ``"g1"``.
        gait: One of the robot's :data:`GAITS`.
        duration: Simulated time [s], > 0.
        seed: The schedule's seed, >= 0.
        hooks: More parts of each start's loop, called first (a
            :class:`wbc.apps.runner.StopRequest` ends the soak:
            ``meta["stopped_at_s"]`` says when).
        force_range: The pushes' force range [N]; default the robot's :data:`FORCE_RANGE_N`.
        faults: The plant's faults and model error on every start (:class:`wbc.apps.faults.Faults`;
            the noise's seed is theirs plus the start's number).

    Raises:
        TaskDefinitionError: An unknown robot or gait, a bad duration, seed or force range.
    """
    if robot_name not in GAITS:
        msg = f"robot must be one of {', '.join(GAITS)}, got {robot_name!r}"
        raise TaskDefinitionError(msg)
    if gait not in GAITS[robot_name]:
        msg = f"gait for the {robot_name} must be one of {', '.join(GAITS[robot_name])}, got {gait!r}"
        raise TaskDefinitionError(msg)
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0.0):
        msg = f"duration must be a finite number > 0 [s], got {duration!r}"
        raise TaskDefinitionError(msg)
    if not isinstance(seed, int) or seed < 0:
        msg = f"seed must be an integer >= 0, got {seed!r}"
        raise TaskDefinitionError(msg)
    if force_range is not None and not (0.0 <= force_range[0] <= force_range[1] and math.isfinite(force_range[1])):
        msg = f"force_range must be (low, high) with 0 <= low <= high [N], got {force_range!r}"
        raise TaskDefinitionError(msg)
    from wbc.apps.balance import load
    from wbc.robots.legged import stance

    robot = load(robot_name)
    dt = robot.dt
    total = max(1, round(duration / dt))
    draws = SoakDraws(robot_name, gait, seed, force_range)
    checks = SoakChecks(robot, draws, total, float(stance(robot)[2]))
    meta: dict[str, Any] = {}
    done = 0
    while done < total:
        t0 = done * dt
        if gait == "stand":
            command, until = np.zeros(3), math.inf
        else:
            command, hold = draws.command()
            until = t0 + hold
        segment = build_segment(robot, gait, command, (total - done) * dt)
        checks.begin(t0, segment, command, until)
        driver, loop, sim = segment.driver, [*hooks, *segment.hooks, checks], MujocoSim(robot)
        if faults is not None:
            driver, loop, sim = replace(faults, seed=faults.seed + len(checks.resets)).apply(robot, driver, loop)
        runner = Runner(robot, driver, loop, sim=sim)
        runner.run(total - done)
        done += runner.k
        if runner.stopped and not checks.fell:  # a hook (Ctrl-C) ended the soak
            meta["stopped_at_s"] = done * dt
            break
    n = checks.n
    for push in checks.pushes:  # the last steps' recoveries
        if (push.outcome == "unfinished" and n and checks.t[n - 1] + dt >= push.end + RECOVERY_S
                and checks.settled(checks.t[n - 1])):
            push.outcome = "survived"
    if faults is not None:
        meta["faults"] = faults.as_dict()  # (an estimator's errors are per start: not summed here)
    return LeggedSoakLog(robot_name, gait, seed, duration, dt, checks, draws.ranges(), meta)
