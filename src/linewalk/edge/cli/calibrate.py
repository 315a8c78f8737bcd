"""``linewalk calibrate LOG... --robot ROBOT.toml --out FITTED.toml``: fit the motors' thermal
parameters to logs (:mod:`linewalk.running.calibrate`) and write a robot file the simulator loads."""

from __future__ import annotations

import argparse
from typing import Any

from linewalk.edge.cli.common import EXIT_OK, BadInput, DefaultsHelpFormatter, finite, positive


def add_calibrate_parser(sub: Any) -> None:
    """Register the ``calibrate`` command on the top-level subparsers."""
    p = sub.add_parser(
        "calibrate",
        help="fit the motors' thermal parameters to logs; write a calibrated robot file",
        formatter_class=DefaultsHelpFormatter,
    )
    p.add_argument(
        "logs",
        nargs="+",
        metavar="LOG",
        help="simulator traces (trace.parquet, trace.csv), the ground station's telemetry CSV "
        "export or its SQLite store",
    )
    p.add_argument(
        "--robot", required=True, metavar="ROBOT", help="the robot as logged: file or preset name"
    )
    p.add_argument("--out", required=True, metavar="FITTED.toml", help="fitted robot file")
    p.add_argument(
        "--ambient-c",
        type=finite,
        metavar="X",
        help="ambient temperature [°C] (default: the log's column or its run's summary)",
    )
    p.add_argument("--robot-id", metavar="ID", help="robot in a ground-station history")
    p.add_argument(
        "--thermometer-std-k",
        type=positive,
        metavar="X",
        help="standard deviation of the winding thermometer's readings [K] (default: from the "
        "robot's [winding_thermometer], else 0.5 K)",
    )
    p.set_defaults(handler=_cmd_calibrate)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from linewalk.edge.io.calibration_log import read_log
    from linewalk.running.calibrate import LogError, calibrate, write_calibration
    from linewalk.running.calibrate.output import load_robot

    if not str(args.out).endswith(".toml"):
        raise BadInput(f"--out {args.out}: expected a file name ending in .toml")
    try:
        tables = [table for path in args.logs for table in read_log(path, args.robot_id)]
        cal = calibrate(tables, args.robot, args.ambient_c, args.thermometer_std_k)
    except LogError as error:
        raise BadInput(str(error)) from None
    folder = load_robot(args.robot)[3]
    written = write_calibration(cal, args.out, folder)
    print(cal.text())
    for label, path in written.items():
        print(f"  {label:<12} {path}")
    return EXIT_OK
