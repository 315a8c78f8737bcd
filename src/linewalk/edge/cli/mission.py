"""The mission commands: simulate, compare, plan, check and window (their parsers and what they
do), and a run's outputs and printed summary."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from linewalk.core.mission import ESTIMATORS, STRATEGIES, Mission, load_mission, run_ambient_c
from linewalk.edge.cli.common import (
    EXIT_OK,
    BadInput,
    DefaultsHelpFormatter,
    finite,
    non_negative,
    positive,
)
from linewalk.running.sim.result import SimulationResult

#: `linewalk plan`: the optimum holds only by a slack on a hard limit (the check's "not feasible")
EXIT_PLAN_INFEASIBLE = 4

# ---------------------------------------------------------------- commands


def _cmd_simulate(args: argparse.Namespace) -> int:
    from linewalk.running.sim.simulator import simulate

    mission = load_mission(args.mission)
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

        plot_envelope(result, check, out / "check.png", mission.line)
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

    mission = load_mission(args.mission)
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

            print(
                f"  written to {plot_envelope(check.run, check, out / 'check.png', mission.line)}"
            )
    return check.exit_code


def _cmd_plan(args: argparse.Namespace) -> int:
    """The offline optimum: the most energy this robot can recover on this section with every
    limit and the ΔT bound held (perfect knowledge, a CasADi/IPOPT trajectory optimisation)."""
    import csv

    from linewalk.running.planning.offline import offline_optimum

    mission = load_mission(args.mission)
    bound = (
        mission.config.optimal.temperature_difference_bound_k
        if args.bound_k is None
        else args.bound_k
    )
    from linewalk.running.planning.check import check_mission

    # what the supervisor will do on this line, from the same check as `linewalk check`
    check = check_mission(
        mission, ambient_c=args.ambient_c, strategy="offline-optimum", simulate_run=False
    )
    halts = [st for st in check.of_kind("cannot_proceed") if st.reached]
    if halts and halts[0].data.get("halt_m", 0.0) <= 0.0:
        for line in check.lines():
            print(f"  check: {line}")
        print(
            "linewalk plan: nothing to plan: the robot cannot leave the first tower",
            file=sys.stderr,
        )
        return EXIT_PLAN_INFEASIBLE
    result = offline_optimum(mission, args.ambient_c, bound, args.grid_m)
    summary = result.summary()
    status = result.status(mission.line)
    summary["status"] = status
    summary["feasible"] = not result.infeasibilities(mission.line)
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {shown}")
    for line in check.lines():
        print(f"  check: {line}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    columns = result.to_columns()
    length = max(len(v) for v in columns.values())
    with open(out / "plan.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(columns))
        for i in range(length):
            writer.writerow([f"{v[i]:.6g}" if i < len(v) else "" for v in columns.values()])
    (out / "plan.json").write_text(
        json.dumps(
            {
                **summary,
                "infeasible": result.infeasibilities(mission.line),
                "bound_not_held": result.bound_exceptions(mission.line),
                "check": check.to_dict(),
            },
            indent=2,
            ensure_ascii=False,
        )
        + "\n",
        encoding="utf-8",
    )
    print(f"written to {out}")
    if not summary["feasible"]:
        print(f"linewalk plan: the plan is not feasible: {status}", file=sys.stderr)
        return EXIT_PLAN_INFEASIBLE
    return EXIT_OK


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
    from linewalk.edge.io.report import format_comparison_table, write_compare_report
    from linewalk.running.sim.simulator import build_controller, simulate

    names = _strategy_list(args.strategies)
    mission = load_mission(args.mission)
    ambient = run_ambient_c(mission.config, args.ambient_c, "--ambient-c")
    drivetrain = mission.drivetrain()
    for name in names:  # fail on a misspelt name before spending time on the others
        build_controller(name, mission, drivetrain, ambient)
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

        plot_compare(results, out / "compare.png", _paper_thresholds(mission)[0])
    print(f"{mission.config.name}: ambient {ambient:g} °C")
    print(format_comparison_table(results))
    print(f"written to {out}")
    return EXIT_OK


def _cmd_window(args: argparse.Namespace) -> int:
    """When to start: the mission run from every start time over the forecast's day, reference
    simulator with the mission's strategy (or --strategy); a start is clear when the run needs
    no thermal stop. Writes window.json and window.png; exit 0 if some start is clear, 3 if
    none is."""
    from datetime import date

    from linewalk.running.planning.start_window import start_window

    if args.jobs < 1:
        raise BadInput(f"--jobs {args.jobs}: expected at least 1 process")
    from linewalk.running.planning.start_window import MIN_START_EVERY_S

    if args.every_min * 60.0 < MIN_START_EVERY_S:
        raise BadInput(
            f"--every-min {args.every_min:g}: expected at least {MIN_START_EVERY_S / 60.0:g} "
            "minute(s) between starts (each start is a whole mission run)"
        )
    mission = load_mission(args.mission)
    day = None
    if args.date is not None:
        try:
            day = date.fromisoformat(args.date)
        except ValueError:
            raise BadInput(f"--date {args.date!r}: expected a date YYYY-MM-DD") from None
    window = start_window(
        mission, args.weather, day, args.every_min * 60.0, args.strategy, args.step_s, args.jobs
    )
    for line in window.lines():
        print(line)
    if args.out is not None:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "window.json").write_text(
            json.dumps(window.to_dict(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
        )
        if not args.no_plots:
            from linewalk.edge.io.plots_window import plot_start_window

            plot_start_window(window, out / "window.png")
    return EXIT_OK if window.clear else EXIT_PLAN_INFEASIBLE


def _add_window_parser(sub: Any) -> None:
    """The ``window`` command's parser (on the command line's subparsers)."""
    p = sub.add_parser(
        "window",
        help="when to start: the start times over a forecast day that need no thermal stop",
        formatter_class=DefaultsHelpFormatter,
        description=_cmd_window.__doc__,
    )
    p.add_argument("mission", metavar="MISSION.toml", help="mission file (with a [weather] table)")
    p.add_argument("--weather", required=True, metavar="FORECAST.csv", help="weather forecast CSV")
    p.add_argument("--date", metavar="D", help="the day to start on, YYYY-MM-DD (ISO forecasts)")
    p.add_argument(
        "--every-min", type=positive, default=60.0, metavar="X", help="start every X minutes"
    )
    p.add_argument(
        "--strategy", metavar="NAME", choices=STRATEGIES, help="(default: the mission's)"
    )
    p.add_argument("--step-s", type=positive, metavar="X", help="(default: the mission's)")
    p.add_argument(
        "--jobs",
        type=int,
        default=min(2, os.cpu_count() or 1),
        metavar="N",
        help="runs at a time (processes)",
    )
    p.add_argument("--out", metavar="DIR", help="write window.json and window.png here")
    p.add_argument("--no-plots", action="store_true", help="write window.json only")
    p.set_defaults(handler=_cmd_window)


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

        limit, release = _paper_thresholds(mission)
        written["temperatures.png"] = plot_temperatures(
            result, out_dir / "temperatures.png", limit, release
        )
        written["controls.png"] = plot_controls(result, out_dir / "controls.png")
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
    _add_plan_parser(sub)
    _add_check_parser(sub)
    _add_window_parser(sub)


def _ambient_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ambient-c",
        type=finite,
        metavar="X",
        help="ambient temperature [°C] (default: the mission's)",
    )


def _mission_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("mission", metavar="MISSION.toml", help="mission file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    _ambient_flag(p)


def _mission_run_flags(p: argparse.ArgumentParser) -> None:
    _mission_flags(p)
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


def _add_plan_parser(sub: Any) -> None:
    p = sub.add_parser(
        "plan",
        help="offline optimum: the most energy recoverable within every limit",
        formatter_class=DefaultsHelpFormatter,
        description=_cmd_plan.__doc__,
    )
    _mission_flags(p)
    p.add_argument(
        "--bound-k",
        type=positive,
        metavar="X",
        help="front-rear winding temperature bound [K] (default: the mission's [optimal])",
    )
    p.add_argument(
        "--grid-m",
        type=positive,
        default=10.0,
        metavar="X",
        help="position grid of the optimisation [m]",
    )
    p.set_defaults(handler=_cmd_plan)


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
    _ambient_flag(p)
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
