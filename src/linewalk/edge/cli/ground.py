"""``linewalk ground``: the parser and its actions (init, serve, user, command, backup)."""

from __future__ import annotations

import argparse
import getpass
import os
import sys
from pathlib import Path
from typing import Any

from linewalk.edge.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    DefaultsHelpFormatter,
    add_log_level,
    non_negative,
    port,
    read_hex_key,
    read_secret,
    start_logging,
)

HELP = DefaultsHelpFormatter

# ---------------------------------------------------------------- ground


def add_ground_parser(sub: Any) -> None:
    """The ``ground`` command's parser (on the command line's subparsers)."""
    p = sub.add_parser(
        "ground",
        formatter_class=HELP,
        help="the ground station: init, serve, user, command, backup (linewalk ground --help)",
        description="The ground station: store and acknowledge the "
        "robots' telemetry, serve the HTTPS dashboard, send signed "
        "commands.",
    )
    p.set_defaults(handler=_ground_main)
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    _add_init_parser(actions)
    serve = actions.add_parser(
        "serve",
        formatter_class=HELP,
        help="subscribe, store, acknowledge, serve the HTTPS dashboard",
    )
    _config_flag(serve)
    add_log_level(serve)
    _add_user_parser(actions)
    _add_command_parser(actions)
    backup = actions.add_parser(
        "backup",
        formatter_class=HELP,
        help="an online copy of the store (SQLite backup API) while the station runs",
    )
    _config_flag(backup)
    backup.add_argument("--out", type=Path, required=True, help="the copy to write (0600)")


def _config_flag(q: argparse.ArgumentParser) -> None:
    q.add_argument(
        "--config",
        type=Path,
        required=True,
        help="the station's ground.toml (from `linewalk ground init`)",
    )


def _add_init_parser(actions: Any) -> None:
    init = actions.add_parser(
        "init",
        formatter_class=HELP,
        help="make a station folder: CA, certificates, broker config, robot "
        "bundles, ground.toml (run again to add robots)",
        description="Make or extend a ground-station folder (nothing that "
        "exists is changed; new robots are added).",
    )
    init.add_argument("directory", type=Path, help="the station's folder")
    init.add_argument(
        "--robot",
        action="append",
        default=[],
        metavar="ID",
        help="a robot id; repeat for several (default: none)",
    )
    init.add_argument(
        "--broker-port",
        type=port,
        default=8883,
        help="Mosquitto's TLS port (written to mosquitto.conf and ground.toml)",
    )
    init.add_argument(
        "--broker-bind",
        default="127.0.0.1",
        help="address Mosquitto listens on (0.0.0.0 for a real network)",
    )
    init.add_argument(
        "--http-port",
        type=port,
        default=8443,
        help="the dashboard's HTTPS port (written to a new ground.toml)",
    )
    init.add_argument(
        "--host",
        action="append",
        default=None,
        metavar="NAME",
        help="a host name or address the certificates name; repeat for several "
        "(default: localhost, 127.0.0.1, ::1)",
    )


def _add_user_parser(actions: Any) -> None:
    user = actions.add_parser(
        "user",
        formatter_class=HELP,
        help="dashboard users: list, add, remove, passwd (take effect without a restart)",
    )
    user_sub = user.add_subparsers(dest="user_action", required=True, metavar="USER_ACTION")
    for name, text in (
        ("list", "list the users and their roles"),
        ("add", "add a user (password read from stdin)"),
        ("remove", "remove a user (its sessions end)"),
        ("passwd", "change a user's password (stdin; its sessions end)"),
    ):
        q = user_sub.add_parser(name, help=text, formatter_class=HELP, description=text)
        _config_flag(q)
        if name != "list":
            q.add_argument("--user", required=True, help="user name")
        if name == "add":
            q.add_argument(
                "--role",
                choices=("viewer", "operator", "admin"),
                default="viewer",
                help="viewer: watch; operator: + commands; admin: + admin page",
            )


def _add_command_parser(actions: Any) -> None:
    cmd = actions.add_parser(
        "command",
        formatter_class=HELP,
        help="send one signed command to a robot (audited as the shell user)",
    )
    _config_flag(cmd)
    cmd.add_argument("--robot", required=True, help="robot id")
    cmd.add_argument(
        "command",
        choices=("stop", "resume", "set-temperature-difference-limit"),
        help="what to send",
    )
    cmd.add_argument(
        "--value-k",
        type=float,
        default=None,
        help="new ΔT_max [K] (set-temperature-difference-limit only)",
    )
    cmd.add_argument(
        "--wait-s", type=non_negative, default=10.0, help="wait this long for the broker [s]"
    )
    add_log_level(cmd)


def _load(config_path: Path) -> Any:
    from linewalk.core.params.base import ParameterError
    from linewalk.edge.ground.config import load_config

    try:
        return load_config(config_path)
    except ParameterError as error:
        raise BadInput(str(error)) from None


