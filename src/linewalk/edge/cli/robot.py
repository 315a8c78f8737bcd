"""``linewalk robot``: the parser, the robot's setup and its run on the simulated or the Linux
board's hardware."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
from pathlib import Path
from typing import Any

from linewalk.edge.cli.backends import backend_name, backends_help
from linewalk.edge.cli.common import (
    EXIT_OK,
    BadInput,
    DefaultsHelpFormatter,
    add_log_level,
    count,
    non_negative,
    port,
    positive,
    read_hex_key,
    read_secret,
    start_logging,
)
from linewalk.edge.telemetry.bundle import BROKER_FILE, DEFAULT_BROKER_PORT, read_broker_port

#: how long a robot stopped by SIGTERM/SIGINT waits for its outbox to be acknowledged [s]
SIGNAL_FLUSH_S = 2.0

# ---------------------------------------------------------------- parser


def add_robot_parser(sub: Any) -> None:
    """The ``robot`` command's parser (on the command line's subparsers)."""
    p = sub.add_parser(
        "robot",
        help="run the robot runtime (linewalk robot --help)",
        formatter_class=DefaultsHelpFormatter,
        description="Run the robot runtime: the closed loop on a "
        "hardware layer, telemetry through a durable outbox to the "
        "broker (TLS), signed commands from the ground.",
    )
    _run_flags(p)
    _broker_flags(p)
    _outbox_flags(p)
    add_log_level(p)
    p.set_defaults(handler=_robot_main)


def _run_flags(p: argparse.ArgumentParser) -> None:
    """What runs: the backend, the mission, the strategy, how fast and how long."""
    p.add_argument("--backend", type=backend_name, required=True, help=backends_help())
    p.add_argument("--mission", type=Path, required=True, help="mission TOML file")
    p.add_argument("--strategy", default=None, help="strategy (default: the mission's)")
    p.add_argument(
        "--speedup",
        type=non_negative,
        default=1.0,
        help="multiple of real time (0: as fast as possible)",
    )
    p.add_argument(
        "--check-twin",
        action="store_true",
        help="the check before departure runs the digital twin too (thermal stops, "
        "energy; seconds before the robot moves), not only the speed envelope",
    )
    p.add_argument(
        "--telemetry-period-s",
        type=positive,
        default=None,
        help="mission time between telemetry records [s] (default: every control period)",
    )
    p.add_argument(
        "--max-time-s",
        type=positive,
        default=None,
        help="end the run after this mission time [s] (default: the mission's)",
    )
    p.add_argument(
        "--board-config", type=Path, default=None, help="board TOML (linux backend only)"
    )


def _broker_flags(p: argparse.ArgumentParser) -> None:
    """Who the robot is and where its broker is."""
    p.add_argument(
        "--bundle",
        type=Path,
        required=True,
        help="the robot's credentials bundle from `linewalk ground init` "
        "(mqtt.password, command.key, ca.crt)",
    )
    p.add_argument("--robot-id", default=None, help="robot id (default: the bundle folder's name)")
    p.add_argument(
        "--broker-host",
        default="127.0.0.1",
        help="broker host name or address; must be named in its certificate",
    )
    p.add_argument(
        "--broker-port",
        type=port,
        default=None,
        help=f"broker TLS port (default: the bundle's {BROKER_FILE}, else {DEFAULT_BROKER_PORT})",
    )


def _outbox_flags(p: argparse.ArgumentParser) -> None:
    """The durable outbox and how the link empties it."""
    p.add_argument(
        "--outbox",
        type=Path,
        default=Path("robot-outbox.db"),
        help="the durable outbox database (also keeps the command counter and an operator stop)",
    )
    p.add_argument(
        "--outbox-budget-records",
        type=count,
        default=200_000,
        help="records the outbox holds before it drops the oldest telemetry",
    )
    p.add_argument(
        "--fsync",
        choices=("full", "normal"),
        default="full",
        help="outbox durability: full survives a power cut, normal a process crash",
    )
    p.add_argument(
        "--flush-timeout-s",
        type=non_negative,
        default=10.0,
        help="at the end, wait this long for the outbox to be acknowledged [s]",
    )
    p.add_argument(
        "--retransmit-s",
        type=positive,
        default=5.0,
        help="resend a batch unacknowledged this long [s] (doubling)",
    )


# ---------------------------------------------------------------- the run


def _robot_setup(args: argparse.Namespace) -> tuple[Any, str, Any, bytes]:
    from linewalk.core.mission import load_mission
    from linewalk.core.params.base import ParameterError
    from linewalk.edge.telemetry.link import BrokerAddress
    from linewalk.edge.telemetry.schema import SchemaError, check_robot_id

    bundle: Path = args.bundle
    if not bundle.is_dir():
        raise BadInput(
            f"--bundle {bundle}: not a folder (expected the robot's bundle from "
            "`linewalk ground init`)"
        )
    robot_id = args.robot_id or bundle.resolve().name
    try:
        check_robot_id(robot_id)
        mission = load_mission(args.mission)
    except (ParameterError, SchemaError) as error:
        raise BadInput(str(error)) from None
    except OSError as error:
        raise BadInput(f"--mission {args.mission}: {error.strerror or error}") from None
    password = read_secret(bundle / "mqtt.password", "--bundle")
    key = read_hex_key(bundle / "command.key", "--bundle")
    ca = bundle / "ca.crt"
    if not ca.is_file():
        raise BadInput(f"--bundle: {ca} is missing (the CA certificate that verifies the broker)")
    address = BrokerAddress(args.broker_host, broker_port_of(args), robot_id, password, str(ca))
    return mission, robot_id, address, key


def broker_port_of(args: argparse.Namespace) -> int:
    """--broker-port, else the port the bundle was made for, else the default."""
    if args.broker_port is not None:
        return int(args.broker_port)
    try:
        port_in_bundle = read_broker_port(args.bundle)
    except ValueError as error:
        raise BadInput(f"--bundle: {error}") from None
    return DEFAULT_BROKER_PORT if port_in_bundle is None else port_in_bundle


def _robot_main(args: argparse.Namespace) -> int:
    start_logging(args.log_level)
    os.umask(0o077)
    mission, robot_id, address, command_key = _robot_setup(args)
    hardware = None if args.backend == "mission-simulator" else _hardware(args, mission)
    try:
        return _robot_run(args, mission, robot_id, address, command_key, hardware)
    finally:
        # whatever ended the run (its end, a signal, an exception anywhere above): outputs
        # safe, PWM off and the clamp engaged (close is idempotent)
        _close(hardware)


def _close(hardware: Any) -> None:
    if hardware is None:
        return
    hardware.close()
    logging.getLogger("linewalk.edge.runtime").info("hardware closed: outputs off, clamp engaged")


class _SignalStop:
    """SIGTERM, SIGINT and SIGHUP end the run: a flag, and the runtime's stop once it exists
    (the outputs go safe on the way out)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.runtime: Any = None

    def __call__(self, signum: int, frame: object) -> None:
        self.event.set()
        if self.runtime is not None:
            self.runtime.stop()


