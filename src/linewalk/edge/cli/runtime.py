"""Command line of the runtime side: ``linewalk robot ...`` and ``linewalk ground ...``.

    linewalk ground init DIR --robot r1 [--robot r2]   # CA, certificates, broker, bundles, config
    linewalk ground serve --config DIR/ground.toml     # store, acknowledge, HTTPS dashboard
    linewalk ground user add --config C --user NAME --role operator   # password from stdin
    linewalk ground user list | remove | passwd --config C ...
    linewalk ground command --config C --robot r1 stop
    linewalk ground backup --config C --out FILE       # online copy of the store
    linewalk robot --bundle DIR/robots/r1 --backend simulated-hardware --mission M --speedup 50

Secrets are read from files, never from the command line. A robot reads only its bundle
(``mqtt.password``, ``command.key``, ``ca.crt``). Bad input (a flag, the config file, the users
file) is one message naming the field, the value and what was expected, and exit code 2.

The robot's command is in :mod:`linewalk.edge.cli.robot`, the ground station's in
:mod:`linewalk.edge.cli.ground`, what they share in :mod:`linewalk.edge.cli.runtime_common`;
every name is importable from here as before.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from linewalk.edge.cli.ground import (
    _address,
    _ground_command,
    _ground_serve,
    _ground_user,
    _keys,
    _load,
    _read_password,
    ground_main,
    ground_parser,
)
from linewalk.edge.cli.robot import _hardware, _robot_setup, robot_main, robot_parser
from linewalk.edge.cli.runtime_common import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    LOG_FORMAT,
    SIGNAL_FLUSH_S,
    BadInput,
    _count,
    _help,
    _hex_key,
    _log_level,
    _logging,
    _non_negative,
    _number,
    _port,
    _positive,
    _secret,
    _whole,
)

# the names this module held before it was split, importable from here as before
__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILED",
    "EXIT_OK",
    "LOG_FORMAT",
    "SIGNAL_FLUSH_S",
    "BadInput",
    "_address",
    "_count",
    "_ground_command",
    "_ground_serve",
    "_ground_user",
    "_hardware",
    "_help",
    "_hex_key",
    "_keys",
    "_load",
    "_log_level",
    "_logging",
    "_non_negative",
    "_number",
    "_port",
    "_positive",
    "_read_password",
    "_robot_setup",
    "_secret",
    "_whole",
    "ground_main",
    "ground_parser",
    "main",
    "robot_main",
    "robot_parser",
]


def main(argv: Sequence[str] | None = None) -> int:
    from linewalk.core.params.base import ParameterError
    from linewalk.edge.ground.auth import UsersError
    from linewalk.edge.telemetry.schema import SchemaError

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("robot", "ground"):
        print("usage: linewalk {robot,ground} ...", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        if argv[0] == "robot":
            return robot_main(argv[1:])
        return ground_main(argv[1:])
    except SystemExit as stop:  # argparse: --help (0) or a usage error (2)
        return stop.code if isinstance(stop.code, int) else EXIT_BAD_INPUT
    except (BadInput, UsersError, ParameterError, SchemaError) as error:
        print(f"linewalk {argv[0]}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        print(f"linewalk {argv[0]}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
