"""The paper's field test over #114-#119, in numbers (issue 13, item 4).

    PYTHONPATH=src python benchmarks/paper_field.py [--mission M.toml] [--no-sensitivity] [--fit]

Simulates ``examples/paper-field-114-119.toml`` (whose estimated values are FITTED to the
paper's numbers, not measured) in servo drive and with the paper's strategy, and prints each
published number beside the model's, read as :mod:`linewalk.running.calibrate.paper_field` defines
(the paper's wording is there too). Then the sensitivity of each reading to each fitted value
at the example's point (central differences on 2 % of each plausible range) and its singular
values: whether the four numbers pin the fitted values or leave a valley.

``--fit`` redoes the fit (scipy's least_squares, up to 80 evaluations of two runs each, about
5 min on an idle core): the six values of ``FITTED_NAMES`` from ``FIT_START`` on the reference example,
against the four numbers; it prints the values the example's files hold (``--write`` writes
them there, on the lines marked FITTED). The last line:
``worst deviation from the paper's field numbers: X °C`` (target X ≤ 0.5).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from linewalk.core.mission import load_mission
from linewalk.running.calibrate.paper_field import PUBLISHED, deviations_c, field_readings, run_pair
from linewalk.running.calibrate.paper_field_fit import (
    FIELD_PARAMETERS,
    FIT_START,
    FITTED_NAMES,
    field_mission,
    field_values,
    fit_field,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper-field-114-119.toml"
REFERENCE = ROOT / "examples" / "reference-114-119.toml"


def _ledger_text(mission_path: Path) -> str:
    from linewalk.core.params import presets

    data = presets.read_toml(mission_path)
    return (mission_path.parent / data["ledger"]).read_text(encoding="utf-8")


def _readings(mission_path: Path) -> dict[str, float]:
    runs = run_pair(load_mission(mission_path))
    return field_readings(runs["servo"], runs["paper"])


def _print_numbers(readings: dict[str, float]) -> float:
    deviations = deviations_c(readings)
    print("| number | paper [°C] | model [°C] | model − paper [K] | read as |")
    print("|---|---:|---:|---:|---|")
    for n in PUBLISHED:
        print(
            f"| {n.key} | {n.value_c:.1f} | {readings[n.key]:.2f} | "
            f"{deviations[n.key]:+.2f} | {n.reading} |"
        )
    return max(abs(d) for d in deviations.values())


def _sensitivity(mission_path: Path) -> None:
    base = load_mission(mission_path)
    ledger = _ledger_text(mission_path)
    values = field_values(base, ledger)
    params = [p for p in FIELD_PARAMETERS if p.name in FITTED_NAMES]
    rows = []
    for p in params:
        h = 0.02 * (p.high - p.low)
        ends = []
        for sign in (+1.0, -1.0):
            moved = values | {p.name: values[p.name] + sign * h}
            runs = run_pair(field_mission(base, ledger, moved))
            ends.append(np.array(list(field_readings(runs["servo"], runs["paper"]).values())))
        rows.append((ends[0] - ends[1]) / (2.0 * h))
    jac = np.array(rows).T  # (numbers, parameters)
    print("\nsensitivity at the example's point: ∂reading/∂value, and × the plausible range [K]")
    print("| value (range) | " + " | ".join(n.key for n in PUBLISHED) + " |")
    print("|---|" + "---:|" * len(PUBLISHED))
    for j, p in enumerate(params):
        width = p.high - p.low
        cells = " | ".join(
            f"{jac[i, j]:+.3g} ({jac[i, j] * width:+.2f})" for i in range(len(PUBLISHED))
        )
        print(f"| {p.name} = {values[p.name]:.4g} {p.unit} ({p.low:g}-{p.high:g}) | {cells} |")
    scaled = jac * np.array([p.high - p.low for p in params])
    sv = np.linalg.svd(scaled, compute_uv=False)
    print(
        "singular values of the range-scaled sensitivity [K]: "
        + ", ".join(f"{s:.3g}" for s in sv)
        + f" — {len(params)} values against {len(PUBLISHED)} numbers: at least "
        f"{len(params) - len(PUBLISHED)} directions the numbers cannot see (not unique)"
    )


#: where each fitted value lives in the example's files: (file, the line's key)
_EXAMPLE_LINES = {
    "housing_ambient_thermal_resistance_factor": (
        "paper-field-114-119-robot.toml",
        "housing_ambient_thermal_resistance_factor",
    ),
    "centre_of_mass_below_wire_m": (
        "paper-field-114-119-robot.toml",
        "centre_of_mass_below_wire_m",
    ),
    "regen_conduction_resistance_ohm": (
        "paper-field-114-119-robot.toml",
        "conduction_resistance_ohm",
    ),
    "brake_resistance_ohm": ("paper-field-114-119-robot.toml", "resistance_ohm"),
    "thermal_time_constant_motor_s": (
        "paper-field-114-119-motor.toml",
        "thermal_time_constant_motor_s",
    ),
}


def _write_example(values: dict[str, float]) -> None:
    """Write the fitted values into the example's files, on their lines marked FITTED."""
    import re

    from linewalk.running.calibrate.paper_field_fit import set_elevation

    folder = EXAMPLE.parent
    for name, (file, key) in _EXAMPLE_LINES.items():
        path = folder / file
        line = re.compile(rf"^({key} = )[-+0-9.eE]+(\s+# FITTED)", re.M)
        text, n = line.subn(rf"\g<1>{values[name]:.4g}\g<2>", path.read_text(encoding="utf-8"))
        if n != 1:
            raise SystemExit(f"{path.name}: no single FITTED line for {key}")
        path.write_text(text, encoding="utf-8")
    ledger = folder / "paper-field-114-119-towers.csv"
    text = ledger.read_text(encoding="utf-8")
    ledger.write_text(set_elevation(text, "118", values["tower_118_elevation_m"]), "utf-8")
    print(f"  written into {EXAMPLE.name}'s robot, motor and ledger files")


def _fit(write: bool) -> None:
    base = load_mission(REFERENCE)
    ledger = _ledger_text(REFERENCE)
    t0 = time.perf_counter()
    fit = fit_field(
        base,
        ledger,
        FITTED_NAMES,
        start=FIT_START,
        log=lambda line: print(f"  {time.perf_counter() - t0:6.0f} s  {line}", flush=True),
    )
    print(f"\nfit: {fit.message} ({fit.evaluations} evaluations, the best one kept)")
    for name, value in fit.values.items():
        print(f"  {name} = {value:.4g}")
    print(f"  worst deviation at the fit: {fit.worst_deviation_k:.2f} K")
    if write:
        _write_example(fit.values)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", type=Path, default=EXAMPLE)
    parser.add_argument("--no-sensitivity", action="store_true")
    parser.add_argument("--fit", action="store_true", help="redo the fit (several minutes)")
    parser.add_argument(
        "--write", action="store_true", help="with --fit: write the values into the example"
    )
    args = parser.parse_args(argv)
    if args.fit:
        _fit(args.write)
    t0 = time.perf_counter()
    readings = _readings(args.mission)
    print(f"\n{args.mission.name}: servo and paper runs in {time.perf_counter() - t0:.1f} s")
    worst = _print_numbers(readings)
    if not args.no_sensitivity:
        _sensitivity(args.mission)
    print(f"\nworst deviation from the paper's field numbers: {worst:.2f} °C")
    return 0


if __name__ == "__main__":
    sys.exit(main())
