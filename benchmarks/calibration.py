"""Calibration from logs (issue 13): robots whose motors differ from the datasheet, calibrated
from one reference-mission log each, then used by the observer and the planner.

    PYTHONPATH=src python benchmarks/calibration.py [--seeds 5] [--first-seed 1] [--no-optimal]
        [--defects]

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

``--defects`` (issue 23) adds, per seed, a robot drawn within ±20 % of the datasheet
(:data:`DEFECT_SPREAD`) whose flange log is fitted with each defect a real log has
(:data:`DEFECTS`): a 1,000 s telemetry dropout, currents NaN for 500 s, the ground station's
export (mean currents with 20 mA of sensor noise, no RMS current), the ambient 0.5 K off,
the currents 2 % high (with the robot file's default ``current_gain_std`` and with it stating
2 %), and a log that starts 600 s into the run. Per defect: the verdicts, tracebacks, values
called identified beyond 5 % of the truth, the share of true values inside their 95 %
intervals, the nuisance estimates, and whether the row's target holds (right and covered, or
``do not use``); for the export, the observer's worst winding error with the fitted file on
the reference line at 25 °C. Printed before the last line, whose form does not change.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.control.estimation.observer import WindingObserver
from linewalk.control.optimal import build_optimal_controller
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import MODE_CODES
from linewalk.core.line import generate as gen
from linewalk.core.mission import Mission, generated_mission, load_mission
from linewalk.core.params import presets
from linewalk.core.params.records import MotorParams, WindingThermometerParams
from linewalk.running.calibrate import IDENTIFIED, Calibration, LogTable, ThermalValues, calibrate
from linewalk.running.calibrate.model import NAMES
from linewalk.running.calibrate.report import AT_BOUND, DO_NOT_USE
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


# ----------------------------------------------------------------------------- defective logs

DEFECT_SPREAD = 0.2
#: what a mean-current export's sensor adds [A] (the ground station's history)
EXPORT_NOISE_A = 0.02
Columns = dict[str, np.ndarray]


def _rows(cols: Columns, keep: np.ndarray) -> Columns:
    return {k: v[keep] for k, v in cols.items()}


def _dropout(cols: Columns) -> Columns:
    t = cols["time_s"]
    return _rows(cols, ~((t > 1000.0) & (t < 2000.0)))


def _nan_currents(cols: Columns) -> Columns:
    out, t = dict(cols), cols["time_s"]
    for motor in ("front", "rear"):
        current = out[f"current_rms_{motor}_a"].copy()
        current[(t > 1000.0) & (t < 1500.0)] = math.nan
        out[f"current_rms_{motor}_a"] = current
    return out


def _export(cols: Columns) -> Columns:
    """The run as the ground station exports it: mean currents with the sensor's noise, the
    duty, mode, speed, position and flange readings; no RMS current, no ambient."""
    rng = np.random.default_rng(7)
    names = {code: mode.value for mode, code in MODE_CODES.items()}
    out = {
        key: cols[key]
        for key in (
            "time_s",
            "position_m",
            "speed_m_per_s",
            "rear_duty",
            "measured_flange_temperature_front_c",
            "measured_flange_temperature_rear_c",
        )
    }
    out["mode"] = np.array([names[int(c)] for c in cols["mode_code"]], dtype=object)
    for motor in ("front", "rear"):
        mean = np.abs(cols[f"current_{motor}_a"])
        out[f"armature_current_{motor}_a"] = mean + rng.normal(0.0, EXPORT_NOISE_A, len(mean))
    return out


def _gain(cols: Columns) -> Columns:
    out = dict(cols)
    for motor in ("front", "rear"):
        out[f"current_rms_{motor}_a"] = cols[f"current_rms_{motor}_a"] * 1.02
    return out


def _late(cols: Columns) -> Columns:
    return _rows(cols, cols["time_s"] >= 600.0)


@dataclass(frozen=True)
class Defect:
    """One defect: how the log is changed, the ambient the log states (offset from the
    truth, K), and the robot file's ``sensor_accuracy`` overrides the fit is given."""

    change: Callable[[Columns], Columns]
    ambient_offset_k: float = 0.0
    accuracy: tuple[tuple[str, float], ...] = ()


DEFECTS = {
    "dropout 1000 s": Defect(_dropout),
    "currents NaN 500 s": Defect(_nan_currents),
    "export, mean currents 20 mA noise": Defect(_export),
    "ambient 0.5 K off": Defect(lambda c: c, ambient_offset_k=0.5),
    "currents 2 % high": Defect(_gain),
    "currents 2 % high, gain stated": Defect(_gain, accuracy=(("current_gain_std", 0.02),)),
    "starts 600 s in": Defect(_late),
}


def _robot_file(folder: Path, accuracy: tuple[tuple[str, float], ...]) -> str | Path:
    if not accuracy:
        return "default"
    data = presets.load("robot", "default").model_dump()
    data["sensor_accuracy"].update(dict(accuracy))
    path = folder / "robot.toml"
    path.write_text(presets.dump_toml(data, "benchmark robot"), encoding="utf-8")
    return path


