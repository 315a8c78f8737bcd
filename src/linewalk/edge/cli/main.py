"""Command line: ``linewalk simulate | compare | check | plan | window | derating | heating |
presets | calibrate | robot | ground``, and ``linewalk sweep | sweep-report``
(:mod:`linewalk.edge.cli.sweep`).

Every flag spells its unit (``--ambient-c``, ``--step-s``, ``--current-a``). Invalid input (a
mission or preset that fails validation, a broken tower ledger, a missing file) is reported on
stderr as a message, without a traceback, and the exit code is 2. Run ``linewalk CMD --help``.
"The commands live in :mod:`linewalk.edge.cli.mission` (simulate, check, plan, compare) and
:mod:`linewalk.edge.cli.motor` (derating, heating, presets), what they share in
:mod:`linewalk.edge.cli.common`; every name is importable from here as before.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from linewalk.core.line.ledger import LedgerError
from linewalk.core.mission import ESTIMATORS, STRATEGIES, Mission, load_mission
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError
from linewalk.core.params.records import MotorParams
from linewalk.core.version import VERSION
from linewalk.core.weather.series import (
    MAX_IRRADIANCE_W_PER_M2,
    MAX_WIND_SPEED_M_PER_S,
    WeatherError,
)
from linewalk.edge.cli.calibrate import add_calibrate_parser
from linewalk.edge.cli.common import (
    DERATING_AMBIENT_RANGE_C,
    DERATING_AMBIENT_STEP_K,
    DERATING_MOUNTING_FACTORS,
    EXIT_BAD_INPUT,
    EXIT_OK,
    EXIT_PLAN_INFEASIBLE,
    HEATING_CURRENT_MULTIPLES,
    DefaultsHelpFormatter,
    _at_most,
    _BadInput,
    _finite,
    _motor,
    _non_negative,
    _paper_thresholds,
    _positive,
    _print_summary,
    _progress_wanted,
    _run_outputs,
    os_error_message,
)
from linewalk.edge.cli.mission import (
    _cmd_check,
    _cmd_compare,
    _cmd_plan,
    _cmd_simulate,
    _strategy_list,
    _write_check,
    add_window_parser,
)
from linewalk.edge.cli.motor import _cmd_derating, _cmd_heating, _cmd_presets
from linewalk.edge.cli.sweep import add_sweep_commands
from linewalk.running.sim.result import SimulationResult

# the names this module held before it was split, importable from here as before
__all__ = [
    "DERATING_AMBIENT_RANGE_C",
    "DERATING_AMBIENT_STEP_K",
    "DERATING_MOUNTING_FACTORS",
    "ESTIMATORS",
    "EXIT_BAD_INPUT",
    "EXIT_OK",
    "EXIT_PLAN_INFEASIBLE",
    "HEATING_CURRENT_MULTIPLES",
    "STRATEGIES",
    "DefaultsHelpFormatter",
    "LedgerError",
    "Mission",
    "MotorParams",
    "ParameterError",
    "SimulationResult",
    "_BadInput",
    "_cmd_check",
    "_cmd_compare",
    "_cmd_derating",
    "_cmd_heating",
    "_cmd_plan",
    "_cmd_presets",
    "_cmd_runtime",
    "_cmd_simulate",
    "_finite",
    "_motor",
    "_non_negative",
    "_paper_thresholds",
    "_positive",
    "_print_summary",
    "_progress_wanted",
    "_run_outputs",
    "_strategy_list",
    "_write_check",
    "build_parser",
    "load_mission",
    "main",
    "presets",
]

# ---------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="linewalk",
        formatter_class=DefaultsHelpFormatter,
        description="Digital twin of a power-line inspection robot braking down catenary spans.",
    )
    parser.add_argument("--version", action="version", version=f"linewalk {VERSION}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def mission_flags(p: argparse.ArgumentParser) -> None:
        p.add_argument("mission", metavar="MISSION.toml", help="mission file")
        p.add_argument("--out", required=True, metavar="DIR", help="output directory")
        p.add_argument(
            "--ambient-c",
            type=_finite,
            metavar="X",
            help="ambient temperature [°C] (default: the mission's)",
        )

    def mission_run_flags(p: argparse.ArgumentParser) -> None:
        mission_flags(p)
        p.add_argument(
            "--step-s",
            type=_positive,
            metavar="X",
            help="integration and control step [s] (default: the mission's)",
        )
        p.add_argument(
            "--estimator",
            choices=ESTIMATORS,
            metavar="NAME",
            help="winding-temperature estimator: "
            + ", ".join(ESTIMATORS)
            + " (default: the mission's)",
        )
        p.add_argument("--no-plots", action="store_true", help="write data files only")
        p.add_argument(
            "--no-progress",
            action="store_true",
            help="no progress bar (it is shown only when stderr is a terminal)",
        )

    p = sub.add_parser(
        "simulate",
        help="run one strategy over a mission",
        formatter_class=DefaultsHelpFormatter,
        description="Run one strategy over a mission; write trace.csv, "
        "trace.parquet, summary.json, events.json, audit.json and plots.",
    )
    mission_run_flags(p)
    p.add_argument(
        "--strategy",
        metavar="NAME",
        help=f"one of {', '.join(STRATEGIES)} (default: the mission's)",
    )
    p.set_defaults(handler=_cmd_simulate)

    p = sub.add_parser(
        "compare",
        help="run several strategies over a mission and compare them",
        formatter_class=DefaultsHelpFormatter,
        description="Run every strategy, each into DIR/<strategy>/, and write "
        "DIR/comparison.md, DIR/comparison.json and DIR/compare.png.",
    )
    mission_run_flags(p)
    p.add_argument(
        "--strategies",
        default=",".join(STRATEGIES),
        metavar="A,B,...",
        help="comma-separated strategy names (default: %(default)s)",
    )
    p.set_defaults(handler=_cmd_compare)

    def motor_flags(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--motor",
            required=True,
            metavar="PRESET",
            help="motor preset name (see 'linewalk presets') or a motor TOML file",
        )
        p.add_argument("--out", required=True, metavar="DIR", help="output directory")
        p.add_argument(
            "--motor-speed-rad-per-s",
            type=_non_negative,
            metavar="X",
            help="motor speed for the no-load loss P_0 = k_t·I_0·ω [rad/s] "
            "(default: the datasheet's nominal speed; 0: no P_0)",
        )
        p.add_argument(
            "--wind-m-per-s",
            type=_at_most(MAX_WIND_SPEED_M_PER_S, "m/s", "beyond any line's design wind"),
            default=0.0,
            metavar="X",
            help="wind across the motor axis [m/s] (CIGRE TB 601 on the housing; 0: still air)",
        )
        p.add_argument(
            "--irradiance-w-per-m2",
            type=_at_most(MAX_IRRADIANCE_W_PER_M2, "W/m²", "above the solar constant, 1361 W/m²"),
            default=0.0,
            metavar="X",
            help="sunshine on the housing [W/m²] (TB 601's I_T)",
        )
        p.add_argument(
            "--housing", default="re40", metavar="NAME", help="housing preset (with wind or sun)"
        )
        p.add_argument("--no-plots", action="store_true", help="write the CSV only")

    p = sub.add_parser(
        "derating",
        help="rated current and torque against ambient (paper Fig. 7)",
        formatter_class=DefaultsHelpFormatter,
        description="Write derating.csv and derating.png: I_N, M_N, k_a and k_m "
        "against ambient for each mounting factor, and print the datasheet residual.",
    )
    motor_flags(p)
    p.add_argument(
        "--mounting-factor",
        type=_positive,
        action="extend",
        nargs="+",
        metavar="F",
        help="R_th2,mod = F·R_th2; repeat or list several "
        f"(default: {' '.join(f'{f:g}' for f in DERATING_MOUNTING_FACTORS)})",
    )
    p.set_defaults(handler=_cmd_derating)

    p = sub.add_parser(
        "heating",
        help="winding temperature for constant currents (paper Fig. 5)",
        formatter_class=DefaultsHelpFormatter,
        description="Write heating.csv and heating.png: winding and housing "
        "temperature against time for constant RMS currents.",
    )
    motor_flags(p)
    p.add_argument(
        "--current-a",
        type=_non_negative,
        action="extend",
        nargs="+",
        metavar="I",
        help="constant RMS current(s) [A]; repeat or list several (default: "
        f"{', '.join(f'{m:g}' for m in HEATING_CURRENT_MULTIPLES)} × nominal current)",
    )
    p.add_argument(
        "--ambient-c",
        type=_finite,
        default=25.0,
        metavar="X",
        help="ambient temperature [°C] (default: %(default)s)",
    )
    p.add_argument(
        "--duration-s",
        type=_positive,
        default=7200.0,
        metavar="X",
        help="simulated time [s] (default: %(default)s)",
    )
    p.add_argument(
        "--step-s",
        type=_positive,
        default=2.0,
        metavar="X",
        help="output step [s]; each step is exact (default: %(default)s)",
    )
    p.add_argument(
        "--mounting-factor",
        type=_positive,
        default=1.0,
        metavar="F",
        help="R_th2,mod = F·R_th2 (default: %(default)s)",
    )
    p.set_defaults(handler=_cmd_heating)

    p = sub.add_parser(
        "plan",
        help="offline optimum: the most energy recoverable within every limit",
        formatter_class=DefaultsHelpFormatter,
        description=_cmd_plan.__doc__,
    )
    mission_flags(p)
    p.add_argument(
        "--bound-k",
        type=_positive,
        metavar="X",
        help="front-rear winding temperature bound [K] (default: the mission's [optimal])",
    )
    p.add_argument(
        "--grid-m",
        type=_positive,
        default=10.0,
        metavar="X",
        help="position grid of the optimisation [m]",
    )
    p.set_defaults(handler=_cmd_plan)

    p = sub.add_parser(
        "check",
        help="before departure: what the mission needs beyond unpowered "
        "braking, and what it cannot do (exit 0 feasible, 3 only with powered "
        "braking or thermal stops, 4 not feasible)",
        formatter_class=DefaultsHelpFormatter,
        description=_cmd_check.__doc__,
    )
    p.add_argument("mission", metavar="MISSION.toml", help="mission file")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="write check.json and check.png here (default: print only)",
    )
    p.add_argument("--no-plots", action="store_true", help="write check.json only")
    p.add_argument(
        "--ambient-c",
        type=_finite,
        metavar="X",
        help="ambient temperature [°C] (default: the mission's)",
    )
    p.add_argument(
        "--strategy",
        metavar="NAME",
        choices=STRATEGIES,
        help=f"strategy of the twin run, one of {', '.join(STRATEGIES)} (default: the mission's)",
    )
    p.add_argument(
        "--late-s",
        type=_non_negative,
        metavar="X",
        default=None,
        help="with a [weather] forecast: how late the robot may be against the twin run [s]; "
        "the twin runs in the forecast's worst over that time (default: the expected "
        "time's allowance for stops; 0: the forecast as it is)",
    )
    p.set_defaults(handler=_cmd_check)

    add_window_parser(sub)

    p = sub.add_parser(
        "presets", help="list the bundled presets", formatter_class=DefaultsHelpFormatter
    )
    p.set_defaults(handler=_cmd_presets)
    add_calibrate_parser(sub)

    # the robot runtime and the ground station have their own parsers (linewalk.edge.cli.runtime)
    for name, text in (
        ("robot", "run the robot runtime (linewalk robot --help)"),
        (
            "ground",
            ("the ground station: init, serve, user, command, backup (linewalk ground --help)"),
        ),
    ):
        p = sub.add_parser(name, help=text, add_help=False, formatter_class=DefaultsHelpFormatter)
        p.add_argument("arguments", nargs=argparse.REMAINDER, help=f"arguments of {name}")
        p.set_defaults(handler=_cmd_runtime)
    add_sweep_commands(sub)
    return parser


def _cmd_runtime(args: argparse.Namespace) -> int:
    from linewalk.edge.cli.runtime import main as runtime_main

    return runtime_main([args.command, *args.arguments])


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (0 ok, 2 bad input)."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    if arguments and arguments[0] in ("robot", "ground"):
        # the robot runtime and the ground station (issue 3) have their own parser
        from linewalk.edge.cli.runtime import main as runtime_main

        return runtime_main(arguments)
    parser = build_parser()
    try:
        args = parser.parse_args(arguments)
    except SystemExit as stop:  # argparse: --help (0) or a usage error (2)
        return stop.code if isinstance(stop.code, int) else EXIT_BAD_INPUT
    try:
        code: int = args.handler(args)
        return code
    except (ParameterError, LedgerError, _BadInput, WeatherError) as error:
        print(f"linewalk {args.command}: error: {error}", file=sys.stderr)
    except OSError as error:
        print(f"linewalk {args.command}: error: {os_error_message(error, args)}", file=sys.stderr)
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
