"""Calibration from logs (issue 13): robots whose motors differ from the datasheet, calibrated
from one reference-mission log each, then used by the observer and the planner.

    PYTHONPATH=src python benchmarks/calibration.py [--seeds 5] [--first-seed 1] [--no-optimal]

Per seed: a true robot whose motors' R_th1, R_th2, C_w, C_s and no-load current are each drawn
uniformly within ±30 % of the datasheet (independently per motor). Its log is the reference
mission #114–#119 at 38 °C with the paper's strategy and the default flange sensors (the
seed's noise), fitted by ``linewalk calibrate`` twice:

- ``flange``: the log as it is (flange readings, currents, speed);
- ``thermometer``: the same robot with the winding thermometer
  (:class:`~linewalk.core.params.records.WindingThermometerParams` defaults: 1 A test current, 1 mV
  resolution, 0.5 mV noise) and a 20 min clamped hold at the last tower after the mission
  (``[simulation] final_hold_s``), the thermometer reading every 10 s during it.

Then with each model (the datasheet's, the two fitted ones and, as the floor, the true one):
the observer on the reference line at 25 °C with the baseline strategy (other currents and
temperatures than the log's) and on a generated line (``linewalk.core.line.generate`` seed
100 + seed, 25 °C, the paper's strategy), all models watching the same measurements
(:class:`~linewalk.running.plant.sensor_faults.SensorHarness`); and ``optimal`` at 2 K on the
reference mission's true plant with the model as its controller's and its observer's.

Targets: every parameter the report calls identified within 5 % of the truth; the observer
with the fitted model: worst winding error ≤ 1.5 K (on the reference line at 25 °C); ``optimal``
with the fitted model holds its 2 K bound on the true plant. The last line:
``worst winding error after calibration: X K (uncalibrated: Y K)`` (the thermometer fit and the
datasheet model, observer on the reference line at 25 °C).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.control.estimation.observer import WindingObserver
from linewalk.control.optimal import build_optimal_controller
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.line import generate as gen
from linewalk.core.mission import Mission, generated_mission, load_mission
from linewalk.core.params.records import MotorParams, WindingThermometerParams
from linewalk.running.calibrate import IDENTIFIED, Calibration, LogTable, ThermalValues, calibrate
from linewalk.running.calibrate.model import NAMES
from linewalk.running.plant.sensor_faults import SensorHarness
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
SPREAD = 0.3
TOLERANCE = 0.05
OBSERVER_TARGET_K = 1.5
BOUND_K = 2.0
OTHER_AMBIENT_C = 25.0
FINAL_HOLD_S = 1200.0


def true_motor(datasheet: MotorParams, factors: np.ndarray, mounting: float) -> MotorParams:
    """The datasheet motor with its five thermal quantities scaled by ``factors``."""
    values = ThermalValues.of_motor(datasheet, mounting).as_array() * factors
    return ThermalValues.from_array(values).motor(datasheet, mounting)


def with_motors(mission: Mission, front: MotorParams, rear: MotorParams) -> Mission:
    return dataclasses.replace(mission, front_motor=front, rear_motor=rear)


def worst_errors_k(result, harness: SensorHarness, label: str) -> float:  # type: ignore[no-untyped-def]
    history = harness.history[label]
    n = len(history)
    worst = 0.0
    for motor in ("front", "rear"):
        true = result.signals[f"winding_temperature_{motor}_c"][:n]
        est = np.array([getattr(e, f"winding_{motor}_c") for _, e in history])
        worst = max(worst, float(np.max(np.abs(est - true))))
    return worst


def other_mission(seed: int) -> Mission:
    rng = np.random.default_rng(100 + seed)
    spans = gen.random_spans(rng, int(rng.integers(3, 6)), 12.0)
    reference = load_mission(ROOT / "examples" / "reference-114-119.toml")
    return generated_mission(
        spans, reference.robot, OTHER_AMBIENT_C, "paper", f"generated seed {100 + seed}"
    )


def reference_log(truth: Mission, seed: int, thermometer: bool) -> LogTable:
    """The reference mission on the true robot with the seed's sensor noise; with the winding
    thermometer, also its readings during a final hold of FINAL_HOLD_S at the last tower."""
    simulation = truth.config.simulation.model_copy(
        update={"seed": seed, "final_hold_s": FINAL_HOLD_S if thermometer else 0.0}
    )
    robot = truth.robot
    if thermometer:
        robot = robot.model_copy(update={"winding_thermometer": WindingThermometerParams()})
    run = dataclasses.replace(
        truth, robot=robot, config=truth.config.model_copy(update={"simulation": simulation})
    )
    log = simulate(run, "paper")
    label = f"reference seed {seed}{' + thermometer hold' if thermometer else ''}"
    return LogTable(label, dict(log.signals), truth.config.ambient_temperature_c)


def parameter_errors(
    cal: Calibration, motors: dict[str, MotorParams], mounting: float
) -> tuple[dict[str, tuple[float, str]], list[str], float]:
    """Per motor.parameter: (fitted / true − 1, status); the identified ones beyond TOLERANCE;
    the largest identified error."""
    errors: dict[str, tuple[float, str]] = {}
    misses = []
    worst = 0.0
    for motor, true in motors.items():
        truth_values = ThermalValues.of_motor(true, mounting).as_array()
        for p, t in zip(cal.reports[motor].parameters, truth_values, strict=True):
            err = p.value / t - 1.0
            errors[f"{motor}.{p.name}"] = (err, p.status)
            if p.status == IDENTIFIED:
                worst = max(worst, abs(err))
                if abs(err) > TOLERANCE:
                    misses.append(f"{motor} {p.name} {100 * err:+.1f} %")
    return errors, misses, worst


def other_reference(truth: Mission) -> Mission:
    """The reference line on the true robot, but at OTHER_AMBIENT_C (the baseline strategy is
    run on it: other currents, other temperatures than the calibration log's)."""
    config = truth.config.model_copy(update={"ambient_temperature_c": OTHER_AMBIENT_C})
    return dataclasses.replace(truth, config=config)


def run_seed(seed: int, reference: Mission, optimal: bool) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    mounting = reference.robot.housing_ambient_thermal_resistance_factor
    factors = {m: rng.uniform(1.0 - SPREAD, 1.0 + SPREAD, len(NAMES)) for m in ("front", "rear")}
    motors = {
        "front": true_motor(reference.front_motor, factors["front"], mounting),
        "rear": true_motor(reference.rear_motor, factors["rear"], mounting),
    }
    truth = with_motors(reference, motors["front"], motors["rear"])
    start = time.perf_counter()
    out: dict[str, Any] = {}
    models = {"datasheet": reference.drivetrain()}
    for label, thermometer in (("flange", False), ("thermometer", True)):
        cal = calibrate([reference_log(truth, seed, thermometer)], "default")
        errors, misses, worst = parameter_errors(cal, motors, mounting)
        out[label] = {"errors": errors, "misses": misses, "worst_identified": worst}
        models[label] = Drivetrain.build(
            reference.robot, cal.fitted["front"], cal.fitted["rear"], reference.gearhead
        )
    models["true"] = truth.drivetrain()
    out["observer_k"], out["observer_generated_k"] = {}, {}
    for key, mission in (
        ("observer_k", other_reference(truth)),
        ("observer_generated_k", with_motors(other_mission(seed), *motors.values())),
    ):
        harness = SensorHarness(
            {label: WindingObserver(model) for label, model in models.items()},
            driver="thermometer",
        )
        run = simulate(mission, "baseline" if key == "observer_k" else "paper", estimator=harness)
        out[key] = {label: worst_errors_k(run, harness, label) for label in models}
    if optimal:
        ambient = truth.config.ambient_temperature_c
        out["optimal_k"] = {}
        for label, model in models.items():
            ctrl = build_optimal_controller(
                truth, model, ambient, bound_k=BOUND_K, params=truth.config.optimal
            )
            res = simulate(truth, "optimal", controller=ctrl, estimator=WindingObserver(model))
            out["optimal_k"][label] = res.summary()["max_abs_winding_temperature_difference_k"]
    out["wall_s"] = time.perf_counter() - start
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--no-optimal", action="store_true", help="skip the planner runs")
    args = parser.parse_args(argv)
    reference = load_mission(ROOT / "examples" / "reference-114-119.toml")
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        row = run_seed(seed, reference, not args.no_optimal)
        rows.append(row)
        print(f"seed {seed} ({row['wall_s']:.0f} s):", flush=True)
        for label in ("flange", "thermometer"):
            cells = [
                f"{100 * err:+5.1f}{'*' if status == IDENTIFIED else ' '}"
                for err, status in row[label]["errors"].values()
            ]
            print(
                f"  {label:<12} fit error % front | rear: "
                + " ".join(cells[:5])
                + " | "
                + " ".join(cells[5:])
            )
            if row[label]["misses"]:
                print(
                    f"  MISS identified beyond {100 * TOLERANCE:g} %: "
                    + "; ".join(row[label]["misses"])
                )
        for key, where in (
            ("observer_k", "reference line at 25 °C, baseline"),
            ("observer_generated_k", "generated line, paper"),
        ):
            print(
                f"  observer worst |T_w error| [K], {where}: "
                + ", ".join(f"{label} {value:.2f}" for label, value in row[key].items())
            )
        if "optimal_k" in row:
            print(
                f"  optimal@{BOUND_K:g}K max |dT| on the true plant [K]: "
                + ", ".join(f"{label} {value:.2f}" for label, value in row["optimal_k"].items())
            )
    print(f"(* identified; parameters in the order {', '.join(NAMES)})")
    for label in ("flange", "thermometer"):
        worst = max(r[label]["worst_identified"] for r in rows)
        count = sum(status == IDENTIFIED for r in rows for _, status in r[label]["errors"].values())
        print(
            f"{label}: {count} of {len(rows) * 2 * len(NAMES)} parameters identified, worst "
            f"{100 * worst:.2f} % off the truth (target {100 * TOLERANCE:g} %)"
        )
    worst = {label: max(r["observer_k"][label] for r in rows) for label in rows[0]["observer_k"]}
    print(
        "observer on the reference line at 25 °C (baseline), worst winding error: "
        + ", ".join(f"{label} model {value:.2f} K" for label, value in worst.items())
        + f" (target {OBSERVER_TARGET_K:g} K)"
    )
    generated = {
        label: max(r["observer_generated_k"][label] for r in rows)
        for label in rows[0]["observer_generated_k"]
    }
    print(
        "observer on the generated lines (paper), worst winding error: "
        + ", ".join(f"{label} model {value:.2f} K" for label, value in generated.items())
        + " (no target: the true model's own error is the floor)"
    )
    if not args.no_optimal:
        opt = {label: max(r["optimal_k"][label] for r in rows) for label in rows[0]["optimal_k"]}
        print(
            f"optimal@{BOUND_K:g}K on the true plant, max |dT|: "
            + ", ".join(f"{label} model {value:.2f} K" for label, value in opt.items())
            + f" (bound {BOUND_K:g} K)"
        )
        # as the planner suite judges a bound: 2 K, or what the true model itself achieves
        # + 0.1 K where the true robot cannot hold 2 K on this line
        held = {
            label: sum(
                r["optimal_k"][label] <= max(BOUND_K, r["optimal_k"]["true"] + 0.1) + 1e-9
                for r in rows
            )
            for label in rows[0]["optimal_k"]
        }
        print(
            "optimal holds max(2 K, the true model's + 0.1 K) on: "
            + ", ".join(f"{label} model {n} of {len(rows)}" for label, n in held.items())
        )
    print(
        f"worst winding error after calibration: {worst['thermometer']:.2f} K "
        f"(uncalibrated: {worst['datasheet']:.2f} K)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
