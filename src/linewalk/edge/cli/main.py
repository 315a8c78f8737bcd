"""Command line: ``linewalk simulate | compare | plan | check | window | derating | heating |
presets | calibrate | robot | ground | sweep | sweep-report``.

One argparse tree: each command group builds its own sub-parsers and handlers —
:mod:`linewalk.edge.cli.mission` (simulate, compare, check; plan and window from
:mod:`linewalk.edge.cli.planning`),
:mod:`linewalk.edge.cli.motor` (derating, heating, presets), :mod:`linewalk.edge.cli.calibrate`,
:mod:`linewalk.edge.cli.robot`, :mod:`linewalk.edge.cli.ground` and :mod:`linewalk.edge.cli.sweep`;
what they share is in :mod:`linewalk.edge.cli.common`.

Every flag spells its unit (``--ambient-c``, ``--step-s``, ``--current-a``). Invalid input (a
mission or preset that fails validation, a broken tower ledger, a missing file, a users or
config file of the ground station) is reported on stderr as a message, without a traceback, and
the exit code is 2. Run ``linewalk CMD --help``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from linewalk.core.line.ledger import LedgerError
from linewalk.core.params.base import ParameterError
from linewalk.core.version import VERSION
from linewalk.core.weather.series import WeatherError
from linewalk.edge.cli.calibrate import add_calibrate_parser
from linewalk.edge.cli.common import (
    EXIT_BAD_INPUT,
    BadInput,
    DefaultsHelpFormatter,
    os_error_message,
)
from linewalk.edge.cli.ground import add_ground_parser
from linewalk.edge.cli.mission import add_mission_parsers
from linewalk.edge.cli.motor import add_motor_parsers
from linewalk.edge.cli.robot import add_robot_parser
from linewalk.edge.cli.sweep import add_sweep_commands
from linewalk.edge.ground.auth import UsersError
from linewalk.edge.telemetry.schema import SchemaError

#: what a command reports as bad input: one line on stderr naming the field, exit code 2
INPUT_ERRORS: tuple[type[Exception], ...] = (
    ParameterError,
    LedgerError,
    BadInput,
    WeatherError,
    UsersError,
    SchemaError,
)


def build_parser() -> argparse.ArgumentParser:
    """The command line's one parser: every command a sub-parser with its ``handler``."""
    parser = argparse.ArgumentParser(
        prog="linewalk",
        formatter_class=DefaultsHelpFormatter,
        description="Digital twin of a power-line inspection robot braking down catenary spans.",
    )
    parser.add_argument("--version", action="version", version=f"linewalk {VERSION}")
    # not dest="command": `linewalk ground command` has an argument of that name
    sub = parser.add_subparsers(dest="command_name", required=True, metavar="COMMAND")
    add_mission_parsers(sub)
    add_motor_parsers(sub)
    add_calibrate_parser(sub)
    add_robot_parser(sub)
    add_ground_parser(sub)
    add_sweep_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (0 ok, 2 bad input; a command's own codes
    are in its ``--help``)."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(arguments)
    except SystemExit as stop:  # argparse: --help (0) or a usage error (2)
        return stop.code if isinstance(stop.code, int) else EXIT_BAD_INPUT
    try:
        code: int = args.handler(args)
        return code
    except INPUT_ERRORS as error:
        print(f"linewalk {args.command_name}: error: {error}", file=sys.stderr)
    except OSError as error:
        message = os_error_message(error, args)
        print(f"linewalk {args.command_name}: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
