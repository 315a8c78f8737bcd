"""Wind and sun on the motors (issue 14): the reference mission in weather, and `linewalk window`.

    PYTHONPATH=src python benchmarks/weather.py [--strategy paper] [--no-window]

Printed:

- the reference mission (examples/reference-114-119.toml) at 38 °C, today's model (one constant
  ambient, still air, the datasheet's R_th2: no ``[weather]``) and with a constant ``[weather]``
  of 0, 2 and 5 m/s of wind across the motor axis (a head wind along the line) × 0 and
  1,000 W/m² of sun on the housings, the robot's own speed cooling them: peak winding and
  flange (housing) temperatures, thermal stops and the time held in them, energy recovered, and
  the wall time of each run;
- `linewalk window` over the clear July day of examples/seville-july-forecast.csv with the
  hot-day example mission (a start every hour, the reference simulator with the mission's
  strategy, one run per start) and how long it took in one and in two processes (wall and CPU
  time: on a shared machine the CPU time is the figure to compare).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from datetime import date
from pathlib import Path
from typing import Any

from linewalk.mission import load_mission, mission_from_dict
from linewalk.params import presets
from linewalk.planning.start_window import start_window
from linewalk.sim.result import SimulationResult
from linewalk.sim.simulator import simulate
from linewalk.units import joules_to_wh

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
AMBIENT_C = 38.0
WINDS_M_PER_S = (0.0, 2.0, 5.0)
SUNS_W_PER_M2 = (0.0, 1000.0)


def row(result: SimulationResult) -> dict[str, Any]:
    s = result.signals
    return {
        "winding": max(
            s["winding_temperature_front_c"].max(), s["winding_temperature_rear_c"].max()
        ),
        "flange": max(
            s["housing_temperature_front_c"].max(), s["housing_temperature_rear_c"].max()
        ),
        "stops": len(result.events_of("thermal_stop")),
        "held": result.thermal_stop_time_s(),
        "recovered": joules_to_wh(result.audit.recovered_j),
        "end": result.events[-1].kind.value if result.events else "-",
    }


def _cpu_s() -> float:
    """CPU time of this process and its finished children [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategy", default="paper")
    parser.add_argument("--no-window", action="store_true")
    args = parser.parse_args()
    data = presets.read_toml(EXAMPLES / "reference-114-119.toml")
    data["ambient_temperature_c"] = AMBIENT_C
    print(f"reference mission at {AMBIENT_C:g} °C, strategy '{args.strategy}'")
    print(
        "| weather | wind [m/s] | sun [W/m²] | peak winding [°C] | peak flange [°C] | "
        "thermal stops | held [s] | recovered [Wh] | run [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    cases: list[tuple[str, float, float]] = [("none (today)", 0.0, 0.0)]
    cases += [("constant", w, sun) for sun in SUNS_W_PER_M2 for w in WINDS_M_PER_S]
    for label, wind, sun in cases:
        case = dict(data)
        if label != "none (today)":
            case["weather"] = {
                "line_azimuth_deg": 0.0,
                "ambient_temperature_c": AMBIENT_C,
                "wind_speed_m_per_s": wind,
                "wind_direction_deg": 0.0,  # from the north, the line runs north: a head wind
                "irradiance_w_per_m2": sun,
            }
        mission = mission_from_dict(case, EXAMPLES, "reference")
        began = time.perf_counter()
        r = row(simulate(mission, args.strategy))
        elapsed = time.perf_counter() - began
        print(
            f"| {label} | {wind:g} | {sun:g} | {r['winding']:.1f} | {r['flange']:.1f} | "
            f"{r['stops']} | {r['held']:.0f} | {r['recovered']:.3f} | {elapsed:.1f} |"
        )
    if args.no_window:
        return 0
    mission = load_mission(EXAMPLES / "reference-hot-day.toml")
    forecast = EXAMPLES / "seville-july-forecast.csv"
    print(
        f"\nlinewalk window {Path(mission.source).name} --weather {forecast.name} --date 2025-07-15"
    )
    for jobs in (1, 2):
        began, cpu = time.perf_counter(), _cpu_s()
        window = start_window(mission, forecast, date(2025, 7, 15), 3600.0, jobs=jobs)
        elapsed, cpu = time.perf_counter() - began, _cpu_s() - cpu
        if jobs == 1:
            for line in window.lines():
                print(f"  {line}")
        print(
            f"  {jobs} process(es): wall time {elapsed:.1f} s, CPU time {cpu:.1f} s for "
            f"{len(window.options)} starts (target: under 60 s; the machine's load "
            f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
