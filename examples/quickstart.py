"""Answer a planner's questions with the Python API: will this section at 38 °C overheat,
how much energy comes back, and where must the robot pause?

    python examples/quickstart.py [--ambient-c 38]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from linewalk.core.mission import load_mission
from linewalk.running.sim.simulator import simulate

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ambient-c", type=float, default=38.0)
    parser.add_argument("--mission", default=str(HERE / "reference-114-119.toml"))
    args = parser.parse_args(argv)

    mission = load_mission(args.mission)
    for strategy in ("servo", "baseline", "paper"):
        result = simulate(mission, strategy, ambient_c=args.ambient_c)
        s = result.summary()
        limit = mission.front_motor.max_winding_temperature_c
        hottest = max(s["peak_winding_temperature_front_c"], s["peak_winding_temperature_rear_c"])
        print(
            f"{strategy:8s} hottest winding {hottest:6.1f} °C (limit {limit:.0f} °C), "
            f"largest |ΔT| {s['max_abs_winding_temperature_difference_k']:5.2f} K, "
            f"energy back {s['energy_to_battery_wh']:5.2f} Wh, "
            f"{s['thermal_stop_count']} thermal stops ({s['thermal_stop_time_s']:.0f} s), "
            f"mission {s['mission_time_s'] / 60:.0f} min"
        )
        for event in result.events:
            if event.kind in ("thermal_stop", "braking_capacity_shortfall", "thermal_runaway"):
                print(
                    f"         {event.kind} at {event.position_m:7.1f} m in span {event.span}: "
                    f"{event.detail}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
