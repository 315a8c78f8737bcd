"""A planner's first session with the Python API, cell by cell (``# %%`` cells run one at a
time in Jupyter, VS Code or Spyder; the file also runs whole):

    python examples/api_tour.py [--ambient-c 38] [--mission examples/reference-114-119.toml]

It checks the section before departure, runs the twin with the paper's strategy and reads its
trace as a DataFrame (units in the column names, the codes by name), compares two strategies
in one table, and, with the ``planning`` extra, asks how much energy the best possible plan
would recover. Pandas comes with the ``report`` extra (``make demo`` installs it).
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pandas as pd

import linewalk as lw

HERE = Path(__file__).resolve().parent


def tour(mission_path: str, ambient_c: float) -> None:
    # %% The mission: towers, robot, ambient, strategy and limits, checked on load
    mission = lw.load_mission(mission_path)
    print(f"linewalk {lw.__version__}: {mission.config.name}, {len(mission.line.spans)} spans")

    # %% Before departure: what will the supervisor do on this line at this ambient?
    check = lw.check(mission, ambient_c=ambient_c)
    for line in check.lines():
        print(f"  check: {line}")
    stretches = check.to_dataframe()
    reached = stretches[stretches["reached"]]
    print(
        f"  {len(reached)} of {len(stretches)} stretches reached; kinds: {sorted(set(reached['kind'].astype(str)))}"
    )

    # %% One run of the twin; its trace as a DataFrame, one row per step
    run = lw.simulate(mission, strategy="paper", ambient_c=ambient_c)
    trace = run.to_dataframe()
    hottest = trace[["winding_temperature_front_c", "winding_temperature_rear_c"]].max().max()
    print(f"paper: hottest winding {hottest:.1f} °C, {len(trace)} steps")
    # the codes are categoricals of their names (docs/api/trace.md)
    step_s = trace["time_s"].diff().median()
    for mode, count in trace["mode_code"].value_counts().items():
        print(f"  {mode:<6} {count * step_s / 60:6.1f} min")
    # minutes in each drive mode, span by span (servo: the climbs, and powered braking)
    minutes = pd.crosstab(trace["span_index"], trace["mode_code"]) * step_s / 60
    print(minutes.round(1).to_string())
    escalated = trace[trace["escalation_code"] >= "powered_braking"]  # ordered mildest first
    print(f"  {len(escalated)} steps with powered braking or worse")

    # %% Two strategies side by side: one row each, each column spelling its unit
    table = lw.compare(mission, ["baseline", "paper"], ambient_c=ambient_c).to_dataframe()
    columns = [
        "peak_winding_temperature_front_c",
        "peak_winding_temperature_rear_c",
        "max_abs_winding_temperature_difference_k",
        "energy_to_battery_wh",
        "mission_time_s",
    ]
    print(table[columns].round(2).to_string())

    # %% The most energy a plan could recover with every limit and the ΔT bound held
    # (a trajectory optimisation with perfect knowledge, CasADi/IPOPT)
    if importlib.util.find_spec("casadi") is None:
        print("plan: needs the planning extra (pip install -e '.[planning]')")
        return
    plan = lw.plan(mission, ambient_c=ambient_c, grid_m=25.0)
    print(f"plan: {plan.status}")
    if plan.optimum is not None:
        best = plan.summary()["energy_to_battery_wh"]
        paper = table.loc["paper"]
        print(
            f"  offline optimum {best:.2f} Wh with |ΔT| ≤ {plan.bound_k:g} K; the paper's "
            f"strategy {paper['energy_to_battery_wh']:.2f} Wh with |ΔT| up to "
            f"{paper['max_abs_winding_temperature_difference_k']:.2f} K"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ambient-c", type=float, default=38.0)
    parser.add_argument("--mission", default=str(HERE / "reference-114-119.toml"))
    args = parser.parse_args(argv)
    tour(args.mission, args.ambient_c)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
