"""The plant-fault options shared by ``wbc balance``, ``wbc walk`` and ``wbc soak --robot go2|g1``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from wbc.apps.cli._common import finite, integer, nonnegative, positive

if TYPE_CHECKING:
    import argparse

    from wbc.apps.faults import Faults


def add_fault_options(parser: argparse.ArgumentParser) -> None:
    """Add the fault options (:class:`wbc.apps.faults.Faults`; every default is no fault)."""
    g = parser.add_argument_group(
        "plant faults and model error (wbc.apps.faults; the controller is not told of them)")
    g.add_argument("--encoder-noise", type=nonnegative, nargs=2, default=None, metavar=("RAD", "RAD_S"),
                   help="white noise of the joint encoders: position [rad] and velocity [rad/s] (std)")
    g.add_argument("--encoder-bias", type=nonnegative, default=0.0, metavar="RAD",
                   help="each joint's encoder bias, drawn once uniform in +-RAD [rad]")
    g.add_argument("--base-noise", type=nonnegative, nargs=3, default=None, metavar=("RAD", "RAD_S", "M_S"),
                   help="white noise of the base state: orientation [rad per axis], angular velocity [rad/s], "
                   "linear velocity [m/s] (std)")
    g.add_argument("--base-delay", type=integer(0), default=0, metavar="STEPS",
                   help="the base state the controller gets is STEPS control periods old (1 ms each)")
    g.add_argument("--control-delay", type=integer(0), default=0, metavar="STEPS",
                   help="the motors get each torque STEPS control periods late (1 ms each)")
    g.add_argument("--torque-gain", type=positive, default=1.0, metavar="G",
                   help="the motors apply G times the torque they track (default: 1)")
    g.add_argument("--motor-tau", type=nonnegative, default=0.0, metavar="S",
                   help="the motors' first-order time constant [s] (default: 0, none)")
    g.add_argument("--payload", type=nonnegative, default=0.0, metavar="KG",
                   help="a mass on the base that the controller's model does not have [kg]")
    g.add_argument("--payload-offset", type=finite, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="where the payload sits, base frame [m] (default: 0 0 0, the base's origin)")
    g.add_argument("--estimator", action="store_true",
                   help="feed the controller the leg odometry's base position and velocity (IMU and stance legs, "
                   "wbc.estimation.LegOdometry) instead of MuJoCo's true ones; the JSON gives the estimate's error")
    g.add_argument("--floor-mu", type=positive, default=None, metavar="MU",
                   help="the floor's friction coefficient in MuJoCo (the QP assumes 0.6; the model's is 0.8)")


def faults_from_args(args: argparse.Namespace, seed: int = 0) -> Faults | None:
    """The :class:`~wbc.apps.faults.Faults` the options name, ``None`` when none is set.

    Raises:
        TaskDefinitionError: A bad value (the message names the field).
    """
    from wbc.apps.faults import Faults

    fields: dict[str, Any] = {
        "encoder_noise": tuple(args.encoder_noise) if args.encoder_noise is not None else (0.0, 0.0),
        "encoder_bias": args.encoder_bias,
        "base_noise": tuple(args.base_noise) if args.base_noise is not None else (0.0, 0.0, 0.0),
        "base_delay": args.base_delay, "control_delay": args.control_delay, "torque_gain": args.torque_gain,
        "motor_tau": args.motor_tau, "payload": args.payload,
        "payload_offset": tuple(args.payload_offset) if args.payload_offset is not None else (0.0, 0.0, 0.0),
        "floor_mu": args.floor_mu, "seed": seed, "estimator": bool(args.estimator),
    }
    if args.payload_offset is not None and not args.payload > 0.0:
        from wbc.exceptions import WbcError

        msg = "--payload-offset places a --payload: give --payload KG too"
        raise WbcError(msg)
    faults = Faults(**fields)
    return faults if faults.changed else None
