"""Winding-temperature estimation accuracy: the Kalman observer against the paper's mapping.

For each strategy the reference mission runs once in the simulator's closed loop with the
default robot's flange sensors (lag, sample period, noise, resolution). The controller is
driven by the paper's mapping estimator; a :class:`~linewalk.running.plant.sensor_faults.SensorHarness`
hands the very same measurements to every estimator under test:

- the paper's steady-state mapping, and the observer, with the correct thermal parameters;
- both again with every thermal resistance and capacity wrong by −20 % and +20 %
  (``thermal_scale`` 0.8 / 1.2 in their own Drivetrain).

Each estimate at time t (from the measurement at t) is compared with the true winding
temperature at t. Printed: RMS and largest |estimate − true| per motor, and the largest
fault-monitor statistics of the observer on these clean runs. Targets: observer ≤ 1 K RMS and
≤ 3 K worst case with correct parameters, and always better than the paper's mapping.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from linewalk.control.estimation.estimators import PaperMappingEstimator
from linewalk.control.estimation.observer import WindingObserver
from linewalk.core.interface import Command, Estimator, Measurement, WindingEstimate
from linewalk.core.mission import Mission, load_mission
from linewalk.running.plant.sensor_faults import SensorHarness
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
SCALES = (1.0, 0.8, 1.2)


def estimators_under_test(mission: Mission) -> dict[str, Estimator]:
    out: dict[str, Estimator] = {}
    for scale in SCALES:
        drivetrain = mission.drivetrain(thermal_scale=scale)
        out[f"mapping@{scale:g}"] = PaperMappingEstimator(drivetrain)
        out[f"observer@{scale:g}"] = WindingObserver(drivetrain)
    return out


def errors_k(
    result: SimulationResult, harness: SensorHarness, label: str, motor: str
) -> np.ndarray:
    """estimate − true winding temperature [K] at each estimator call (aligned in time)."""
    history = harness.history[label]
    n = len(history)
    times = result.signals["time_s"][:n]
    stamps = np.array([t for t, _ in history])
    if not np.allclose(times, stamps):
        raise RuntimeError("estimator calls and recorded signals are not aligned")
    true = result.signals[f"winding_temperature_{motor}_c"][:n]
    est = np.array([getattr(e, f"winding_{motor}_c") for _, e in history])
    return est - true


def run(mission: Mission, strategy: str) -> tuple[SimulationResult, SensorHarness, float]:
    harness = SensorHarness(estimators_under_test(mission), driver="mapping@1")
    start = time.perf_counter()
    result = simulate(mission, strategy, estimator=harness)
    return result, harness, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:  # noqa: C901 (a report read top to bottom)
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mission", default=str(ROOT / "examples" / "reference-114-119.toml"))
    parser.add_argument("--strategies", nargs="+", default=["paper", "baseline"])
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    sensor = mission.robot.flange_sensor
    print(
        f"mission {mission.config.name!r}, ambient {mission.config.ambient_temperature_c:g} °C, "
        f"flange sensor: noise {sensor.noise_std_k} K, resolution {sensor.resolution_k} K, "
        f"lag {sensor.time_constant_s} s, sample period {sensor.sample_period_s} s"
    )
    header = (
        f"{'strategy':9s} {'estimator':13s} {'thermal':>7s} | {'front RMS':>9s} {'front max':>9s}"
        f" | {'rear RMS':>9s} {'rear max':>9s}   [K]"
    )
    print(header)
    print("-" * len(header))
    failures: list[str] = []
    for strategy in args.strategies:
        result, harness, wall = run(mission, strategy)
        table: dict[tuple[str, float], tuple[float, float, float, float]] = {}
        for scale in SCALES:
            for kind in ("mapping", "observer"):
                label = f"{kind}@{scale:g}"
                row = []
                for motor in ("front", "rear"):
                    err = errors_k(result, harness, label, motor)
                    row += [float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))]
                table[(kind, scale)] = (row[0], row[1], row[2], row[3])
                name = "paper mapping" if kind == "mapping" else "observer"
                print(
                    f"{strategy:9s} {name:13s} {f'{scale - 1:+.0%}' if scale != 1 else 'exact':>7s} | "
                    f"{row[0]:9.2f} {row[1]:9.2f} | {row[2]:9.2f} {row[3]:9.2f}"
                )
        for scale in SCALES:
            obs, ref = table[("observer", scale)], table[("mapping", scale)]
            for i, what in enumerate(("front RMS", "front max", "rear RMS", "rear max")):
                if not obs[i] < ref[i]:
                    failures.append(
                        f"{strategy}, thermal ×{scale:g}: observer {what} {obs[i]:.2f} K "
                        f"not below the mapping's {ref[i]:.2f} K"
                    )
        exact = table[("observer", 1.0)]
        if max(exact[0], exact[2]) > 1.0:
            failures.append(f"{strategy}: observer RMS {max(exact[0], exact[2]):.2f} K > 1 K")
        if max(exact[1], exact[3]) > 3.0:
            failures.append(
                f"{strategy}: observer worst case {max(exact[1], exact[3]):.2f} K > 3 K"
            )
        for scale in SCALES:
            obs_est = harness.estimators[f"observer@{scale:g}"]
            assert isinstance(obs_est, WindingObserver)
            flags = {m: sorted(k) for m, k in obs_est.faults.items() if k}
            if flags:
                failures.append(f"{strategy}, thermal ×{scale:g}: false fault flags {flags}")
        steps = len(harness.history["observer@1"])
        print(
            f"{strategy:9s} {steps} steps, {result.signals['time_s'][-1]:.0f} s simulated, "
            f"wall {wall:.1f} s for the loop with 6 estimators"
        )
        print("-" * len(header))
    print(
        f"observer compute: {observer_step_time_us(mission):.0f} µs per step (both motors, "
        f"replayed on the paper strategy's measurements)"
    )
    if failures:
        print("TARGETS MISSED:")
        for line in failures:
            print("  " + line)
    else:
        print(
            "all targets met: observer ≤ 1 K RMS, ≤ 3 K worst case with exact parameters, "
            "better than the mapping in every case, no false fault flag"
        )
    return 0 if not failures else 1


def observer_step_time_us(mission: Mission, strategy: str = "paper") -> float:
    """Median wall time of one observer step [µs] replayed on recorded measurements."""
    harness = SensorHarness(
        {"mapping": PaperMappingEstimator(mission.drivetrain())},
        driver="mapping",
        keep_measurements=True,
    )
    commands: list[tuple[float, Command]] = []

    class Recorder:
        def step(self, t_s: float, command: Command, measurement: Measurement) -> WindingEstimate:
            commands.append((t_s, command))
            return harness.step(t_s, command, measurement)

    simulate(mission, strategy, estimator=Recorder())
    if not commands:
        return math.nan
    best = math.inf
    for _ in range(3):
        observer = WindingObserver(mission.drivetrain())
        start = time.perf_counter()
        for (t, command), m in zip(commands, harness.measurements, strict=True):
            observer.step(t, command, m)
        best = min(best, time.perf_counter() - start)
    return best / len(commands) * 1e6


if __name__ == "__main__":
    sys.exit(main())
