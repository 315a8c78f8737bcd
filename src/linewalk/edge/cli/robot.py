"""``linewalk robot``: the parser, the robot's setup and its run on the simulated or the Linux
board's hardware. Split out of :mod:`linewalk.edge.cli.runtime`."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from linewalk.edge.cli.backends import backend_name, backends_help
from linewalk.edge.cli.runtime_common import (
    EXIT_OK,
    SIGNAL_FLUSH_S,
    BadInput,
    _count,
    _help,
    _hex_key,
    _log_level,
    _logging,
    _non_negative,
    _port,
    _positive,
    _secret,
)
from linewalk.edge.telemetry.bundle import BROKER_FILE, DEFAULT_BROKER_PORT, read_broker_port

# ---------------------------------------------------------------- robot


def robot_parser() -> argparse.ArgumentParser:
    HELP = _help()
    p = argparse.ArgumentParser(
        prog="linewalk robot",
        formatter_class=HELP,
        description="Run the robot runtime: the closed loop on a "
        "hardware layer, telemetry through a durable outbox to the "
        "broker (TLS), signed commands from the ground.",
    )
    p.add_argument("--backend", type=backend_name, required=True, help=backends_help())
    p.add_argument("--mission", type=Path, required=True, help="mission TOML file")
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
        type=_port,
        default=None,
        help=f"broker TLS port (default: the bundle's {BROKER_FILE}, else {DEFAULT_BROKER_PORT})",
    )
    p.add_argument("--strategy", default=None, help="strategy (default: the mission's)")
    p.add_argument(
        "--speedup",
        type=_non_negative,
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
        type=_positive,
        default=None,
        help="mission time between telemetry records [s] (default: every control period)",
    )
    p.add_argument(
        "--max-time-s",
        type=_positive,
        default=None,
        help="end the run after this mission time [s] (default: the mission's)",
    )
    p.add_argument(
        "--outbox",
        type=Path,
        default=Path("robot-outbox.db"),
        help="the durable outbox database (also keeps the command counter and an operator stop)",
    )
    p.add_argument(
        "--outbox-budget-records",
        type=_count,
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
        "--board-config", type=Path, default=None, help="board TOML (linux backend only)"
    )
    p.add_argument(
        "--flush-timeout-s",
        type=_non_negative,
        default=10.0,
        help="at the end, wait this long for the outbox to be acknowledged [s]",
    )
    p.add_argument(
        "--retransmit-s",
        type=_positive,
        default=5.0,
        help="resend a batch unacknowledged this long [s] (doubling)",
    )
    _log_level(p)
    return p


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
    password = _secret(bundle / "mqtt.password", "--bundle")
    key = _hex_key(bundle / "command.key", "--bundle")
    ca = bundle / "ca.crt"
    if not ca.is_file():
        raise BadInput(f"--bundle: {ca} is missing (the CA certificate that verifies the broker)")
    address = BrokerAddress(args.broker_host, _broker_port(args), robot_id, password, str(ca))
    return mission, robot_id, address, key


def _broker_port(args: argparse.Namespace) -> int:
    """--broker-port, else the port the bundle was made for, else the default."""
    if args.broker_port is not None:
        return int(args.broker_port)
    try:
        port = read_broker_port(args.bundle)
    except ValueError as error:
        raise BadInput(f"--bundle: {error}") from None
    return DEFAULT_BROKER_PORT if port is None else port


def robot_main(argv: Sequence[str]) -> int:
    args = robot_parser().parse_args(argv)
    _logging(args.log_level)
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


def _robot_run(
    args: argparse.Namespace,
    mission: Any,
    robot_id: str,
    address: Any,
    command_key: bytes,
    hardware: Any,
) -> int:
    from linewalk.edge.runtime.loop import RobotRuntime, line_profile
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
    runtime: RobotRuntime | None = None
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()
        if runtime is not None:
            runtime.stop()

    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(signum, on_signal)  # each ends the loop: the outputs go safe on the way out
    log = logging.getLogger("linewalk.edge.runtime")
    log.info(
        "robot %s: boot %s, outbox %s holds %d records",
        robot_id,
        outbox.boot_id,
        args.outbox,
        len(outbox),
    )
    if hardware is None:  # the mission-simulator backend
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
        log.info("robot %s: simulation published, %d records", robot_id, publisher.records)
    else:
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
        if runtime.gate.stopped:
            log.warning(
                "robot %s: an operator stop is in force (kept from before this start): "
                "holding until an authenticated resume",
                robot_id,
            )
        link.on_command = runtime.on_command
        link.start()
        if stop.is_set():
            runtime.stop()
        try:
            reason = runtime.run()
        finally:
            _close(hardware)  # before the flush below, which may take seconds
        log.info(
            "robot %s: runtime ended (%s) after %d steps, %d overruns",
            robot_id,
            reason,
            runtime.stats.steps,
            runtime.stats.overruns,
        )
    # stopped by a signal: a short flush only (what is left is sent by the next start)
    link.stop(
        flush_timeout_s=min(args.flush_timeout_s, SIGNAL_FLUSH_S)
        if stop.is_set()
        else args.flush_timeout_s
    )
    log.info("robot %s: %d records left in the outbox; link %s", robot_id, len(outbox), link.stats)
    outbox.close()
    return EXIT_OK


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
