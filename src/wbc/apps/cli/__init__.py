"""The ``wbc`` command line; one module per subcommand."""

from __future__ import annotations

import logging
import os
import sys
from typing import TYPE_CHECKING

from wbc.apps.cli import balance, bench, kernels, push, run, soak, sweep, walk, wipe
from wbc.apps.cli._common import INTERRUPTED, Parser
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    import argparse
    from collections.abc import Sequence

#: Subcommand modules, each with ``add_parser(subparsers)``.
COMMANDS = [push, bench, wipe, soak, sweep, run, balance, walk, kernels]


def build_parser() -> argparse.ArgumentParser:
    """Return the ``wbc`` argument parser."""
    parser = Parser(
        prog="wbc",
        description="QP-based whole-body control of torque-controlled arms: the Panda, the UR5, the xArm7, any URDF.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wbc`` console script."""
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        kernels.first_run(args)
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
    except WbcError as error:
        print(f"wbc {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a second Ctrl-C, or one before the run
        print(f"wbc {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return 141  # 128 + SIGPIPE, as a command killed by the closed pipe would
    return code


def _quiet_stdout() -> None:
    """Point stdout at the null device: the reader left, and Python's final flush must not complain."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real descriptor (pytest's capture)
        pass

