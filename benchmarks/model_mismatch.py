"""Model mismatch benchmark (issue 22 item 1): the controller plans on the datasheet, the plant
is a robot drawn around it.

    PYTHONPATH=src python benchmarks/model_mismatch.py [--draws 50] [--seed 22] [--workers 2]
        [--quick] [--out model_mismatch.json]

Each draw scales every motor's parameters independently, front and rear apart
(:func:`linewalk.core.params.mismatch.scaled_motor`), uniformly within

- ±20 % on the housing path: R_th2 and C_s (τ_m moves with both);
- ±10 % on the winding path: R_th1 and C_w (τ_w moves with both), and I_0 and R_25.

Each drawn robot is the ``[plant]`` robot of the reference mission (examples/) and of a line
generated for the draw (:mod:`linewalk.core.line.generate`, its own seed), at 25 and 40 °C,
under the look-ahead allocator at a 2 K bound (``optimal``) and the paper's 8 K rule
(``paper``); the controllers, the observer and the supervisor keep the datasheet. Printed per
strategy: the worst and the 95th-percentile true |ΔT| (the plant's windings) and winding-
estimate error (|T̂_w − T_w|, either motor, over the whole run and after its first 20 min),
and how many runs raised ``model_mismatch``. The last line is

    worst |dT| at a 2 K bound over N mismatched robots: X K (paper at 8 K: Y K)

The controllers' estimator is the mission's (``optimal``: the observer, which learns each
motor's R_th1, R_th2 and C_s on the way, issue 22 item 2); printed too: the learned R_th1 and
R_th2 at the reference mission's end against the plant's, and with ``--strategies
optimal,paper,optimal-true`` the energy against ``optimal`` knowing the drawn motors (the
mission's own motors are the drawn ones, no ``[plant]``).

``--spread X``: every half-width X instead (``--spread 0.02``: robots inside ±2 %, on which
``model_mismatch`` should stay quiet). ``--quick``: 2 draws on 2-span generated lines at 40 °C
only (a CI-sized run, not the figure).
A benchmark, not a test: no target is asserted, the figures are printed and written as JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.core.line.generate import random_spans
from linewalk.core.mission import Mission, PlantRobot, generated_mission, load_mission
from linewalk.core.params.mismatch import MOTOR_FACTORS, scaled_motor
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "examples" / "reference-114-119.toml"
#: the half-width of each parameter's uniform draw (relative)
SPREAD = {"R_th1": 0.10, "R_th2": 0.20, "C_w": 0.10, "C_s": 0.20, "I_0": 0.10, "R_25": 0.10}
AMBIENTS_C = (25.0, 40.0)
#: at the missions' 2 K bound and 8 K rule; "optimal-true" (on request): optimal knowing the
#: drawn motors, the reference of the energy figure
STRATEGIES = ("optimal", "paper", "optimal-true")
SETTLE_S = 20 * 60.0  # the estimate's error is also reported after this


def draw_factors(
    rng: np.random.Generator, spread: dict[str, float] | None = None
) -> dict[str, dict[str, float]]:
    """One robot: per motor, a factor per parameter of ``spread`` (default :data:`SPREAD`)."""
    spread = spread or SPREAD
    return {
        motor: {key: float(rng.uniform(1.0 - spread[key], 1.0 + spread[key])) for key in spread}
        for motor in ("front", "rear")
    }


def _mission(line: str, line_seed: int, n_spans: int | None) -> Mission:
    if line == "reference":
        return load_mission(REFERENCE)
    from linewalk.core.params import presets

    rng = np.random.default_rng(line_seed)
    spans = random_spans(rng, n_spans or int(rng.integers(3, 7)), max_tower_slope_deg=12.0)
    robot = presets.load("robot", "default")
    return generated_mission(spans, robot, 25.0, "paper", f"generated #{line_seed}")


def with_plant(mission: Mission, factors: dict[str, dict[str, float]], name: str) -> Mission:
    """``mission`` whose plant's motors are the datasheet's scaled by ``factors``."""
    front = scaled_motor(mission.front_motor, factors["front"], f"{name} front")
    rear = scaled_motor(mission.rear_motor, factors["rear"], f"{name} rear")
    plant = PlantRobot(mission.robot, front, rear, mission.gearhead)
    return dataclasses.replace(mission, plant=plant)


def knowing(mission: Mission, factors: dict[str, dict[str, float]], name: str) -> Mission:
    """``mission`` whose controller's motors are the drawn ones too (the run that knows the
    true motors: no [plant] apart)."""
    front = scaled_motor(mission.front_motor, factors["front"], f"{name} front")
    rear = scaled_motor(mission.rear_motor, factors["rear"], f"{name} rear")
    return dataclasses.replace(mission, front_motor=front, rear_motor=rear, plant=None)


def learned_errors(
    mission: Mission, factors: dict[str, dict[str, float]], s: dict[str, np.ndarray]
) -> dict[str, float]:
    """The learned R_th1 and R_th2 at the run's end relative to the plant's, per motor
    (NaN where the estimator learns nothing; ``factors`` empty when the mission's motors are
    the plant's)."""
    out: dict[str, float] = {}
    for motor in ("front", "rear"):
        net = getattr(mission.drivetrain(), motor).thermal
        for key, name, file_value in (
            ("R_th1", "winding_housing", net.winding_housing_resistance_k_per_w),
            ("R_th2", "housing_ambient", net.housing_ambient_resistance_k_per_w),
        ):
            column = s.get(f"learned_{name}_resistance_{motor}_k_per_w")
            learned = float(column[-1]) if column is not None else float("nan")
            true = file_value * factors.get(motor, {}).get(key, 1.0)
            out[f"learned_{key}_error_{motor}"] = learned / true - 1.0
    return out


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """One drawn robot on one line at one ambient under one strategy (``optimal-true``: the
    optimal strategy knowing the drawn motors)."""
    t0 = time.perf_counter()
    mission = _mission(job["line"], job["line_seed"], job["n_spans"])
    strategy = job["strategy"]
    if strategy == "optimal-true":
        mission, strategy = knowing(mission, job["factors"], f"draw {job['draw']}"), "optimal"
    else:
        mission = with_plant(mission, job["factors"], f"draw {job['draw']}")
    result = simulate(mission, strategy, ambient_c=job["ambient_c"])
    s = result.signals
    dt = np.abs(s["winding_temperature_front_c"] - s["winding_temperature_rear_c"])
    err = np.maximum(
        np.abs(s["estimated_winding_temperature_front_c"] - s["winding_temperature_front_c"]),
        np.abs(s["estimated_winding_temperature_rear_c"] - s["winding_temperature_rear_c"]),
    )
    late = s["time_s"] >= SETTLE_S
    kinds = [str(e.kind) for e in result.events]
    return {
        **{k: v for k, v in job.items() if k != "factors"},
        "factors": job["factors"],
        "completed": "mission_complete" in kinds,
        "max_abs_dt_k": float(dt.max()),
        "max_estimate_error_k": float(err.max()),
        "max_estimate_error_after_20min_k": float(err[late].max()) if late.any() else 0.0,
        "model_mismatch_events": kinds.count("model_mismatch"),
        "mission_time_s": float(s["time_s"][-1]),
        "energy_to_battery_wh": float(result.summary()["energy_to_battery_wh"]),
        **learned_errors(mission, {} if job["strategy"] == "optimal-true" else job["factors"], s),
        "wall_s": time.perf_counter() - t0,
    }


def jobs(args: argparse.Namespace) -> list[dict[str, Any]]:
    rng = np.random.default_rng(args.seed)
    out: list[dict[str, Any]] = []
    lines = ("generated",) if args.quick else ("reference", "generated")
    ambients = (40.0,) if args.quick else AMBIENTS_C
    spread = SPREAD if args.spread is None else dict.fromkeys(SPREAD, args.spread)
    for draw in range(args.draws):
        factors = draw_factors(rng, spread)
        line_seed = args.seed * 1000 + draw
        for line in lines:
            for ambient in ambients:
                for strategy in args.strategies.split(","):
                    out.append(
                        {
                            "draw": draw,
                            "line": line,
                            "line_seed": line_seed,
                            "n_spans": 2 if args.quick else None,
                            "ambient_c": ambient,
                            "strategy": strategy,
                            "factors": factors,
                        }
                    )
    return out


def _stats(values: list[float]) -> tuple[float, float]:
    return float(np.max(values)), float(np.percentile(values, 95))


def learned_report(rows: list[dict[str, Any]]) -> None:
    """The learned values' errors at the end of the reference mission (optimal's runs), and
    the energy against the run that knows the true motors."""
    ref = [r for r in rows if r["strategy"] == "optimal" and r["line"] == "reference"]
    for key in ("R_th1", "R_th2"):
        errs = [abs(r[f"learned_{key}_error_{m}"]) for r in ref for m in ("front", "rear")]
        errs = [e for e in errs if np.isfinite(e)]
        if errs:
            print(
                f"learned {key} at the reference mission's end: worst {100 * max(errs):.1f} %, "
                f"p95 {100 * float(np.percentile(errs, 95)):.1f} % off the plant's "
                f"({len(errs)} motors)"
            )
    true = {
        (r["draw"], r["line"], r["ambient_c"]): r for r in rows if r["strategy"] == "optimal-true"
    }
    ratios = [
        r["energy_to_battery_wh"] / true[key]["energy_to_battery_wh"]
        for r in rows
        if r["strategy"] == "optimal"
        and (key := (r["draw"], r["line"], r["ambient_c"])) in true
        and true[key]["energy_to_battery_wh"] > 0.0
    ]
    if ratios:
        print(
            f"energy of optimal@2K / optimal knowing the true motors: worst {min(ratios):.3f}, "
            f"median {float(np.median(ratios)):.3f} ({len(ratios)} runs)"
        )


def report(rows: list[dict[str, Any]], draws: int) -> None:
    print(
        f"{'strategy':10s} {'runs':>4s} | {'worst |dT|':>10s} {'p95 |dT|':>9s} | "
        f"{'worst est':>9s} {'p95 est':>8s} {'worst >20m':>10s} | {'mismatch':>8s} {'done':>5s}"
    )
    worst: dict[str, float] = {}
    for strategy in STRATEGIES:
        mine = [r for r in rows if r["strategy"] == strategy]
        if not mine:
            continue
        dt_max, dt_p95 = _stats([r["max_abs_dt_k"] for r in mine])
        err_max, err_p95 = _stats([r["max_estimate_error_k"] for r in mine])
        late_max = max(r["max_estimate_error_after_20min_k"] for r in mine)
        flagged = sum(1 for r in mine if r["model_mismatch_events"])
        done = sum(1 for r in mine if r["completed"])
        worst[strategy] = dt_max
        label = {"optimal": "optimal@2K", "paper": "paper@8K"}.get(strategy, "true@2K")
        print(
            f"{label:10s} {len(mine):4d} | {dt_max:8.2f} K {dt_p95:7.2f} K | {err_max:7.2f} K "
            f"{err_p95:6.2f} K {late_max:8.2f} K | {flagged:8d} {done:5d}"
        )
    learned_report(rows)
    if "paper" not in worst or "optimal" not in worst:
        return
    paired = {(r["draw"], r["line"], r["ambient_c"]): r for r in rows if r["strategy"] == "paper"}
    above = [
        r
        for r in rows
        if r["strategy"] == "optimal"
        and r["max_abs_dt_k"] > paired[(r["draw"], r["line"], r["ambient_c"])]["max_abs_dt_k"]
    ]
    print(
        f"runs where optimal@2K's |dT| exceeds the paper's on the same robot and line: {len(above)}"
    )
    print(
        f"worst |dT| at a 2 K bound over {draws} mismatched robots: {worst['optimal']:.1f} K "
        f"(paper at 8 K: {worst['paper']:.1f} K)"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", type=int, default=50, help="robots drawn (default: %(default)s)")
    p.add_argument("--seed", type=int, default=22)
    p.add_argument("--workers", type=int, default=2, help="processes (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="a CI-sized run (2 draws, short lines)")
    p.add_argument(
        "--spread",
        type=float,
        default=None,
        help="every parameter's half-width instead (e.g. 0.02: robots inside ±2 %%, where "
        "model_mismatch should stay quiet)",
    )
    p.add_argument(
        "--strategies",
        default="optimal,paper",
        help="comma-separated, of optimal,paper,optimal-true (default: %(default)s)",
    )
    p.add_argument("--out", default=None, help="write every run's figures here (JSON)")
    args = p.parse_args()
    if args.quick:
        args.draws = min(args.draws, 2)
    todo = jobs(args)
    t0 = time.perf_counter()
    spread = SPREAD if args.spread is None else dict.fromkeys(SPREAD, args.spread)
    print(
        f"{args.draws} robots drawn around the datasheet (seed {args.seed}; "
        + ", ".join(f"{k} ±{spread[k]:.0%}" for k in MOTOR_FACTORS)
        + f"), {len(todo)} runs on {args.workers} workers"
    )
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(run_one, todo):
            rows.append(row)
            if len(rows) % 16 == 0:
                print(
                    f"  {len(rows)}/{len(todo)} runs, {time.perf_counter() - t0:.0f} s", flush=True
                )
    print(f"wall {time.perf_counter() - t0:.0f} s")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    report(rows, args.draws)


if __name__ == "__main__":
    main()
