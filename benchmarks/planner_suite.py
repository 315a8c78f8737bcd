"""The online planner on lines it has never seen (issue 11): generated lines at the inspection
speed, no descent-speed choice, and a controller whose thermal model is off by ±20 %.

    PYTHONPATH=src python benchmarks/planner_suite.py [--lines 30] [--seed 0] [--workers 2]
        [--max-slope-deg 12] [--out planner_suite.json] [--no-model-error]
        [--planner interval|qp|nlp]

Generated lines (``linewalk.core.line.generate``, line ``i`` from seed ``seed + i``): 3-8 spans of
100-1,200 m with tower slopes up to ``--max-slope-deg`` (on the ledger's catenary,
``line_model = "unloaded"``), the default robot at its 0.3 m/s
inspection speed, ambient 0, 25 or 40 °C by ``i mod 3``. Per line: the paper's strategy (8 K),
``optimal`` at 2 K and 8 K, and the offline optimum (the whole-mission NLP on a 20 m grid) at
2 K and 8 K replayed in the same plant, certified (resolved with the bound tightened where the
replay exceeded it: ``control_suite.certified_replay``). A line whose check before departure lists a
stretch no strategy can do is reported and left out of the targets.

Model error: ``optimal`` at 2 K with the controller's thermal resistances and capacities ×0.8
and ×1.2 (``Mission.drivetrain(thermal_scale=...)``) against the nominal plant, on the
benchmark's reference and long-descent missions with the heavy robot at 40 °C, the light
robot's reference at 25 °C, and the first generated lines.

Targets (issue 11), checked per row and printed as misses:
- 2 K bound: max |ΔT| ≤ max(2.0 K, the offline optimum's replay + 0.1 K); energy ≥ 97 % of the
  replay's; 0 limit violations (the control suite's counts);
- 8 K: energy ≥ the paper's − 0.5 %, thermal-stop time no more than the paper's;
- model error: max |ΔT| ≤ 2.2 K;
- compute on the control thread: p99 ≤ 2 ms, max ≤ 20 ms per step; plan solves median ≤ 50 ms,
  p99 ≤ 500 ms (``plan_times_s`` where the controller records its solves; else the step
  times are all there is and the solve columns are empty).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.core.mission import generated_mission

sys.path.insert(0, str(Path(__file__).resolve().parent))

from control_suite import certified_replay, limit_checks, load

from linewalk.control.assemble import build_estimator
from linewalk.control.closed_loop import frozen_heap  # as the robot runtime runs a mission
from linewalk.control.optimal import build_optimal_controller
from linewalk.core.line import generate as gen
from linewalk.core.mission import Mission
from linewalk.core.params import presets
from linewalk.running.planning.check import check_mission
from linewalk.running.sim.simulator import simulate

OFFLINE_GRID_M = 20.0
AMBIENTS_C = (0.0, 25.0, 40.0)
SPAN_RANGE = (3, 8)
BOUND_K, LOOSE_BOUND_K = 2.0, 8.0
MODEL_ERROR_SCALES = (0.8, 1.2)
MODEL_ERROR_MISSIONS = (
    ("reference", "heavy", 40.0),
    ("long-descent", "heavy", 40.0),
    ("reference", "light", 25.0),
)
MODEL_ERROR_GENERATED = 3  # the first generated lines too
#: the ``optimal`` rows' planner (``--planner``; None: the mission's ``[optimal]`` setting),
#: set in every worker by the pool's initializer
PLANNER: str | None = None


def _set_planner(planner: str | None) -> None:
    global PLANNER
    PLANNER = planner


def optimal_params(mission: Mission) -> Any:
    """The mission's ``[optimal]`` settings with ``--planner``'s planner."""
    params = mission.config.optimal
    return params if PLANNER is None else params.model_copy(update={"planner": PLANNER})


def generated(seed: int, max_slope_deg: float) -> tuple[Mission, float]:
    rng = np.random.default_rng(seed)
    spans = gen.random_spans(
        rng, int(rng.integers(SPAN_RANGE[0], SPAN_RANGE[1] + 1)), max_slope_deg
    )
    ambient = AMBIENTS_C[seed % len(AMBIENTS_C)]
    robot = presets.load("robot", "default")
    # on the ledger's catenary, as the control suite's missions: the planner's yardstick is kept
    # apart from the line model (issue 15's loaded wire is compared in benchmarks/loaded_missions.py)
    name = f"generated seed {seed}"
    return generated_mission(spans, robot, ambient, "paper", name, "unloaded"), ambient


def _compute(controller: Any) -> dict[str, float | None]:
    steps = np.asarray(controller.compute_times_s) * 1e3
    plans = np.asarray(getattr(controller, "plan_times_s", []) or []) * 1e3
    out: dict[str, float | None] = {
        "step_p99_ms": float(np.percentile(steps, 99)),
        "step_max_ms": float(steps.max()),
        "plan_median_ms": None,
        "plan_p99_ms": None,
        "plan_count": int(plans.size),
    }
    if plans.size:
        out["plan_median_ms"] = float(np.median(plans))
        out["plan_p99_ms"] = float(np.percentile(plans, 99))
    return out


def _measure(result: Any, mission: Mission, ambient: float) -> dict[str, Any]:
    su = result.summary()
    limits = limit_checks(result, mission, ambient)
    return {
        "max_abs_dt_k": su["max_abs_winding_temperature_difference_k"],
        "energy_wh": su["energy_to_battery_wh"],
        "stop_s": su["thermal_stop_time_s"],
        "violations": limits.pop("limit_violation_count"),
        "limits": limits,
        "fallbacks": len(result.events_of("planner_fallback")),
        "completed": su["completed"],
    }


def case(job: tuple[Any, ...], max_slope_deg: float) -> tuple[str, Mission, float]:
    """(name, mission, ambient) of a job: ("generated", seed) or ("suite", mission, robot, °C)
    (built in the worker: jobs are small to send)."""
    if job[0] == "generated":
        mission, ambient = generated(job[1], max_slope_deg)
        return f"generated seed {job[1]}", mission, ambient
    _, mission_key, robot_key, ambient = job
    return f"{mission_key} {robot_key}", load(mission_key, robot_key), ambient


def run_line(job: tuple[Any, ...]) -> dict[str, Any]:
    """Every strategy on one line: the offline optima first (the replay is the yardstick)."""
    name, mission, ambient = case(job[:-1], job[-1])
    start = time.perf_counter()
    check = check_mission(mission, ambient_c=ambient, strategy="paper", simulate_run=False)
    beyond = [
        f"{st.start_m:.0f} m ({st.span}): {st.reason}"
        for st in check.of_kind("cannot_proceed")
        if st.reached
    ]
    out: dict[str, Any] = {
        "line": name,
        "ambient_c": ambient,
        "beyond_robot": beyond,
        "length_m": mission.line.total_arc_length_m,
    }
    for bound in (BOUND_K, LOOSE_BOUND_K):
        res, replay = certified_replay(mission, ambient, bound, OFFLINE_GRID_M)
        out[f"offline@{bound:g}K"] = {
            **_measure(replay, mission, ambient),
            "solve_s": res.solve_time_s,
            "status": res.solver_status,
            "certification": res.certification(),
        }
        ctrl = build_optimal_controller(
            mission, mission.drivetrain(), ambient, bound_k=bound, params=optimal_params(mission)
        )
        with frozen_heap():
            run = simulate(mission, "optimal", ambient_c=ambient, controller=ctrl)
        out[f"optimal@{bound:g}K"] = {**_measure(run, mission, ambient), **_compute(ctrl)}
    paper = simulate(mission, "paper", ambient_c=ambient)
    out["paper"] = _measure(paper, mission, ambient)
    out["wall_s"] = time.perf_counter() - start
    return out


def run_model_error(job: tuple[Any, ...]) -> dict[str, Any]:
    *what, max_slope, scale = job
    name, mission, ambient = case(tuple(what), max_slope)
    # the controller's whole model is off: its plans and the observer its plans start from
    model = mission.drivetrain(thermal_scale=scale)
    ctrl = build_optimal_controller(
        mission, model, ambient, bound_k=BOUND_K, params=optimal_params(mission)
    )
    observer = build_estimator("observer", model)
    with frozen_heap():
        run = simulate(mission, "optimal", ambient_c=ambient, controller=ctrl, estimator=observer)
    return {
        "line": name,
        "ambient_c": ambient,
        "thermal_scale": scale,
        **_measure(run, mission, ambient),
        **_compute(ctrl),
    }


def line_misses(r: dict[str, Any]) -> list[str]:
    if r["beyond_robot"]:
        return []
    key = f"{r['line']} {r['ambient_c']:g} °C"
    tight, loose = r[f"optimal@{BOUND_K:g}K"], r[f"optimal@{LOOSE_BOUND_K:g}K"]
    replay, paper = r[f"offline@{BOUND_K:g}K"], r["paper"]
    misses = []
    allowed = max(BOUND_K, replay["max_abs_dt_k"] + 0.1)
    if tight["max_abs_dt_k"] > allowed + 1e-9:
        misses.append(f"{key} optimal@2K: |dT| max {tight['max_abs_dt_k']:.2f} K > {allowed:.2f} K")
    if replay["energy_wh"] > 0 and tight["energy_wh"] < 0.97 * replay["energy_wh"]:
        misses.append(
            f"{key} optimal@2K: {tight['energy_wh']:.3f} Wh = "
            f"{100 * tight['energy_wh'] / replay['energy_wh']:.1f} % of the replay's"
        )
    for label, row in (("optimal@2K", tight), ("optimal@8K", loose)):
        if row["violations"]:
            misses.append(f"{key} {label}: {row['violations']} limit violations {row['limits']}")
    if loose["energy_wh"] < paper["energy_wh"] - 0.005 * abs(paper["energy_wh"]):
        misses.append(
            f"{key} optimal@8K: {loose['energy_wh']:.3f} Wh < paper "
            f"{paper['energy_wh']:.3f} Wh - 0.5 %"
        )
    if loose["stop_s"] > paper["stop_s"] + 1e-9:
        misses.append(
            f"{key} optimal@8K: thermal stops {loose['stop_s']:.0f} s > paper "
            f"{paper['stop_s']:.0f} s"
        )
    return misses


def compute_misses(name: str, c: dict[str, Any]) -> list[str]:
    misses = []
    if c["step_p99_ms"] > 2.0 or c["step_max_ms"] > 20.0:
        misses.append(
            f"{name}: control step p99 {c['step_p99_ms']:.2f} ms, max "
            f"{c['step_max_ms']:.1f} ms (targets 2 / 20 ms)"
        )
    if c["plan_median_ms"] is not None and (c["plan_median_ms"] > 50.0 or c["plan_p99_ms"] > 500.0):
        misses.append(
            f"{name}: plan solve median {c['plan_median_ms']:.1f} ms, p99 "
            f"{c['plan_p99_ms']:.1f} ms (targets 50 / 500 ms)"
        )
    return misses


def _fmt(v: float | None, spec: str) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def table(rows: list[dict[str, Any]]) -> str:
    head = (
        f"{'line':<22}{'amb':>4}{'km':>6} {'paper':>13} {'opt@2K':>13} {'replay@2K':>13} "
        f"{'share':>6} {'opt@8K':>13} {'step p99/max ms':>16} {'plan med/p99 ms':>16}"
    )
    out = [head, "-" * len(head)]
    for r in rows:
        cells = []
        for k in ("paper", "optimal@2K", "offline@2K"):
            cells.append(f"{r[k]['max_abs_dt_k']:5.2f}K {r[k]['energy_wh']:6.3f}")
        replay = r["offline@2K"]["energy_wh"]
        share = r["optimal@2K"]["energy_wh"] / replay if replay > 0 else math.nan
        c = r["optimal@2K"]
        out.append(
            f"{r['line']:<22}{r['ambient_c']:>4.0f}{r['length_m'] / 1e3:>6.2f} {cells[0]:>13} "
            f"{cells[1]:>13} {cells[2]:>13} {_fmt(100 * share, '5.1f'):>5}% "
            f"{r['optimal@8K']['max_abs_dt_k']:5.2f}K {r['optimal@8K']['energy_wh']:6.3f} "
            f"{c['step_p99_ms']:>7.2f}/{c['step_max_ms']:<7.1f} "
            f"{_fmt(c['plan_median_ms'], '.1f'):>7}/{_fmt(c['plan_p99_ms'], '<7.1f')}"
            + ("  beyond the robot" if r["beyond_robot"] else "")
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--max-slope-deg", type=float, default=12.0)
    parser.add_argument("--no-model-error", action="store_true")
    parser.add_argument("--out", default="planner_suite.json")
    parser.add_argument("--planner", choices=("interval", "qp", "nlp"), default=None)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    slope = args.max_slope_deg
    lines = [("generated", args.seed + i, slope) for i in range(args.lines)]
    errors = []
    if not args.no_model_error:
        named = [("suite", m, r, a) for m, r, a in MODEL_ERROR_MISSIONS]
        generated_first = [("generated", args.seed + i) for i in range(MODEL_ERROR_GENERATED)]
        errors = [
            (*what, slope, s) for what in [*named, *generated_first] for s in MODEL_ERROR_SCALES
        ]
    with multiprocessing.Pool(args.workers, _set_planner, (args.planner,)) as pool:
        line_rows = pool.map(run_line, lines, chunksize=1)
        error_rows = pool.map(run_model_error, errors, chunksize=1)
    elapsed = time.perf_counter() - start
    print(table(line_rows))
    misses = [m for r in line_rows for m in line_misses(r)]
    for r in line_rows:
        if not r["beyond_robot"]:
            misses += compute_misses(f"{r['line']} optimal@2K", r["optimal@2K"])
            misses += compute_misses(f"{r['line']} optimal@8K", r["optimal@8K"])
    if error_rows:
        print("\nthermal model error (controller's R_th and C ×scale, nominal plant), optimal@2K:")
        for r in error_rows:
            print(
                f"  {r['line']:<24}{r['ambient_c']:>4.0f} °C ×{r['thermal_scale']:.1f}: "
                f"|dT| max {r['max_abs_dt_k']:.2f} K, {r['energy_wh']:.3f} Wh, "
                f"violations {r['violations']}, fallbacks {r['fallbacks']}"
            )
            if r["max_abs_dt_k"] > 2.2:
                misses.append(
                    f"{r['line']} ×{r['thermal_scale']:.1f}: |dT| max "
                    f"{r['max_abs_dt_k']:.2f} K > 2.2 K"
                )
    beyond = [r for r in line_rows if r["beyond_robot"]]
    for r in beyond:
        print(f"beyond the robot (no target): {r['line']}: {r['beyond_robot'][0]}")
    counted = len(line_rows) - len(beyond)
    print(
        f"\n{counted} generated lines counted ({len(beyond)} beyond the robot), "
        f"{len(error_rows)} model-error rows; wall time {elapsed:.0f} s on {args.workers} "
        f"worker(s)"
    )
    print(f"targets: {'all met' if not misses else f'{len(misses)} missed'}")
    for miss in misses:
        print("  -", miss)
    Path(args.out).write_text(
        json.dumps(
            {
                "lines": line_rows,
                "model_error": error_rows,
                "misses": misses,
                "wall_time_s": elapsed,
                "planner": args.planner,
            },
            indent=1,
        )
    )
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