def _keys(secrets_dir: Path) -> dict[str, bytes]:
    if not secrets_dir.is_dir():
        raise BadInput(f"secrets_dir {secrets_dir}: not a folder")
    return {p.stem: read_hex_key(p, "secrets_dir") for p in sorted(secrets_dir.glob("*.key"))}


def client_address(loaded: Any, user: str) -> Any:
    from linewalk.edge.telemetry.link import BrokerAddress

    b = loaded.config.broker
    ca = loaded.path(b.ca_file)
    if not ca.is_file():
        raise BadInput(f"broker.ca_file = {str(ca)!r}: no such file")
    password = read_secret(
        loaded.path(loaded.config.secrets_dir) / f"{user}.password", "secrets_dir"
    )
    return BrokerAddress(b.host, b.port, user, password, str(ca), keepalive_s=b.keepalive_s)


def _read_password() -> str:
    text = getpass.getpass("password: ") if sys.stdin.isatty() else sys.stdin.readline()
    return text.rstrip("\n")


def _ground_user(args: argparse.Namespace) -> int:
    from linewalk.edge.ground.auth import Role, UsersFile

    loaded = _load(args.config)
    users = UsersFile(loaded.path(loaded.config.users_file))
    if args.user_action == "list":
        for u in users.read().values():
            print(f"{u.name}\t{u.role.value}")
        return EXIT_OK
    if args.user_action == "remove":
        users.remove(args.user)
        print(f"user {args.user} removed")
        return EXIT_OK
    password = _read_password()
    if args.user_action == "add":
        users.add(args.user, Role(args.role), password)
        print(f"user {args.user} added ({args.role})")
    else:
        users.passwd(args.user, password)
        print(f"password of {args.user} changed")
    return EXIT_OK


def _ground_command(args: argparse.Namespace) -> int:
    from linewalk.edge.ground.station import CommandRefused, GroundStation, Sender
    from linewalk.edge.ground.store import GroundStore
    from linewalk.edge.telemetry.schema import GROUND_CLI_USER

    loaded = _load(args.config)
    cfg = loaded.config
    keys = _keys(loaded.path(cfg.secrets_dir))
    store = GroundStore(loaded.path(cfg.database))
    station = GroundStation(
        store, client_address(loaded, GROUND_CLI_USER), keys, subscribe=False, limits=cfg.commands
    )
    station.start()
    try:
        name = args.command.replace("-", "_")
        if not station.wait_connected(args.wait_s):
            print(
                f"error: broker {cfg.broker.host}:{cfg.broker.port} not reachable within "
                f"{args.wait_s:g} s",
                file=sys.stderr,
            )
            return EXIT_FAILED
        sender = Sender(getpass.getuser(), "admin", "cli", "local")
        try:
            counter = station.send_command(args.robot, name, args.value_k, sender)
        except CommandRefused as error:
            print(f"error: not sent: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(
            f"{name} sent to {args.robot} (counter {counter}); its answer appears in the "
            "dashboard's command log"
        )
        return EXIT_OK
    finally:
        station.stop()
        store.close()


def _ground_serve(args: argparse.Namespace) -> int:
    from linewalk.edge.ground.service import serve

    loaded = _load(args.config)
    keys = _keys(loaded.path(loaded.config.secrets_dir))
    for name in ("certificate_file", "key_file"):
        path = loaded.path(getattr(loaded.config.http, name))
        if not path.is_file():
            raise BadInput(f"http.{name} = {str(path)!r}: no such file")
    from linewalk.edge.telemetry.schema import GROUND_USER

    return serve(loaded, keys, client_address(loaded, GROUND_USER))


def _ground_main(args: argparse.Namespace) -> int:
    os.umask(0o077)
    if args.action == "init":
        from linewalk.edge.ground import provision

        hosts = tuple(args.host) if args.host else provision.DEFAULT_HOSTS
        try:
            layout = provision.init(
                args.directory,
                args.robot,
                broker_port=args.broker_port,
                http_port=args.http_port,
                broker_bind=args.broker_bind,
                hosts=hosts,
            )
        except (ValueError, RuntimeError) as error:
            raise BadInput(str(error)) from None
        mismatch = provision.config_mismatch(layout, args.broker_port)
        if mismatch:
            print(f"warning: {mismatch}", file=sys.stderr)
        print(f"ground station folder ready: {layout.root}")
        print(f"  config       {layout.config}")
        print(f"  broker       mosquitto -c {layout.broker / 'mosquitto.conf'}")
        for robot in args.robot:
            print(
                f"  robot bundle {layout.bundle(robot)}  (copy it to {robot}; it holds "
                "that robot's secrets only)"
            )
        return EXIT_OK
    if args.action == "user":
        return _ground_user(args)
    if args.action == "backup":
        from linewalk.edge.ground.store import GroundStore

        loaded = _load(args.config)
        store = GroundStore(loaded.path(loaded.config.database))
        print(f"backup written: {store.backup(args.out)}")
        store.close()
        return EXIT_OK
    start_logging(args.log_level)
    if args.action == "command":
        return _ground_command(args)
    return _ground_serve(args)
