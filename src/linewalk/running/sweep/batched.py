"""A chunk of scenarios on the batch engine (:mod:`linewalk.running.batch`): ``run_chunk(specs)``, the
function a Dask task runs for the sweep's ``engine = "batch"``.

    specs → missions (an invalid design: its error row, left out of the batch)
          → linewalk.running.batch.run_batch(engine="auto")  (the kernel where it covers a scenario,
            the reference simulator inside the same task where it does not, with the reason)
          → each BatchResult → the same rows the reference path writes (runner.ScenarioRows)

The rows are those of :mod:`linewalk.running.sweep.runner` field by field (tests/running/test_sweep_batch.py
compares them on the same scenarios), plus ``engine_used`` ("kernel" or "reference") and
``engine_reason`` (why the reference ran it). Two fields the kernel does not keep are rebuilt
from what it does: ``distance_m`` is the position of the run's ending event and a span was
``reached`` when it has a peak temperature.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from typing import Any

from linewalk.core.mission import Mission
from linewalk.core.params.mission import STRATEGIES
from linewalk.core.vocabulary import EventKind
from linewalk.running.batch import BatchResult, Scenario, run_batch
from linewalk.running.sim.result import ENDINGS
from linewalk.running.sweep.rows import ScenarioRows, error_rows, identity, thermal_stop_time_s
from linewalk.running.sweep.scenarios import ScenarioSpec, build_mission

#: the engine's name in a sweep file
BATCH_ENGINE = "batch"


def _numba_threads(threads: int | None) -> None:
    """Give the kernel's parallel loop ``threads`` threads in this (worker) thread."""
    if threads is None:
        return
    try:
        import numba
    except ImportError:  # no kernel: the batch runs every scenario on the reference
        return
    most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(threads, most)))


def run_chunk(specs: Sequence[ScenarioSpec], threads: int | None = 1) -> list[ScenarioRows]:
    """The rows of every spec, in their order; a scenario that fails is its error row (never
    raises for one scenario). ``threads``: numba threads for the kernel in this task (None:
    numba's own setting)."""
    _numba_threads(threads)
    start, cpu = time.perf_counter(), time.process_time()
    out: list[ScenarioRows | None] = [None] * len(specs)
    missions: dict[int, Mission] = {}
    for i, spec in enumerate(specs):
        try:
            if spec.strategy not in STRATEGIES:
                raise ValueError(
                    f"strategy {spec.strategy!r}: expected one of {', '.join(STRATEGIES)}"
                )
            missions[i] = build_mission(spec)
        except Exception as error:  # an invalid design is a row, not a failed chunk
            out[i] = error_rows(spec, error, 0.0, "scenario")
    order = sorted(missions)
    scenarios = [
        Scenario(
            missions[i],
            strategy=specs[i].strategy,
            ambient_c=specs[i].ambient_c,
            name=specs[i].scenario_id,
        )
        for i in order
    ]
    traces = any(specs[i].traces for i in order)
    results = run_batch(scenarios, engine="auto", traces=traces) if scenarios else []
    # the chunk's time shared out by simulated time (the kernel advances its scenarios together)
    wall, used = time.perf_counter() - start, time.process_time() - cpu
    weight = [max(r.summary.get("mission_time_s", 0.0), 1.0) if r.ok else 1.0 for r in results]
    total = math.fsum(weight) or 1.0
    for i, result, w in zip(order, results, weight, strict=True):
        spec = specs[i]
        try:
            rows = batch_rows(spec, missions[i], result)
        except Exception as error:  # a result that cannot be read is that scenario's row
            rows = error_rows(spec, error, 0.0, "scenario")
        rows.scenario["wall_time_s"] = wall * w / total
        if rows.scenario["status"] == "ok":
            rows.scenario["cpu_time_s"] = used * w / total
        out[i] = rows
    return [r for r in out if r is not None]


def _failed(spec: ScenarioSpec, result: BatchResult) -> ScenarioRows:
    row = {
        **identity(spec),
        "status": "error",
        "error": result.error,
        "error_kind": "scenario",
        "engine_used": result.engine,
        "engine_reason": result.reference_reason,
    }
    return ScenarioRows(row, [], [], None)


def batch_rows(spec: ScenarioSpec, mission: Mission, result: BatchResult) -> ScenarioRows:
    """A BatchResult as the rows :func:`linewalk.running.sweep.runner.run_scenario` writes."""
    if not result.ok:
        return _failed(spec, result)
    summary = dict(result.summary)
    events = summary.pop("events")
    counts = summary.pop("event_counts")
    end = summary.pop("end")
    for key in ("mission", "strategy", "ambient_temperature_c"):
        summary.pop(key)
    towers = list(mission.line.tower_arc_positions_m)
    endings = [e for e in events if e["kind"] in ENDINGS]
    last = endings[-1] if endings else (events[-1] if events else None)
    row = {
        **identity(spec),
        "status": "ok",
        "error": "",
        "error_kind": "",
        "end": end,
        "spans": len(result.spans),
        "line_length_m": float(towers[-1]),
        "distance_m": float(last["position_m"]) if last is not None else math.nan,
        **summary,
        "event_counts": json.dumps(counts, sort_keys=True),
        "engine_used": result.engine,
        "engine_reason": result.reference_reason,
    }
    end_s = float(summary["mission_time_s"])
    stops = [(e["time_s"], e["span"]) for e in events if e["kind"] == EventKind.THERMAL_STOP]
    resume_times = [e["time_s"] for e in events if e["kind"] == EventKind.THERMAL_RESUME]
    spans = [
        _span_row(spec, towers, thermal_stop_time_s(stops, resume_times, end_s, s["span"]), i, s)
        for i, s in enumerate(result.spans)
    ]
    event_rows = [
        {
            "scenario_id": spec.scenario_id,
            "strategy": spec.strategy,
            "kind": e["kind"],
            "time_s": e["time_s"],
            "position_m": e["position_m"],
            "line_position_m": spec.section_start_m + e["position_m"],
            "span": e["span"],
            "detail": e["detail"],
        }
        for e in events
    ]
    trace = None
    if spec.traces and result.signals is not None:
        trace = {name: list(map(float, values)) for name, values in result.signals.items()}
    return ScenarioRows(row, spans, event_rows, trace)


def _span_row(
    spec: ScenarioSpec,
    towers: list[float],
    stop_s: float,
    i: int,
    s: dict[str, Any],
) -> dict[str, Any]:
    name = s["span"]
    return {
        "scenario_id": spec.scenario_id,
        "strategy": spec.strategy,
        "span_index": i,
        "span": name,
        "start_m": spec.section_start_m + towers[i],
        "length_m": towers[i + 1] - towers[i],
        "reached": not math.isnan(s["peak_winding_temperature_front_c"]),
        "time_in_span_s": s["time_in_span_s"],
        "max_abs_winding_temperature_difference_k": s["max_abs_winding_temperature_difference_k"],
        "energy_to_battery_wh": s["recovered_to_battery_wh"],
        "battery_charge_drawn_wh": s["battery_discharged_wh"],
        "energy_dissipated_brake_resistor_wh": s["brake_resistor_wh"],
        "thermal_stop_count": s["thermal_stop_count"],
        "thermal_stop_time_s": stop_s,
    }
