"""The mission commands: simulate, compare, plan, check and window (their parsers and what they
do), and a run's outputs and printed summary."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from linewalk.core.mission import Mission, load_mission
from linewalk.core.params.mission import ESTIMATORS, STRATEGIES, run_ambient_c
from linewalk.edge.cli.common import (
    EXIT_OK,
    BadInput,
    DefaultsHelpFormatter,
    ambient_flag,
    mission_flags,
    non_negative,
    positive,
)
from linewalk.edge.cli.planning import add_plan_parser, add_window_parser
from linewalk.running.sim.result import SimulationResult

# ---------------------------------------------------------------- commands


def _load(args: argparse.Namespace) -> Mission:
    """The mission file, with ``--plant-robot`` as its plant's robot if given (a path relative
    to the working directory, or a preset name; the controller keeps the mission's robot)."""
    mission = load_mission(args.mission)
    if getattr(args, "plant_robot", None) is None:
        return mission
    return mission.with_plant_robot(args.plant_robot, base_dir=Path.cwd())


def _plant_robot_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--plant-robot",
        metavar="FILE",
        default=None,
        help="the robot the twin's plant is (a robot TOML or preset), apart from the robot "
        "the controller believes (the mission's); overrides the mission's [plant] robot",
    )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from linewalk.running.sim.simulator import simulate

    mission = _load(args)
    result = simulate(
        mission,
        args.strategy,
        ambient_c=args.ambient_c,
        step_s=args.step_s,
        estimator=args.estimator,
        progress=_progress_wanted(args),
    )
    out = Path(args.out)
    _run_outputs(result, mission, out, plots=not args.no_plots)
    _print_summary(result, out)
    from linewalk.running.planning.check import check_mission

    check = check_mission(
        mission, ambient_c=args.ambient_c, strategy=result.metadata["strategy"], run=result
    )
    _write_check(check, out)
    if not args.no_plots:
        from linewalk.edge.io.plots import plot_envelope
        from linewalk.edge.io.plots.setting import RunSetting

        plot_envelope(result, check, out / "check.png", RunSetting.of(mission), mission.line)
    for line in check.lines():
        print(f"  check: {line}")
    return EXIT_OK


