"""What the wire bending under the robot changes in a mission: with and without the loaded span.

Runs the reference mission (examples/reference-114-119.toml: the default robot, 38 °C) and the
heavy robot's long descent (benchmarks/missions/long-descent.toml with robot-heavy.toml, 58 kg,
at 40 °C, where the paper's strategy must stop to cool) once with ``line_model = "unloaded"``
(the ledger's catenary, the paper's model) and once with ``"loaded"`` (line.loaded), every
strategy, and prints one markdown table: the steepest slope a wheel rests on (the line's, over
every position), the steepest effective slope the robot felt (its record), the braking power
the wheels must absorb at the robot's descent speed on the steepest descent (the line's) and the
largest they absorbed in the run (−(G·sinθ + rolling + drag)·v, whatever brakes: a run's peak may
be a servo stretch at 0.5 m/s), peak winding temperatures,
max |ΔT|, thermal stops, energy recovered to the battery, the net energy left in the wire and
the energy audit's residual.

    .venv/bin/python benchmarks/loaded_missions.py [--strategies baseline,paper] [--missions reference]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from linewalk.core.mission import Mission, mission_from_dict
from linewalk.core.models.robot import required_wheel_force_n
from linewalk.core.params import presets
from linewalk.core.params.mission import STRATEGIES
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = {
    # key: (mission file, robot override, ambient [°C])
    "reference": (ROOT / "examples" / "reference-114-119.toml", None, 38.0),
    "long-descent-heavy": (
        ROOT / "benchmarks" / "missions" / "long-descent.toml",
        "robot-heavy.toml",
        40.0,
    ),
}
LINE_MODELS = ("unloaded", "loaded")


def load(key: str, line_model: str) -> Mission:
    path, robot, _ = MISSIONS[key]
    data = presets.read_toml(path)
    data["line_model"] = line_model
    if robot is not None:
        data["robot"] = robot
    return mission_from_dict(data, path.parent, str(path))


def line_figures(mission: Mission) -> tuple[float, float]:
    """(the steepest contact slope either wheel rests on [°], the largest braking power the
    wheels must absorb at the robot's descent speed [W]) over the line, every 0.25 m and every
    1 cm within 2 m of a tower."""
    line = mission.line
    robot = mission.robot
    v = robot.descent_speed_m_per_s
    total = line.total_arc_length_m
    grid = [np.linspace(0.0, total, int(total / 0.25) + 1)]
    for t in line.tower_arc_positions_m:
        grid.append(np.clip(np.arange(t - 2.0, t + 2.0, 0.01), 0.0, total))
    steepest = power = 0.0
    for s in np.unique(np.concatenate(grid)).tolist():
        front, rear = line.wheel_slopes_at(s)
        steepest = max(steepest, abs(front), abs(rear))
        force = required_wheel_force_n(
            robot.mass_kg,
            line.geometry_at(s)[2],
            v,
            robot.rolling_resistance_coefficient,
            robot.drag_area_m2,
            robot.air_density_kg_per_m3,
        )
        power = max(power, -force * v)
    return math.degrees(steepest), power


def peak_braking_power_w(mission: Mission, signals: dict[str, np.ndarray]) -> float:
    """Largest braking power the wheels absorbed in the run [W]: −(G·sinθ + rolling + drag)·v
    where that is > 0, whatever brakes (the unpowered channels or the servo amplifiers)."""
    robot = mission.robot
    slope = np.radians(signals["slope_angle_deg"])
    speed = signals["speed_m_per_s"]
    force = np.vectorize(required_wheel_force_n, otypes=[float])(
        robot.mass_kg,
        slope,
        speed,
        robot.rolling_resistance_coefficient,
        robot.drag_area_m2,
        robot.air_density_kg_per_m3,
    )
    return float(max(np.max(-force * speed), 0.0))


HEADER = (
    "| mission | wire | strategy | steepest wheel slope [°] | steepest felt [°] | "
    "braking power at descent speed, steepest [W] | peak braking power in the run [W] | "
    "peak T_w front / rear [°C] | max abs ΔT [K] | thermal stops (time [s]) | "
    "to battery [Wh] | wire energy left [J] | audit residual [%] |\n"
    "|:---|:---|:---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", default=",".join(MISSIONS))
    parser.add_argument("--strategies", default=",".join(STRATEGIES))
    args = parser.parse_args(argv)
    rows = []
    for key in args.missions.split(","):
        ambient = MISSIONS[key][2]
        for line_model in LINE_MODELS:
            start = time.perf_counter()
            mission = load(key, line_model)
            build_s = time.perf_counter() - start
            wheel_deg, demand_w = line_figures(mission)
            print(
                f"{key}, {line_model}: {mission.robot.mass_kg:g} kg at {ambient:g} °C; line "
                f"built in {build_s:.2f} s",
                file=sys.stderr,
            )
            for strategy in args.strategies.split(","):
                start = time.perf_counter()
                result = simulate(mission, strategy, ambient_c=ambient)
                s = result.summary()
                sig = result.signals
                felt = float(np.max(np.abs(sig["slope_angle_deg"])))
                print(f"  {strategy}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
                rows.append(
                    f"| {key} | {line_model} | {strategy} | {wheel_deg:.2f} | {felt:.2f} | "
                    f"{demand_w:.1f} | {peak_braking_power_w(mission, sig):.1f} | "
                    f"{s['peak_winding_temperature_front_c']:.1f} / "
                    f"{s['peak_winding_temperature_rear_c']:.1f} | "
                    f"{s['max_abs_winding_temperature_difference_k']:.2f} | "
                    f"{s['thermal_stop_count']} ({s['thermal_stop_time_s']:.0f}) | "
                    f"{s['energy_to_battery_wh']:.3f} | "
                    f"{result.audit.total.wire_stored_j:.1f} | "
                    f"{s['energy_audit_residual_percent']:.3f} |"
                )
    print(HEADER)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
