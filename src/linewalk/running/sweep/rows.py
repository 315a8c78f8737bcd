"""What one scenario adds to each table of a sweep's dataset: its scenario row (identity,
summary), its span rows, its event rows, or its error row; every engine writes these
(:mod:`linewalk.running.sweep.runner`, :mod:`linewalk.running.sweep.batched`)."""

from __future__ import annotations

import json
import math
import traceback
from typing import Any, NamedTuple

import numpy as np

from linewalk.core.units import joules_to_wh
from linewalk.core.vocabulary import EventKind
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sweep.scenarios import ScenarioSpec


class ScenarioRows(NamedTuple):
    """What one scenario adds to each table of the dataset."""

    scenario: dict[str, Any]
    spans: list[dict[str, Any]]
    events: list[dict[str, Any]]
    trace: dict[str, list[float]] | None


def identity(spec: ScenarioSpec) -> dict[str, Any]:
    return {
        "scenario_id": spec.scenario_id,
        "sweep": spec.sweep,
        "engine": spec.engine,
        "line": spec.line,
        "section": spec.section,
        "section_start_m": spec.section_start_m,
        "design": spec.design,
        "ambient_temperature_c": spec.ambient_c,
        "ambient_label": spec.ambient_label,
        "strategy": spec.strategy,
        **{f"param_{k}": float(v) for k, v in sorted(spec.parameters.items())},
    }


def scenario_row(spec: ScenarioSpec, result: SimulationResult) -> dict[str, Any]:
    summary = result.summary()
    counts = summary.pop("event_counts")
    for key in ("mission", "strategy", "ambient_temperature_c"):
        summary.pop(key)
    return {
        **identity(spec),
        "status": "ok",
        "error": "",
        "error_kind": "",
        "end": result.end,
        "spans": len(result.metadata["span_names"]),
        "line_length_m": float(result.metadata["tower_positions_m"][-1]),
        "distance_m": float(result["position_m"][-1]),
        **summary,
        "event_counts": json.dumps(counts, sort_keys=True),
        "engine_used": "reference",
        "engine_reason": "",
    }


def thermal_stop_time_s(
    stops: list[tuple[float, str]], resume_times_s: list[float], end_s: float, span: str
) -> float:
    """Time [s] in the thermal stops begun in ``span``: ``stops`` are (time [s], span) in
    order, the k-th resume ends the k-th stop, one still open at the end lasts to ``end_s``."""
    return math.fsum(
        (resume_times_s[k] if k < len(resume_times_s) else end_s) - t
        for k, (t, where) in enumerate(stops)
        if where == span
    )


def span_rows(spec: ScenarioSpec, result: SimulationResult) -> list[dict[str, Any]]:
    s = result.signals
    span = s["span_index"].astype(int)
    time_s = s["time_s"]
    dt = np.diff(time_s, prepend=time_s[0])
    diff = np.abs(s["winding_temperature_front_c"] - s["winding_temperature_rear_c"])
    towers = result.metadata["tower_positions_m"]
    stops = result.events_of(EventKind.THERMAL_STOP)
    stop_marks = [(e.time_s, e.span) for e in stops]
    resume_times = [e.time_s for e in result.events_of(EventKind.THERMAL_RESUME)]
    rows = []
    for i, (name, flows) in enumerate(result.audit.per_span):
        here = span == i
        stop_s = thermal_stop_time_s(stop_marks, resume_times, float(time_s[-1]), name)
        rows.append(
            {
                "scenario_id": spec.scenario_id,
                "strategy": spec.strategy,
                "span_index": i,
                "span": name,
                "start_m": spec.section_start_m + towers[i],
                "length_m": towers[i + 1] - towers[i],
                "reached": bool(here.any()),
                "time_in_span_s": float(dt[here].sum()),
                "max_abs_winding_temperature_difference_k": float(diff[here].max())
                if here.any()
                else float("nan"),
                "energy_to_battery_wh": joules_to_wh(result.audit.recovered_per_span_j[i]),
                "battery_charge_drawn_wh": joules_to_wh(flows.battery_discharged_j),
                "energy_dissipated_brake_resistor_wh": joules_to_wh(flows.brake_resistor_j),
                "thermal_stop_count": sum(e.span == name for e in stops),
                "thermal_stop_time_s": stop_s,
            }
        )
    return rows


def event_rows(spec: ScenarioSpec, result: SimulationResult) -> list[dict[str, Any]]:
    return [
        {
            "scenario_id": spec.scenario_id,
            "strategy": spec.strategy,
            "kind": str(e.kind),
            "time_s": e.time_s,
            "position_m": e.position_m,
            "line_position_m": spec.section_start_m + e.position_m,
            "span": e.span,
            "detail": e.detail,
        }
        for e in result.events
    ]


def error_rows(spec: ScenarioSpec, error: BaseException, wall_s: float, kind: str) -> ScenarioRows:
    """The one row of a scenario that failed: ``kind`` "scenario" (the run raised; a rerun
    gives the same) or "cluster" (its worker was lost; a rerun tries again)."""
    text = "".join(traceback.format_exception_only(type(error), error)).strip()
    row = {
        **identity(spec),
        "status": "error",
        "error": text,
        "error_kind": kind,
        "engine_used": "",
        "engine_reason": "",
        "wall_time_s": wall_s,
    }
    return ScenarioRows(row, [], [], None)
