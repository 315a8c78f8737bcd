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
  time: on a shared machine the CPU time is the figure to compare);
- the forecast in the plans (``--forecast-plans``, or alone with ``--only-forecast-plans``):
  the hot-day mission started at a few hours (``--starts``), strategy ``optimal`` with a 2 K
  bound, its plans propagating the forecast over their horizon against the design point's
  constant ambient: max |ΔT|, energy recovered, time in thermal stops, limit violations
  (control_suite's counts) and the peak flange; then the check before departure's verdict
  (its twin in the forecast's worst over the allowed lateness) against the simulated outcome
  of the robot on time and as late as that allowance.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from datetime import date
from pathlib import Path
from typing import Any

from linewalk.control.optimal import build_optimal_controller
from linewalk.core.mission import Mission, load_mission, mission_from_dict
from linewalk.core.params import presets
from linewalk.core.units import joules_to_wh
from linewalk.running.planning.check import check_mission, forecast_lateness_s
from linewalk.running.planning.start_window import start_window
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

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
    parser.add_argument("--forecast-plans", action="store_true")
    parser.add_argument("--only-forecast-plans", action="store_true")
    parser.add_argument("--starts", default="8,11,14,17", help="local start hours")
    parser.add_argument(
        "--flange-stop-c", type=float, default=None, help="the plans' section with this stop"
    )
    args = parser.parse_args()
    hours = [int(h) for h in args.starts.split(",")]
    if args.only_forecast_plans:
        return forecast_plans(hours, args.flange_stop_c)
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
    return forecast_plans(hours, args.flange_stop_c) if args.forecast_plans else 0


BOUND_K = 2.0


def hot_day_at(hour: int, flange_stop_c: float | None = None) -> Mission:
    """The hot-day example mission started at ``hour`` local time (its site's date and zone),
    with its flange stop at ``flange_stop_c`` (resume 8 K below it) if given."""
    data = presets.read_toml(EXAMPLES / "reference-hot-day.toml")
    if flange_stop_c is not None:
        data["safety"]["flange_stop_c"] = flange_stop_c
        data["safety"]["flange_resume_c"] = flange_stop_c - 8.0
    data["weather"]["site"]["start"] = f"2025-07-15T{hour:02d}:00:00+02:00"
    data["strategy"] = "optimal"
    data["optimal"] = {"temperature_difference_bound_k": BOUND_K}
    return mission_from_dict(data, EXAMPLES, f"reference-hot-day.toml at {hour:02d}:00")


def _optimal_row(mission: Mission, with_forecast: bool) -> dict[str, Any]:
    from control_suite import limit_checks

    air = mission.motor_air()
    assert air is not None
    dt, ambient, design_forecast = mission.controller_model(air.ambient_c(0.0), air)
    forecast = design_forecast if with_forecast else None
    controller = build_optimal_controller(mission, dt, ambient, bound_k=BOUND_K, forecast=forecast)
    result = simulate(mission, "optimal", controller=controller, air=air)
    summary = result.summary()
    return {
        **row(result),
        "dt": summary["max_abs_winding_temperature_difference_k"],
        "violations": limit_checks(result, mission, ambient)["limit_violation_count"],
        "design_c": ambient,
    }


def forecast_plans(hours: list[int], flange_stop_c: float | None = None) -> int:
    """Print the two tables of the forecast in the plans (module docstring)."""
    stop = "" if flange_stop_c is None else f", flange stop {flange_stop_c:g} °C"
    print(
        f"\nthe forecast in the plans: reference-hot-day.toml + seville-july-forecast.csv, "
        f"optimal, {BOUND_K:g} K bound{stop}"
    )
    print(
        "| start | plans' ambient | max abs ΔT [K] | recovered [Wh] | thermal stops [s] | "
        "violations | peak flange [°C] |"
    )
    print("|---|---|---|---|---|---|---|")
    checks = []
    for hour in hours:
        mission = hot_day_at(hour, flange_stop_c)
        for with_forecast in (False, True):
            r = _optimal_row(mission, with_forecast)
            label = (
                "the forecast over the horizon"
                if with_forecast
                else f"measured, held (design {r['design_c']:.1f} °C)"
            )
            print(
                f"| {hour:02d}:00 | {label} | {r['dt']:.3f} | {r['recovered']:.4f} | "
                f"{r['held']:.0f} | {r['violations']} | {r['flange']:.1f} |"
            )
        checks.append((hour, mission, r))
    print(
        "\n| start | check: verdict, stops, peak flange [°C] | on time: stops, peak | "
        "late by the allowance: stops, peak |"
    )
    print("|---|---|---|---|")
    for hour, mission, on_time in checks:
        check = check_mission(mission, strategy="optimal")
        late_s = forecast_lateness_s(mission)
        air = mission.motor_air()
        assert air is not None and check.run is not None
        late = row(simulate(mission, "optimal", air=air.shifted(late_s)))
        predicted = row(check.run)
        kinds = "+".join(sorted({st.kind for st in check.stretches if st.reached})) or "none"
        print(
            f"| {hour:02d}:00 | exit {check.exit_code} ({kinds}), {predicted['stops']}, "
            f"{predicted['flange']:.1f} | {on_time['stops']}, {on_time['flange']:.1f} | "
            f"{late_s:.0f} s: {late['stops']}, {late['flange']:.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
