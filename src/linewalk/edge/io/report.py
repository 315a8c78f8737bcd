"""A comparison report of strategies on one mission: ``comparison.md`` and ``comparison.json``.

One row per strategy, built from :meth:`linewalk.running.sim.result.SimulationResult.summary`; the
column keys are summary keys, so each spells its unit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from linewalk.edge.io.export import jsonable
from linewalk.running.sim.result import SimulationResult

#: (summary key, column header, number format) of the comparison table, in order.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("peak_winding_temperature_front_c", "peak T_w front [°C]", "{:.1f}"),
    ("peak_winding_temperature_rear_c", "peak T_w rear [°C]", "{:.1f}"),
    ("max_abs_winding_temperature_difference_k", "max abs ΔT [K]", "{:.2f}"),
    ("final_abs_winding_temperature_difference_k", "final abs ΔT [K]", "{:.2f}"),
    ("energy_to_battery_wh", "to battery [Wh]", "{:.3f}"),
    ("energy_dissipated_brake_resistor_wh", "brake resistor [Wh]", "{:.3f}"),
    ("thermal_stop_count", "thermal stops", "{:d}"),
    ("thermal_stop_time_s", "stopped [s]", "{:.0f}"),
    ("mission_time_s", "mission time [s]", "{:.0f}"),
    ("energy_audit_residual_percent", "audit residual [%]", "{:.3f}"),
)


def _cell(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if fmt == "{:d}":
        return str(int(value))
    return fmt.format(value)


def _events_cell(summary: Mapping[str, Any]) -> str:
    counts: Mapping[str, int] = summary.get("event_counts", {})
    return ", ".join(f"{kind} ×{n}" for kind, n in counts.items()) or "–"


def comparison_rows(results: Mapping[str, SimulationResult]) -> list[dict[str, Any]]:
    """One JSON-ready row per strategy: the strategy name, the table's columns, the events."""
    rows = []
    for name, result in results.items():
        summary = result.summary()
        row: dict[str, Any] = {"strategy": name, "completed": summary["completed"]}
        row.update({key: summary[key] for key, _, _ in COLUMNS})
        row["event_counts"] = summary.get("event_counts", {})
        rows.append(jsonable(row))
    return rows


def format_comparison_table(results: Mapping[str, SimulationResult]) -> str:
    """The comparison as a markdown table (also what the CLI prints)."""
    header = ["strategy", *(title for _, title, _ in COLUMNS), "completed", "events"]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join([":---"] + ["---:"] * len(COLUMNS) + [":---:", ":---"]) + "|",
    ]
    for name, result in results.items():
        summary = result.summary()
        cells = [
            name,
            *(_cell(summary[key], fmt) for key, _, fmt in COLUMNS),
            "yes" if summary["completed"] else "no",
            _events_cell(summary),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_offline_certification(results: Mapping[str, SimulationResult]) -> list[str]:
    """One line per replayed offline optimum: its replay's max |ΔT| against the bound (the
    remaining gap), the replay's energy against the NLP's own optimum at the bound, and how
    often the bound was tightened and resolved (:mod:`linewalk.running.sim.certify`)."""
    lines = []
    for name, result in results.items():
        oo = result.summary().get("offline_optimum")
        if not oo or oo.get("replay_max_abs_dt_k") is None:
            continue
        lines.append(
            f"{name}: replay max |ΔT| {oo['replay_max_abs_dt_k']:.3f} K against the "
            f"{oo['temperature_difference_bound_k']:g} K bound (gap {oo['replay_bound_gap_k']:+.3f} K); "
            f"replay {oo['replay_energy_wh']:.3f} Wh, the NLP's own optimum "
            f"{oo['model_optimum_wh']:.3f} Wh (gap {oo['model_optimum_gap_wh']:+.3f} Wh); "
            f"{oo['resolves']} resolve(s), tightest node bound {oo['nlp_bound_min_k']:.2f} K "
            f"(the untightened plan's replay: {oo['first_replay_max_abs_dt_k']:.3f} K)"
            + (
                ""
                if oo.get("replay_certified", True)
                else "; NOT certified: the replay exceeds the bound"
            )
        )
    return lines


def _offline_rows(results: Mapping[str, SimulationResult]) -> dict[str, Any]:
    """The replayed offline optima's own summaries (certification included), by strategy."""
    rows = {name: oo for name, r in results.items() if (oo := r.summary().get("offline_optimum"))}
    return {"offline_optimum": rows} if rows else {}


def write_compare_report(
    results: Mapping[str, SimulationResult], out_dir: str | Path
) -> dict[str, Path]:
    """Write ``comparison.md`` and ``comparison.json`` into ``out_dir``; return their paths."""
    if not results:
        raise ValueError("write_compare_report needs at least one result")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    first = next(iter(results.values())).metadata
    mission = first.get("mission", "")
    ambient = first.get("ambient_temperature_c")
    step = first.get("step_s")
    md = [
        f"# Strategy comparison: {mission}",
        "",
        (
            f"Ambient {ambient} °C, integration step {step} s. "
            "ΔT = T_w,front − T_w,rear (true winding temperatures of the plant). "
            "'to battery' is the braking energy delivered to the battery bus; "
            "'audit residual' is (sources − sinks) / energy exchanged (potential released and "
            "gained, battery energy drawn and stored)."
        ),
        "",
        format_comparison_table(results),
        "",
        *(f"- {line}" for line in format_offline_certification(results)),
    ]
    md_path = out / "comparison.md"
    md_path.write_text("\n".join(md), encoding="utf-8")
    document = {
        "mission": mission,
        "ambient_temperature_c": ambient,
        "step_s": step,
        "columns": {key: title for key, title, _ in COLUMNS},
        "strategies": comparison_rows(results),
        **_offline_rows(results),
    }
    json_path = out / "comparison.json"
    json_path.write_text(
        json.dumps(jsonable(document), indent=2, ensure_ascii=False, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    return {"comparison.md": md_path, "comparison.json": json_path}