def _robot_run(
    args: argparse.Namespace,
    mission: Any,
    robot_id: str,
    address: Any,
    command_key: bytes,
    hardware: Any,
) -> int:
    from linewalk.edge.runtime.loop import line_profile
    from linewalk.edge.telemetry.link import RobotLink
    from linewalk.edge.telemetry.outbox import Outbox

    outbox = Outbox(str(args.outbox), args.outbox_budget_records, args.fsync)
    step_s = mission.config.simulation.step_s
    period = (args.telemetry_period_s or step_s) / args.speedup if args.speedup > 0 else None
    link = RobotLink(
        robot_id,
        outbox,
        address,
        retransmit_s=args.retransmit_s,
        profile=line_profile(mission, robot_id),
        telemetry_period_s=period,
    )
    stop = _SignalStop()
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(signum, stop)
    log = logging.getLogger("linewalk.edge.runtime")
    log.info(
        "robot %s: boot %s, outbox %s holds %d records",
        robot_id,
        outbox.boot_id,
        args.outbox,
        len(outbox),
    )
    if hardware is None:  # the mission-simulator backend
        _publish_simulation(args, mission, robot_id, outbox, link)
    else:
        _run_runtime(args, mission, robot_id, command_key, hardware, outbox, link, stop)
    # stopped by a signal: a short flush only (what is left is sent by the next start)
    link.stop(
        flush_timeout_s=min(args.flush_timeout_s, SIGNAL_FLUSH_S)
        if stop.event.is_set()
        else args.flush_timeout_s
    )
    log.info("robot %s: %d records left in the outbox; link %s", robot_id, len(outbox), link.stats)
    outbox.close()
    return EXIT_OK


