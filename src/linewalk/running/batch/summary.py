"""A run's summary and per-span rows, as a batch returns them (from the reference simulator's
result; the kernel fills the same keys)."""

from __future__ import annotations

from typing import Any

import numpy as np

from linewalk.running.sim.result import SimulationResult

__all__ = ["event_rows", "span_rows", "summary_of"]


def event_rows(result: SimulationResult, step_s: float) -> list[dict[str, Any]]:
    """The run's events, each with the step it happened at (time / step, rounded)."""
    return [
        {
            "step": round(e.time_s / step_s),
            "kind": str(e.kind),
            "time_s": e.time_s,
            "position_m": e.position_m,
            "span": e.span,
            "detail": e.detail,
        }
        for e in result.events
    ]


def summary_of(result: SimulationResult, step_s: float) -> dict[str, Any]:
    """:meth:`SimulationResult.summary` plus how the run ended and its events."""
    out = result.summary()
    out["event_counts"] = {str(k): v for k, v in out["event_counts"].items()}
    out["end"] = result.end
    out["events"] = event_rows(result, step_s)
    return out


def span_rows(result: SimulationResult) -> list[dict[str, Any]]:
    """One row per span: the audit's energy terms [Wh], energy to the battery [Wh], peak
    temperatures [°C], time spent in the span [s] and thermal stops begun there."""
    s = result.signals
    span = s["span_index"].astype(int)
    t = s["time_s"]
    dt = np.diff(t, prepend=t[0])
    audit = result.audit.to_dict()["per_span"]
    stops = [e.span for e in result.events if str(e.kind) == "thermal_stop"]
    rows = []
    for k, row in enumerate(audit):
        here = span == k
        peaks = {
            f"peak_{name}": float(np.max(s[name][here])) if here.any() else float("nan")
            for name in (
                "winding_temperature_front_c",
                "winding_temperature_rear_c",
                "housing_temperature_front_c",
                "housing_temperature_rear_c",
            )
        }
        diff = s["winding_temperature_front_c"][here] - s["winding_temperature_rear_c"][here]
        rows.append(
            {
                "span_index": k,
                **row,
                **peaks,
                "max_abs_winding_temperature_difference_k": (
                    float(np.max(np.abs(diff))) if here.any() else float("nan")
                ),
                "time_in_span_s": float(np.sum(dt[here])),
                "thermal_stop_count": stops.count(row["span"]),
            }
        )
    return rows