def coverage(cal: Calibration, motors: dict[str, MotorParams], mounting: float) -> tuple[int, int]:
    """(true values inside their 95 % interval, values with an interval)."""
    inside = total = 0
    for motor, true in motors.items():
        truth = ThermalValues.of_motor(true, mounting).as_array()
        for p, t in zip(cal.reports[motor].parameters, truth, strict=True):
            if p.status != AT_BOUND:
                total += 1
                inside += p.interval95[0] <= t <= p.interval95[1]
    return inside, total


def _fit_defect(
    defect: Defect, cols: Columns, ambient_c: float, motors: dict[str, MotorParams], mounting: float
) -> tuple[dict[str, Any], Calibration | None]:
    with tempfile.TemporaryDirectory() as folder:
        robot = _robot_file(Path(folder), defect.accuracy)
        table = LogTable("defect", defect.change(cols), ambient_c + defect.ambient_offset_k)
        try:
            cal = calibrate([table], robot)
        except Exception:  # a traceback is the defect this benchmark counts
            return {"traceback": traceback.format_exc(limit=3)}, None
    _, misses, _ = parameter_errors(cal, motors, mounting)
    inside, total = coverage(cal, motors, mounting)
    nuisances = {
        f"{motor}.{n.name}": n.value for motor in motors for n in cal.reports[motor].fit.nuisances
    }
    out = {"verdict": cal.verdict.verdict, "reasons": list(cal.verdict.reasons), "misses": misses}
    out |= {"inside": inside, "total": total, "nuisances": nuisances}
    refused = cal.verdict.verdict == DO_NOT_USE
    out["holds"] = refused or (not misses and inside >= 0.9 * total)
    return out, cal


def run_defects(seed: int, reference: Mission) -> dict[str, Any]:
    """Each defect of :data:`DEFECTS` on the flange log of a robot drawn within ±DEFECT_SPREAD."""
    rng = np.random.default_rng(1000 + seed)
    mounting = reference.robot.housing_ambient_thermal_resistance_factor
    motors = {
        motor: true_motor(
            getattr(reference, f"{motor}_motor"),
            rng.uniform(1.0 - DEFECT_SPREAD, 1.0 + DEFECT_SPREAD, len(NAMES)),
            mounting,
        )
        for motor in ("front", "rear")
    }
    truth = with_motors(reference, motors["front"], motors["rear"])
    log = reference_log(truth, seed, thermometer=False)
    assert log.ambient_c is not None
    out: dict[str, Any] = {}
    for name, defect in DEFECTS.items():
        out[name], cal = _fit_defect(defect, log.columns, log.ambient_c, motors, mounting)
        if cal is not None and name.startswith("export") and out[name]["verdict"] != DO_NOT_USE:
            model = Drivetrain.build(
                reference.robot, cal.fitted["front"], cal.fitted["rear"], reference.gearhead
            )
            harness = SensorHarness({"fitted": WindingObserver(model)}, driver="fitted")
            run = simulate(other_reference(truth), "baseline", estimator=harness)
            out[name]["observer_k"] = worst_errors_k(run, harness, "fitted")
    return out


def print_defects(rows: list[dict[str, Any]]) -> None:
    print(f"defective logs, robots within ±{100 * DEFECT_SPREAD:g} % ({len(rows)} seeds):")
    for name in DEFECTS:
        cells = [row[name] for row in rows]
        fits = [c for c in cells if "traceback" not in c]
        verdicts = {
            v: sum(c["verdict"] == v for c in fits) for v in sorted({c["verdict"] for c in fits})
        }
        misses = sum(len(c["misses"]) for c in fits)
        inside, total = sum(c["inside"] for c in fits), sum(c["total"] for c in fits)
        held = sum(c["holds"] for c in fits)
        line = (
            f"  {name:<34} holds {held}/{len(cells)}; tracebacks {len(cells) - len(fits)}; "
            f"verdicts {verdicts}; identified beyond {100 * TOLERANCE:g} %: {misses}; "
            f"inside 95 %: {inside}/{total}"
        )
        observer = [c["observer_k"] for c in fits if "observer_k" in c]
        if observer:
            line += f"; observer worst {max(observer):.2f} K (target {OBSERVER_TARGET_K:g} K)"
        print(line)
        for c in fits:
            wanted = {k: v for k, v in c["nuisances"].items() if "ambient" in k or "gain" in k}
            if wanted and ("ambient" in name or "gain" in name):
                print("    nuisances: " + ", ".join(f"{k} {v:+.3f}" for k, v in wanted.items()))
            if c["misses"]:
                print("    MISS " + "; ".join(c["misses"]))
    bad = sum(not row[name].get("holds", False) for row in rows for name in DEFECTS)
    print(f"defective logs: {bad} of {len(rows) * len(DEFECTS)} fits miss their target")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--no-optimal", action="store_true", help="skip the planner runs")
    parser.add_argument("--defects", action="store_true", help="also fit defective logs")
    args = parser.parse_args(argv)
    reference = load_mission(ROOT / "examples" / "reference-114-119.toml")
    rows = []
    defect_rows: list[dict[str, Any]] = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        row = run_seed(seed, reference, not args.no_optimal)
        rows.append(row)
        if args.defects:
            defect_rows.append(run_defects(seed, reference))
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
    if defect_rows:
        print_defects(defect_rows)
    print(
        f"worst winding error after calibration: {worst['thermometer']:.2f} K "
        f"(uncalibrated: {worst['datasheet']:.2f} K)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
