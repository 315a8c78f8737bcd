"""The mission commands: simulate, check, plan and compare. Split out of :mod:`linewalk.edge.cli.main`."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from linewalk.core.mission import STRATEGIES, load_mission, run_ambient_c
from linewalk.edge.cli.common import (
    EXIT_OK,
    EXIT_PLAN_INFEASIBLE,
    _BadInput,
    _paper_thresholds,
    _print_summary,
    _progress_wanted,
    _run_outputs,
)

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

    from linewalk.running.planning.plan import NOTHING_TO_PLAN, plan_mission

    mission = load_mission(args.mission)
    # what the supervisor will do on this line, from the same check as `linewalk check`
    plan = plan_mission(mission, ambient_c=args.ambient_c, bound_k=args.bound_k, grid_m=args.grid_m)
    if plan.optimum is None:
        for line in plan.check.lines():
            print(f"  check: {line}")
        print(f"linewalk plan: {NOTHING_TO_PLAN}", file=sys.stderr)
        return EXIT_PLAN_INFEASIBLE
    summary = plan.summary()
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {shown}")
    for line in plan.check.lines():
        print(f"  check: {line}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    columns = plan.optimum.to_columns()
    length = max(len(v) for v in columns.values())
    with open(out / "plan.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(columns))
        for i in range(length):
            writer.writerow([f"{v[i]:.6g}" if i < len(v) else "" for v in columns.values()])
    (out / "plan.json").write_text(
        json.dumps(plan.to_dict(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )
    print(f"written to {out}")
    if not plan.feasible:
        print(f"linewalk plan: the plan is not feasible: {plan.status}", file=sys.stderr)
        return EXIT_PLAN_INFEASIBLE
    return EXIT_OK


def _strategy_list(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",")]
    if not names or any(not n for n in names):
        raise _BadInput(
            f"--strategies {text!r}: expected a comma-separated list such as {','.join(STRATEGIES)}"
        )
    if len(set(names)) != len(names):
        raise _BadInput(f"--strategies {text!r}: a strategy is named twice")
    return names


def _cmd_compare(args: argparse.Namespace) -> int:
    from linewalk.edge.io.report import format_comparison_table, write_compare_report
    from linewalk.running.sim.compare import compare

    names = _strategy_list(args.strategies)
    mission = load_mission(args.mission)
    run_ambient_c(mission.config, args.ambient_c, "--ambient-c")  # named as given
    results = compare(
        mission,
        names,
        ambient_c=args.ambient_c,
        step_s=args.step_s,
        estimator=args.estimator,
        progress=_progress_wanted(args),
    )
    out = Path(args.out)
    for name, result in results.items():
        _run_outputs(result, mission, out / name, plots=not args.no_plots)
    write_compare_report(results, out)
    if not args.no_plots:
        from linewalk.edge.io.plots import plot_compare

        plot_compare(results, out / "compare.png", _paper_thresholds(mission)[0])
    print(f"{mission.config.name}: ambient {results.ambient_c:g} °C")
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
        raise _BadInput(f"--jobs {args.jobs}: expected at least 1 process")
    from linewalk.running.planning.start_window import MIN_START_EVERY_S

    if args.every_min * 60.0 < MIN_START_EVERY_S:
        raise _BadInput(
            f"--every-min {args.every_min:g}: expected at least {MIN_START_EVERY_S / 60.0:g} "
            "minute(s) between starts (each start is a whole mission run)"
        )
    mission = load_mission(args.mission)
    day = None
    if args.date is not None:
        try:
            day = date.fromisoformat(args.date)
        except ValueError:
            raise _BadInput(f"--date {args.date!r}: expected a date YYYY-MM-DD") from None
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


def add_window_parser(sub: Any) -> None:
    """The ``window`` command's parser (on the command line's subparsers)."""
    from linewalk.edge.cli.common import DefaultsHelpFormatter, _positive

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
        "--every-min", type=_positive, default=60.0, metavar="X", help="start every X minutes"
    )
    p.add_argument(
        "--strategy", metavar="NAME", choices=STRATEGIES, help="(default: the mission's)"
    )
    p.add_argument("--step-s", type=_positive, metavar="X", help="(default: the mission's)")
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