def _publish_simulation(
    args: argparse.Namespace, mission: Any, robot_id: str, outbox: Any, link: Any
) -> None:
    """The mission-simulator backend: the mission simulator's own run, published as it goes."""
    from linewalk.edge.telemetry.simbridge import SimulationPublisher
    from linewalk.running.sim.simulator import simulate

    link.start()
    publisher = SimulationPublisher(
        mission,
        outbox,
        period_s=args.telemetry_period_s or 0.0,
        speedup=args.speedup,
        on_record=link.wake,
    )
    simulate(mission, args.strategy, on_step=publisher)
    logging.getLogger("linewalk.edge.runtime").info(
        "robot %s: simulation published, %d records", robot_id, publisher.records
    )


def _run_runtime(
    args: argparse.Namespace,
    mission: Any,
    robot_id: str,
    command_key: bytes,
    hardware: Any,
    outbox: Any,
    link: Any,
    stop: _SignalStop,
) -> None:
    """The robot runtime on ``hardware`` (simulated or the board's), commands from the link."""
    from linewalk.edge.runtime.loop import RobotRuntime

    log = logging.getLogger("linewalk.edge.runtime")
    runtime = RobotRuntime(
        mission,
        hardware,
        outbox,
        robot_id,
        command_key=command_key,
        strategy=args.strategy,
        speedup=args.speedup,
        telemetry_period_s=args.telemetry_period_s,
        max_time_s=args.max_time_s,
        on_record=link.wake,
        check_twin=args.check_twin,
    )
    stop.runtime = runtime
    if runtime.gate.stopped:
        log.warning(
            "robot %s: an operator stop is in force (kept from before this start): "
            "holding until an authenticated resume",
            robot_id,
        )
    link.on_command = runtime.on_command
    link.settings = runtime.operator.settings
    runtime.operator.on_settings = link.announce_status
    link.start()
    if stop.event.is_set():
        runtime.stop()
    try:
        reason = runtime.run()
    finally:
        _close(hardware)  # before the flush, which may take seconds
    log.info(
        "robot %s: runtime ended (%s) after %d steps, %d overruns",
        robot_id,
        reason,
        runtime.stats.steps,
        runtime.stats.overruns,
    )


def _hardware(args: argparse.Namespace, mission: Any) -> Any:
    if args.backend == "simulated-hardware":
        from linewalk.edge.runtime.hardware import SimHardware

        return SimHardware(mission)
    from linewalk.core.params import presets
    from linewalk.core.params.base import ParameterError, build
    from linewalk.edge.runtime.hardware import LinuxBoardConfig, LinuxHardware

    if args.board_config is None:
        raise BadInput("--backend linux needs --board-config")
    try:
        board = build(
            LinuxBoardConfig, presets.read_toml(args.board_config), str(args.board_config)
        )
    except ParameterError as error:
        raise BadInput(str(error)) from None
    try:
        return LinuxHardware(board, mission.line, drivetrain=mission.drivetrain())
    except ParameterError as error:
        raise BadInput(str(error)) from None
