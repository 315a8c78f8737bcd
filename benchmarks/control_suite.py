"""Control benchmark (issue 4): missions × ambient × robot × strategy, one table and one JSON.

    PYTHONPATH=src python benchmarks/control_suite.py [--out control_suite.json] [--workers 2]
        [--missions reference,flat] [--ambients-c 0,25,40] [--robots light,heavy]

Strategies: baseline, paper (its 8 K → 6 K rule), optimal at 2 K and 8 K, offline-optimum at
2 K and 8 K (the whole-mission NLP, its front-current schedule replayed in the same simulator,
so every row is measured by the same plant). ``share_of_offline_optimum`` divides a row's
measured energy by the measured energy of the offline-optimum replay for the same bound
(baseline and paper: the 8 K replay, the paper's own threshold);
``share_of_offline_model_optimum`` by the NLP's own (model) figure instead. The replay is
certified (issue 24): resolved with the bound tightened where it exceeded the bound, until it
holds it within 0.02 K (``offline_certification``: its |ΔT|, resolves, the gap to the NLP's
own untightened optimum); the model figure is that untightened NLP's.

Limit violations counted per row (``limit_violation_count``): the simulator's
winding_limit_exceeded, encoder_limit_exceeded, thermal_runaway and overspeed events, plus
rising edges of a braking-mode channel RMS current above its derated rated current (+1 %) and
of a braking wheel force above μ·N (adhesion, the robot's μ). Capacity
shortfalls (the drives cannot hold the speed) and ``bound_infeasible`` signals are counted
separately: they are physics, reported, not violations.

A mission × robot that no strategy can do (the check before departure,
``linewalk.running.planning.check``, lists a ``cannot_proceed`` stretch: a descent no braking means
holds, or a climb beyond the servo amplifiers; the supervisor halts the robot before it) is
listed with its stretches and left out of the target check; its rows stay in the table and
the JSON (``beyond_robot``). Braking-mode currents above the derated rating count as a
violation only where the supervisor did not lift the rating (its ``above_rating`` escalation).

The missions let the allocator (and the offline optimum) descend at up to 0.5 m/s where the
channels run short of spare capacity (``[optimal] max_descent_speed_m_per_s``); the
``optimal@2K fixed-v`` rows run it at the robot's 0.3 m/s throughout and are checked against
the bound and the limits only (printed, not a target).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import time
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.control.braking import BrakingModel
from linewalk.control.optimal import AllocatorParams, build_optimal_controller
from linewalk.control.optimal.offline import build_offline_controller, offline_optimum
from linewalk.control.optimal.offline_result import OfflineResult
from linewalk.core.mission import Mission, mission_from_dict
from linewalk.core.models.gearhead import braking_force_n
from linewalk.core.models.robot import normal_loads_n
from linewalk.core.params import presets
from linewalk.core.units import GRAVITY_M_PER_S2
from linewalk.running.planning.check import check_mission
from linewalk.running.sim.certify import certified_offline
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

HERE = Path(__file__).resolve().parent
MISSIONS = HERE / "missions"
MISSION_FILES = {
    "reference": "reference.toml",
    "mountain": "mountain.toml",
    "long-descent": "long-descent.toml",
    "flat": "flat.toml",
}
ROBOTS = {"light": "robot-light.toml", "heavy": "robot-heavy.toml"}
AMBIENTS_C = (0.0, 25.0, 40.0)
OFFLINE_GRID_M = 20.0  # coarser than the 10 m default to keep the suite within ~10 min
ROW_STRATEGIES = (
    ("baseline", None),
    ("paper", 8.0),
    ("optimal", 2.0),
    ("optimal", 8.0),
    ("offline-optimum", 2.0),
    ("offline-optimum", 8.0),
)
#: the allocator once more at 2 K without the descent-speed choice the missions configure (the
#: robot's inspection speed throughout): what the speed choice buys, shown, not targeted
FIXED_SPEED_ROW = ("optimal", 2.0)


def load(mission_key: str, robot_key: str) -> Mission:
    path = MISSIONS / MISSION_FILES[mission_key]
    data = presets.read_toml(path)
    data["robot"] = ROBOTS[robot_key]
    return mission_from_dict(data, path.parent, str(path))


def _edges(flags: np.ndarray) -> int:
    f = flags.astype(bool)
    return int(np.count_nonzero(f[1:] & ~f[:-1]) + (1 if f.size and f[0] else 0))


def limit_checks(result: SimulationResult, mission: Mission, ambient_c: float) -> dict[str, int]:
    """Counts of limit violations (rising edges) measured on the true plant signals."""
    s = result.signals
    dt = mission.drivetrain()
    robot = dt.robot
    model = BrakingModel(dt, ambient_c)
    mu = AllocatorParams().adhesion(robot)
    brake = s["mode_code"] == 0
    rated_f = s["current_rms_front_a"] > model.rated_front_a * 1.01
    rated_r = s["current_rms_rear_a"] > model.rated_rear_a * 1.01
    g = dt.gearhead
    fps = g.ratio / (g.back_driving_efficiency * robot.wheel_radius_m)
    moving = s["speed_m_per_s"] > 0.0
    f1, f2 = (
        braking_force_n(
            s[current], fps, unit.friction_torque_n_m * moving, unit.torque_constant_n_m_per_a
        )
        for current, unit in (("current_front_a", dt.front), ("current_rear_a", dt.rear))
    )
    slope = np.radians(s["slope_angle_deg"])
    weight = robot.mass_kg * GRAVITY_M_PER_S2
    rolling = robot.rolling_resistance_coefficient * weight * np.cos(slope)
    nf, nr = np.vectorize(normal_loads_n)(
        robot.mass_kg,
        slope,
        -(f1 + f2) - rolling,
        robot.wheelbase_m,
        robot.centre_of_mass_below_wire_m,
    )
    adhesion = brake & ((f1 > mu * nf * 1.01) | (f2 > mu * nr * 1.01))
    events = {
        k: len(result.events_of(k))
        for k in (
            "winding_limit_exceeded",
            "encoder_limit_exceeded",
            "thermal_runaway",
            "overspeed",
        )
    }
    # the supervisor may lift the continuous rating (its above_rating escalation, where the
    # winding and encoder temperatures are the limits): counted only where it did not
    lifted = s["escalation_code"] > 0
    out = {
        **events,
        "rated_current_exceeded": _edges(brake & ~lifted & (rated_f | rated_r)),
        "adhesion_exceeded": _edges(adhesion),
    }
    out["limit_violation_count"] = sum(out.values())
    return out


def row(
    mission_key: str,
    ambient: float,
    robot_key: str,
    strategy: str,
    bound: float | None,
    result: SimulationResult,
    mission: Mission,
    offline_wh: dict[float, float],
    replay_wh: dict[float, float],
    compute_ms: tuple[float, float, float] | None,
) -> dict[str, Any]:
    su = result.summary()
    diff = result.signals["winding_temperature_difference_k"]
    binding = result.signals["binding"]
    infeasible = np.array([b.startswith("bound_infeasible") for b in binding])
    ref_bound = bound if bound is not None else 8.0
    ref = replay_wh.get(ref_bound, math.nan)
    limits = limit_checks(result, mission, ambient)
    out: dict[str, Any] = {
        "mission": mission_key,
        "ambient_c": ambient,
        "robot": robot_key,
        "strategy": strategy,
        "temperature_difference_bound_k": bound,
        "limit_violation_count": limits.pop("limit_violation_count"),
        "limit_violations": limits,
        "max_abs_winding_temperature_difference_k": su["max_abs_winding_temperature_difference_k"],
        "final_abs_winding_temperature_difference_k": su[
            "final_abs_winding_temperature_difference_k"
        ],
        "time_above_bound_s": (
            float(np.count_nonzero(np.abs(diff) > bound) * su["step_s"])
            if bound is not None
            else None
        ),
        "peak_winding_temperature_front_c": su["peak_winding_temperature_front_c"],
        "peak_winding_temperature_rear_c": su["peak_winding_temperature_rear_c"],
        "peak_housing_temperature_front_c": su["peak_housing_temperature_front_c"],
        "peak_housing_temperature_rear_c": su["peak_housing_temperature_rear_c"],
        "energy_to_battery_wh": su["energy_to_battery_wh"],
        "share_of_offline_optimum": su["energy_to_battery_wh"] / ref if ref > 0 else None,
        "offline_optimum_reference_bound_k": ref_bound,
        "offline_optimum_model_energy_wh": offline_wh.get(ref_bound),
        # the same share against the NLP's own figure (its model, not replayed in the plant)
        "share_of_offline_model_optimum": (
            su["energy_to_battery_wh"] / offline_wh[ref_bound]
            if offline_wh.get(ref_bound, 0.0) > 0
            else None
        ),
        "thermal_stop_count": su["thermal_stop_count"],
        "thermal_stop_time_s": su["thermal_stop_time_s"],
        "mission_time_s": su["mission_time_s"],
        "completed": su["completed"],
        "braking_capacity_shortfall_count": len(result.events_of("braking_capacity_shortfall")),
        "drive_capacity_shortfall_count": len(result.events_of("drive_capacity_shortfall")),
        "bound_infeasible_event_count": _edges(infeasible),
        "bound_infeasible_locations_m": [
            round(float(p), 1)
            for p in result.signals["position_m"][1:][infeasible[1:] & ~infeasible[:-1]]
        ][:20],
    }
    if compute_ms is not None:
        (
            out["compute_per_step_median_ms"],
            out["compute_per_step_p95_ms"],
            out["compute_per_step_max_ms"],
        ) = compute_ms
    return out


def certified_replay(
    mission: Mission, ambient: float, bound: float, grid_m: float
) -> tuple[OfflineResult, SimulationResult]:
    """The offline optimum at ``bound`` on ``grid_m``, certified by its replay in the plant
    (:func:`linewalk.running.sim.certify.certified_offline`: resolved with the bound tightened
    where the replay exceeds it), and that replay."""

    def solve(nodes: tuple[np.ndarray, np.ndarray] | None) -> OfflineResult:
        return offline_optimum(mission, ambient, bound, grid_m, node_bound_k=nodes)

    def replay(res: OfflineResult) -> SimulationResult:
        ctrl = build_offline_controller(mission, mission.drivetrain(), ambient, bound, result=res)
        return simulate(mission, "offline-optimum", ambient_c=ambient, controller=ctrl)

    return certified_offline(solve, replay)


def run_case(case: tuple[str, float, str]) -> list[dict[str, Any]]:
    mission_key, ambient, robot_key = case
    mission = load(mission_key, robot_key)
    rows: list[dict[str, Any]] = []
    offline = {}
    offline_wh = {}
    solve_s = {}
    replays = {}
    for bound in (2.0, 8.0):
        res, replays[bound] = certified_replay(mission, ambient, bound, OFFLINE_GRID_M)
        offline[bound] = res
        offline_wh[bound] = res.model_optimum_wh or res.energy_to_battery_wh  # untightened
        solve_s[bound] = res.solve_time_s
    results: dict[tuple[str, float | None, bool], tuple[SimulationResult, Any]] = {}
    fixed = mission.config.optimal.model_copy(update={"max_descent_speed_m_per_s": None})
    for strategy, bound, speed_choice in (
        *((s, b, True) for s, b in ROW_STRATEGIES),
        (*FIXED_SPEED_ROW, False),
    ):
        drivetrain = mission.drivetrain()
        controller: Any = None
        if strategy == "optimal":
            controller = build_optimal_controller(
                mission, drivetrain, ambient, bound_k=bound, params=None if speed_choice else fixed
            )
        elif strategy == "offline-optimum":
            assert bound is not None  # the certified plan's replay, run by the certification
            results[(strategy, bound, speed_choice)] = (replays[bound], None)
            continue
        result = simulate(mission, strategy, ambient_c=ambient, controller=controller)
        results[(strategy, bound, speed_choice)] = (result, controller)
    replay_wh = {
        b: results[("offline-optimum", b, True)][0].summary()["energy_to_battery_wh"]
        for b in (2.0, 8.0)
    }
    # what no strategy can do here: the check before departure's cannot_proceed stretches
    check = check_mission(mission, ambient_c=ambient, strategy="paper", simulate_run=False)
    beyond = [
        f"{st.start_m:.0f} m ({st.span}): {st.reason}"
        for st in check.of_kind("cannot_proceed")
        if st.reached
    ]
    for (strategy, bound, speed_choice), (result, controller) in results.items():
        compute = None
        if strategy == "optimal":
            times = np.asarray(controller.compute_times_s) * 1e3
            compute = (float(np.median(times)), float(np.percentile(times, 95)), float(times.max()))
        r = row(
            mission_key,
            ambient,
            robot_key,
            strategy,
            bound,
            result,
            mission,
            offline_wh,
            replay_wh,
            compute,
        )
        r["beyond_robot"] = beyond
        r["max_descent_speed_m_per_s"] = (
            mission.config.optimal.max_descent_speed_m_per_s
            if speed_choice and strategy in ("optimal", "offline-optimum")
            else None
        )
        if strategy == "offline-optimum":
            r["offline_solver_status"] = offline[bound].solver_status
            r["offline_solve_time_s"] = solve_s[bound]
            r["offline_model_max_abs_difference_k"] = offline[
                bound
            ].max_abs_winding_temperature_difference_k
            r["offline_model_bound_slack_max_k"] = float(np.max(offline[bound].bound_slack_k))
            r["offline_model_thermal_limit_slack_max_k"] = float(
                np.max(offline[bound].thermal_limit_slack_k)
            )
            r["offline_certification"] = offline[bound].certification()
        rows.append(r)
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (
        f"{'mission':<13}{'amb':>4} {'robot':<6}{'strategy':<17}{'Tw1max':>7}{'Tw2max':>7}"
        f"{'|dT|max':>8}{'|dT|end':>8}{'E_Wh':>7}{'share':>7}{'stops':>6}{'stop_s':>7}"
        f"{'time_s':>8}{'viol':>5}{'infeas':>7}{'short':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        name = r["strategy"] + (
            f"@{r['temperature_difference_bound_k']:g}K"
            if r["strategy"] in ("optimal", "offline-optimum")
            else ""
        )
        if r["strategy"] == "optimal" and r["max_descent_speed_m_per_s"] is None:
            name += " fixed-v"
        share = r["share_of_offline_optimum"]
        lines.append(
            f"{r['mission']:<13}{r['ambient_c']:>4.0f} {r['robot']:<6}{name:<17}"
            f"{r['peak_winding_temperature_front_c']:>7.1f}{r['peak_winding_temperature_rear_c']:>7.1f}"
            f"{r['max_abs_winding_temperature_difference_k']:>8.2f}{r['final_abs_winding_temperature_difference_k']:>8.2f}"
            f"{r['energy_to_battery_wh']:>7.3f}{(share * 100 if share else float('nan')):>6.1f}%"
            f"{r['thermal_stop_count']:>6d}{r['thermal_stop_time_s']:>7.0f}{r['mission_time_s']:>8.0f}"
            f"{r['limit_violation_count']:>5d}{r['bound_infeasible_event_count']:>7d}"
            f"{r['braking_capacity_shortfall_count'] + r['drive_capacity_shortfall_count']:>6d}"
        )
    return "\n".join(lines)


def targets(rows: list[dict[str, Any]], speed_choice: bool = True) -> list[str]:
    """The issue's targets, checked row by row; returns the misses (empty: all met).
    ``speed_choice``: check the allocator rows with the missions' descent-speed choice (the
    configured strategy), or the fixed-speed rows (2 K only)."""
    misses = []
    by = {
        (
            r["mission"],
            r["ambient_c"],
            r["robot"],
            r["strategy"],
            r["temperature_difference_bound_k"],
        ): r
        for r in rows
    }
    for r in rows:
        if (
            r["strategy"] != "optimal"
            or (r["max_descent_speed_m_per_s"] is not None) != speed_choice
        ):
            continue
        if r["beyond_robot"]:  # no strategy can do it: reported by beyond_robot(), not a target
            continue
        key = (
            f"{r['mission']} {r['ambient_c']:g} °C {r['robot']} optimal@{r['temperature_difference_bound_k']:g}K"
            + ("" if speed_choice else " fixed-v")
        )
        if r["limit_violation_count"]:
            misses.append(
                f"{key}: {r['limit_violation_count']} limit violations {r['limit_violations']}"
            )
        if r["temperature_difference_bound_k"] == 2.0:
            if r["max_abs_winding_temperature_difference_k"] > 2.0:
                misses.append(
                    f"{key}: |dT| max {r['max_abs_winding_temperature_difference_k']:.2f} K "
                    f"({r['bound_infeasible_event_count']} bound_infeasible events)"
                )
            # (the fixed-speed rows are not measured against an optimum of their own)
            if (
                speed_choice
                and r["share_of_offline_optimum"] is not None
                and r["share_of_offline_optimum"] < 0.95
            ):
                misses.append(
                    f"{key}: {100 * r['share_of_offline_optimum']:.1f} % of the offline optimum"
                )
        else:
            paper = by[(r["mission"], r["ambient_c"], r["robot"], "paper", 8.0)]
            if r["energy_to_battery_wh"] < 0.995 * paper["energy_to_battery_wh"]:
                misses.append(
                    f"{key}: {r['energy_to_battery_wh']:.3f} Wh < paper {paper['energy_to_battery_wh']:.3f} Wh - 0.5 %"
                )
            if r["thermal_stop_time_s"] > paper["thermal_stop_time_s"] + 1e-9:
                misses.append(
                    f"{key}: thermal stops {r['thermal_stop_time_s']:.0f} s > paper "
                    f"{paper['thermal_stop_time_s']:.0f} s"
                )
    return misses


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="control_suite.json")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--missions", default=",".join(MISSION_FILES))
    parser.add_argument("--ambients-c", default=",".join(f"{a:g}" for a in AMBIENTS_C))
    parser.add_argument("--robots", default=",".join(ROBOTS))
    args = parser.parse_args()
    cases = [
        (m, float(a), r)
        for m in args.missions.split(",")
        for a in args.ambients_c.split(",")
        for r in args.robots.split(",")
    ]
    start = time.perf_counter()
    if args.workers > 1:
        with multiprocessing.Pool(args.workers) as pool:
            chunks = pool.map(run_case, cases, chunksize=1)
    else:
        chunks = [run_case(c) for c in cases]
    rows = [r for chunk in chunks for r in chunk]
    elapsed = time.perf_counter() - start
    print(format_table(rows))
    opt = [r for r in rows if r["strategy"] == "optimal"]
    med = [r["compute_per_step_median_ms"] for r in opt]
    p95 = [r["compute_per_step_p95_ms"] for r in opt]
    print(
        f"\nallocator compute per control step: median {np.median(med):.3f} ms (worst row "
        f"{max(med):.3f} ms), p95 up to {max(p95):.3f} ms, max {max(r['compute_per_step_max_ms'] for r in opt):.1f} ms"
    )
    beyond = sorted(
        {
            (r["mission"], r["ambient_c"], r["robot"], tuple(r["beyond_robot"]))
            for r in rows
            if r["beyond_robot"]
        }
    )
    for mission_key, ambient, robot_key, where in beyond:
        print(
            f"beyond the robot (every strategy alike; no target): {mission_key} {ambient:g} °C "
            f"{robot_key}: {len(where)} stretches, first {where[0]}"
        )
    misses = targets(rows)
    print(f"targets: {'all met' if not misses else f'{len(misses)} missed'}")
    for miss in misses:
        print("  -", miss)
    fixed_misses = targets(rows, speed_choice=False)
    print(
        f"without the descent-speed choice (optimal@2K fixed-v rows, not a target): "
        f"{len(fixed_misses)} misses"
    )
    for miss in fixed_misses:
        print("  -", miss)
    print(
        f"suite wall time {elapsed:.0f} s on {args.workers} worker(s); offline grid {OFFLINE_GRID_M:g} m"
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))
    out.with_suffix(".meta.json").write_text(
        json.dumps(
            {
                "wall_time_s": elapsed,
                "workers": args.workers,
                "offline_grid_m": OFFLINE_GRID_M,
                "fixed_speed_misses": fixed_misses,
                "target_misses": misses,
            },
            indent=1,
        )
    )
    print(f"written {out} and {out.with_suffix('.meta.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
