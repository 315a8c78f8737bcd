"""The planning commands: ``plan`` (the offline optimum on a mission's line) and ``window``
(when to start over a forecast day), their parsers and what they do."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from linewalk.core.mission import load_mission
from linewalk.core.params.mission import STRATEGIES
from linewalk.edge.cli.common import (
    EXIT_OK,
    BadInput,
    DefaultsHelpFormatter,
    mission_flags,
    positive,
)

#: `linewalk plan`: the optimum holds only by a slack on a hard limit (the check's "not feasible");
#: `linewalk window`: no start is clear
EXIT_PLAN_INFEASIBLE = 4


def _cmd_plan(args: argparse.Namespace) -> int:
    """The offline optimum: the most energy this robot can recover on this section with every
    limit and the ΔT bound held (perfect knowledge, a CasADi/IPOPT trajectory optimisation)."""
    import csv

    from linewalk.running.planning.plan import plan_mission

    mission = load_mission(args.mission)
    # what the supervisor will do on this line (the same check as `linewalk check`), then the
    # optimum (linewalk.plan)
    plan = plan_mission(mission, ambient_c=args.ambient_c, bound_k=args.bound_k, grid_m=args.grid_m)
    result = plan.optimum
    if result is None:
        for line in plan.check.lines():
            print(f"  check: {line}")
        print(f"linewalk plan: {plan.status}", file=sys.stderr)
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
    columns = result.to_columns()
    length = max(len(v) for v in columns.values())
    with open(out / "plan.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(columns))
        for i in range(length):
            writer.writerow([f"{v[i]:.6g}" if i < len(v) else "" for v in columns.values()])
    (out / "plan.json").write_text(
        json.dumps(plan.to_dict(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )
    if not args.no_plots:
        from linewalk.edge.io.plots.plan import plot_plan
        from linewalk.edge.io.plots.setting import RunSetting

        setting = RunSetting.of(mission)
        plot_plan(result, mission.line, out / "plan.png", setting, mission.config.name)
    print(f"written to {out}")
    if not plan.feasible:
        print(f"linewalk plan: the plan is not feasible: {plan.status}", file=sys.stderr)
        return EXIT_PLAN_INFEASIBLE
    return EXIT_OK


def add_plan_parser(sub: Any) -> None:
    """The ``plan`` command's parser (on the command line's subparsers)."""
    p = sub.add_parser(
        "plan",
        help="offline optimum: the most energy recoverable within every limit",
        formatter_class=DefaultsHelpFormatter,
        description=_cmd_plan.__doc__,
    )
    mission_flags(p)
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
    p.add_argument("--no-plots", action="store_true", help="write plan.csv and plan.json only")
    p.set_defaults(handler=_cmd_plan)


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
            from linewalk.edge.io.plots.setting import RunSetting, TemperatureLimits, wire_text
            from linewalk.edge.io.plots.window import plot_start_window

            forecast = f"forecast {Path(args.weather).name}"
            setting = RunSetting(forecast, wire_text(mission), TemperatureLimits.of(mission))
            plot_start_window(window, out / "window.png", setting)
    return EXIT_OK if window.clear else EXIT_PLAN_INFEASIBLE


def add_window_parser(sub: Any) -> None:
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