def _write_check(check: Any, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "check.json"
    path.write_text(
        json.dumps(check.to_dict(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )
    return path


def _cmd_check(args: argparse.Namespace) -> int:
    """The check before departure: stretches needing powered braking or thermal stops, and
    what cannot be done; exit 0 feasible, 3 only with powered braking or stops, 4 not."""
    from linewalk.running.planning.check import check_mission

    mission = _load(args)
    check = check_mission(
        mission, ambient_c=args.ambient_c, strategy=args.strategy, late_s=args.late_s
    )
    p = check.prediction
    print(f"{check.mission}: strategy '{check.strategy}', ambient {check.ambient_c:g} °C")
    if "forecast_lateness_s" in p:
        print(
            f"  forecast: the twin runs in the worst of the weather up to "
            f"{p['forecast_lateness_s']:.0f} s later (--late-s)"
        )
    if p:
        print(
            f"  twin run: {p['end']} at {p['ended_at_m']:.0f} m after {p['mission_time_s']:.0f} s; "
            f"peak winding {max(p['peak_winding_temperature_front_c'], p['peak_winding_temperature_rear_c']):.1f} °C, "
            f"peak housing {max(p['peak_housing_temperature_front_c'], p['peak_housing_temperature_rear_c']):.1f} °C; "
            f"battery {p['battery_energy_needed_wh']:.1f} Wh needed of {p['battery_energy_usable_wh']:.1f} Wh usable; "
            f"{p['energy_to_battery_wh']:.3f} Wh recovered"
        )
    for line in check.lines():
        print(f"  {line}")
    if args.out is not None:
        out = Path(args.out)
        print(f"  written to {_write_check(check, out)}")
        if check.run is not None and not args.no_plots:
            from linewalk.edge.io.plots import plot_envelope
            from linewalk.edge.io.plots.setting import RunSetting

            setting = RunSetting.of(mission)
            path = plot_envelope(check.run, check, out / "check.png", setting, mission.line)
            print(f"  written to {path}")
    return check.exit_code


def _strategy_list(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",")]
    if not names or any(not n for n in names):
        raise BadInput(
            f"--strategies {text!r}: expected a comma-separated list such as {','.join(STRATEGIES)}"
        )
    if len(set(names)) != len(names):
        raise BadInput(f"--strategies {text!r}: a strategy is named twice")
    return names


def _cmd_compare(args: argparse.Namespace) -> int:
    from linewalk.edge.io.report import (
        format_comparison_table,
        format_offline_certification,
        write_compare_report,
    )
    from linewalk.running.sim.compare import strategy_names
    from linewalk.running.sim.simulator import simulate

    names = _strategy_list(args.strategies)
    mission = _load(args)
    ambient = run_ambient_c(mission.config, args.ambient_c, "--ambient-c")
    # fail on a misspelt name, or a strategy whose library is not installed (the demo's), before
    # spending time on the others
    strategy_names(names)
    out = Path(args.out)
    results: dict[str, SimulationResult] = {}
    for name in names:
        result = simulate(
            mission,
            name,
            ambient_c=args.ambient_c,
            step_s=args.step_s,
            estimator=args.estimator,
            progress=_progress_wanted(args),
        )
        _run_outputs(result, mission, out / name, plots=not args.no_plots)
        results[name] = result
    write_compare_report(results, out)
    if not args.no_plots:
        from linewalk.edge.io.plots import plot_compare
        from linewalk.edge.io.plots.setting import RunSetting

        limit_k = _paper_thresholds(mission)[0]
        plot_compare(results, out / "compare.png", RunSetting.of(mission), limit_k)
    print(f"{mission.config.name}: ambient {ambient:g} °C")
    print(format_comparison_table(results))
    for line in format_offline_certification(results):
        print(line)
    print(f"written to {out}")
    return EXIT_OK


# ---------------------------------------------------------------- a run's outputs


def _progress_wanted(args: argparse.Namespace) -> bool:
    return not args.no_progress and sys.stderr.isatty()


def _paper_thresholds(mission: Mission) -> tuple[float, float]:
    paper = mission.config.paper
    return paper.temperature_difference_limit_k, paper.temperature_difference_release_k


def _run_outputs(
    result: SimulationResult, mission: Mission, out_dir: Path, plots: bool
) -> dict[str, Path]:
    """write_run plus, if asked, temperatures.png and controls.png."""
    from linewalk.edge.io.export import write_run

    written = write_run(result, out_dir)
    if plots:
        from linewalk.edge.io.plots import plot_controls, plot_temperatures
        from linewalk.edge.io.plots.setting import RunSetting

        setting = RunSetting.of(mission)
        limit, release = _paper_thresholds(mission)
        written["temperatures.png"] = plot_temperatures(
            result, out_dir / "temperatures.png", setting, limit, release
        )
        written["controls.png"] = plot_controls(result, out_dir / "controls.png", setting)
    return written


def _print_summary(result: SimulationResult, out_dir: Path) -> None:
    s = result.summary()
    events = ", ".join(f"{k} ×{n}" for k, n in s["event_counts"].items()) or "none"
    print(
        f"{s['mission']}: strategy '{s['strategy']}', ambient {s['ambient_temperature_c']:g} °C, "
        f"step {s['step_s']:g} s — {'completed' if s['completed'] else 'NOT completed'} "
        f"in {s['mission_time_s']:.0f} s"
    )
    print(
        f"  peak winding temperature  front {s['peak_winding_temperature_front_c']:.1f} °C, "
        f"rear {s['peak_winding_temperature_rear_c']:.1f} °C"
    )
    print(
        f"  |ΔT| front − rear         max {s['max_abs_winding_temperature_difference_k']:.2f} K, "
        f"final {s['final_abs_winding_temperature_difference_k']:.2f} K"
    )
    print(
        f"  energy                    to battery {s['energy_to_battery_wh']:.3f} Wh, "
        f"brake resistor {s['energy_dissipated_brake_resistor_wh']:.3f} Wh, "
        f"final SOC {s['final_state_of_charge']:.3f}"
    )
    print(
        f"  thermal stops             {s['thermal_stop_count']} ({s['thermal_stop_time_s']:.0f} s)"
    )
    print(f"  energy audit residual     {s['energy_audit_residual_percent']:.3f} %")
    print(f"  events                    {events}")
    print(f"  written to                {out_dir}")


# ---------------------------------------------------------------- parsers


def add_mission_parsers(sub: Any) -> None:
    """The mission commands' parsers (on the command line's subparsers): simulate, compare,
    plan, check, window."""
    _add_simulate_parser(sub)
    _add_compare_parser(sub)
    add_plan_parser(sub)
    _add_check_parser(sub)
    add_window_parser(sub)


def _mission_run_flags(p: argparse.ArgumentParser) -> None:
    mission_flags(p)
    p.add_argument(
        "--step-s",
        type=positive,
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
    _plant_robot_flag(p)
    p.add_argument("--no-plots", action="store_true", help="write data files only")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (it is shown only when stderr is a terminal)",
    )


def _add_simulate_parser(sub: Any) -> None:
    p = sub.add_parser(
        "simulate",
        help="run one strategy over a mission",
        formatter_class=DefaultsHelpFormatter,
        description="Run one strategy over a mission; write trace.csv, "
        "trace.parquet, summary.json, events.json, audit.json and plots.",
    )
    _mission_run_flags(p)
    p.add_argument(
        "--strategy",
        metavar="NAME",
        help=f"one of {', '.join(STRATEGIES)} (default: the mission's)",
    )
    p.set_defaults(handler=_cmd_simulate)


def _add_compare_parser(sub: Any) -> None:
    p = sub.add_parser(
        "compare",
        help="run several strategies over a mission and compare them",
        formatter_class=DefaultsHelpFormatter,
        description="Run every strategy, each into DIR/<strategy>/, and write "
        "DIR/comparison.md, DIR/comparison.json and DIR/compare.png.",
    )
    _mission_run_flags(p)
    p.add_argument(
        "--strategies",
        default=",".join(STRATEGIES),
        metavar="A,B,...",
        help="comma-separated strategy names (default: %(default)s)",
    )
    p.set_defaults(handler=_cmd_compare)


def _add_check_parser(sub: Any) -> None:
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
    _plant_robot_flag(p)
    ambient_flag(p)
    p.add_argument(
        "--strategy",
        metavar="NAME",
        choices=STRATEGIES,
        help=f"strategy of the twin run, one of {', '.join(STRATEGIES)} (default: the mission's)",
    )
    p.add_argument(
        "--late-s",
        type=non_negative,
        metavar="X",
        default=None,
        help="with a [weather] forecast: how late the robot may be against the twin run [s]; "
        "the twin runs in the forecast's worst over that time (default: the expected "
        "time's allowance for stops; 0: the forecast as it is)",
    )
    p.set_defaults(handler=_cmd_check)
