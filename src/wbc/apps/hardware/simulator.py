"""Start and stop the FR3 protocol simulator (``franka-sim``) on a loopback address, for tests and measurements.

``franka-sim`` pins its own numpy, so it lives in its own environment
(``.venv-franka-sim/`` at the repository root, made by :data:`SETUP_COMMAND`)
and runs as a separate process: the FR3's network protocol on
``ADDRESS:1337`` (the only port libfranka connects to), MuJoCo inside with a
1 ms step, the shipped FR3 model (``$FR3_MJCF``), and the robot's
communication and motion-limit reflexes on. It binds one loopback address
(127.0.0.2, 127.0.0.3, ...), never another interface, so runs side by side do
not collide. It is stopped by its process id.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from pathlib import Path
from typing import IO, Any

from wbc.exceptions import WbcError
from wbc.robots.fr3 import fr3_mjcf

#: The simulator's environment, at the repository root.
SIM_VENV = Path(__file__).resolve().parents[4] / ".venv-franka-sim"  # src/wbc/apps/hardware/ -> the root

#: The command that makes it (from the repository root).
SETUP_COMMAND = "python3 -m venv .venv-franka-sim && .venv-franka-sim/bin/pip install franka-sim==1.1.7"

#: libfranka's FCI command port.
FCI_PORT = 1337

#: How long the simulator may take to serve its first connection [s].
STARTUP_TIMEOUT = 90.0

# Run in the simulator's interpreter: the FR3 server alone (no gripper, whose port 1338
# would collide), bound to one address, with the robot's reflexes enforced. It first drops any
# real-time priority it inherited from its parent (a thread libfranka raised, see
# wbc.apps.hardware.franka.connect): a simulator that runs flat out at SCHED_FIFO trips the
# kernel's real-time throttling, which stalls the client's real-time loop too.
_SERVER = """
import logging, os, sys
if hasattr(os, "sched_setscheduler"):
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
from franka_sim import FrankaSimServer
FrankaSimServer(host=sys.argv[1], port=int(sys.argv[2]), enable_gripper=False,
                enforce_comm_constraints=True, enforce_motion_limits=True).start()
"""


def simulator_python(venv: Path = SIM_VENV) -> Path | None:
    """The simulator environment's interpreter (``$FRANKA_SIM_PYTHON`` if set), or ``None`` if it is missing."""
    override = os.environ.get("FRANKA_SIM_PYTHON")
    python = Path(override) if override else venv / "bin" / "python"
    return python if python.is_file() else None


def free_loopback_address(first: int = 2, last: int = 254) -> str:
    """Return the first address 127.0.0.N (N from ``first``) on which port 1337 is free.

    Raises:
        WbcError: Every one of them is taken.
    """
    for n in range(first, last + 1):
        address = f"127.0.0.{n}"
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            try:
                probe.bind((address, FCI_PORT))
            except OSError:
                continue
            return address
    msg = f"no free loopback address from 127.0.0.{first} to 127.0.0.{last} on port {FCI_PORT}"
    raise WbcError(msg)


class FrankaSim:
    """One ``franka-sim`` process serving the FR3 protocol on ``host:1337``.

    Use as a context manager, or call :meth:`start` and :meth:`stop`.

    Args:
        host: A loopback address (127.x.y.z); ``None`` for a free one.
        python: The simulator environment's interpreter; ``None`` for :data:`SIM_VENV`'s.
        log_path: File the simulator's output goes to; ``None`` for the null device.

    Raises:
        WbcError: ``host`` is not a loopback address, or the environment is missing.
    """

    def __init__(self, host: str | None = None, python: Path | None = None, log_path: Path | None = None) -> None:
        if host is not None and not (isinstance(host, str) and host.startswith("127.")):
            msg = f"the simulator binds loopback addresses only (127.x.y.z), got {host!r}"
            raise WbcError(msg)
        python = python or simulator_python()
        if python is None:
            msg = f"the simulator's environment {SIM_VENV} is missing; make it with: {SETUP_COMMAND}"
            raise WbcError(msg)
        self.host = host or free_loopback_address()
        self.python = Path(python)
        self.log_path = log_path
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def pid(self) -> int | None:
        """Process id of the running simulator, or ``None``."""
        return None if self.process is None else self.process.pid

    def start(self, timeout: float = STARTUP_TIMEOUT) -> FrankaSim:
        """Start the process and wait until it serves a libfranka connection.

        Raises:
            WbcError: It exited, or did not answer within ``timeout`` seconds
                (the message has the end of its output when logged).
        """
        from wbc.apps.hardware.franka import connect, franka_module

        franka_module()  # pylibfranka is installed, or a WbcError now
        env = {**os.environ, "FR3_MJCF": str(fr3_mjcf()), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        out: IO[Any] | int = open(self.log_path, "w") if self.log_path else subprocess.DEVNULL  # noqa: SIM115
        try:
            self.process = subprocess.Popen(
                [str(self.python), "-c", _SERVER, self.host, str(FCI_PORT)],
                stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True,
            )
        finally:
            if not isinstance(out, int):
                out.close()
        deadline = time.monotonic() + timeout
        while True:
            if self.process.poll() is not None:
                msg = f"franka-sim on {self.host} exited with code {self.process.returncode}{self._tail()}"
                self.process = None
                raise WbcError(msg)
            try:
                connect(self.host)
                return self
            except Exception as error:  # noqa: BLE001 - not listening yet: libfranka's network error, of any type
                if time.monotonic() > deadline:
                    self.stop()
                    msg = f"franka-sim on {self.host} did not answer in {timeout:g} s ({error}){self._tail()}"
                    raise WbcError(msg) from None
                time.sleep(0.2)

    def _tail(self) -> str:
        if self.log_path is None or not Path(self.log_path).is_file():
            return ""
        return "; its output ends:\n" + Path(self.log_path).read_text(errors="replace")[-2000:]

    def stop(self, grace: float = 10.0) -> None:
        """Stop the process by its id: SIGTERM, then SIGKILL after ``grace`` seconds."""
        process = self.process
        if process is None:
            return
        self.process = None
        if process.poll() is None:
            os.kill(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.kill(process.pid, signal.SIGKILL)
                process.wait(timeout=grace)

    def kill(self) -> None:
        """Kill the process at once by its id (SIGKILL): the robot's connection is lost mid-motion."""
        if self.process is not None and self.process.poll() is None:
            os.kill(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=10.0)

    def __enter__(self) -> FrankaSim:  # noqa: PYI034 - a subclass would start the same process
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def main(argv: list[str] | None = None) -> int:
    """``python -m wbc.apps.hardware.simulator [ADDRESS]``: serve the simulated FR3 until interrupted."""
    import sys

    def interrupt(*_: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the stop below must not be interrupted
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)  # a terminated server stops its simulator too
    args = sys.argv[1:] if argv is None else argv
    try:
        sim = FrankaSim(args[0] if args else None).start()
    except WbcError as error:
        print(f"franka-sim: error: {error}", file=sys.stderr)
        return 2
    print(f"franka-sim serving the FR3 on {sim.host}:{FCI_PORT} (pid {sim.pid}); Ctrl+C stops it", flush=True)
    try:
        while sim.process is not None and sim.process.poll() is None:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
