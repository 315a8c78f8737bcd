"""``linewalk sweep-report DIR``: what a planner reads from a sweep, as tables and a summary.

A scenario is one deployment (a line, or a section of one); a *plan* is everything a design does
with a strategy at an ambient: its sections added up (energies, times, stops; the largest |ΔT|
and whether every section was completed). The figures (:mod:`linewalk.edge.io.plots.sweep`) and the
summary (``summary.md``) are drawn from these plan totals.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from linewalk.core.mission import MissionConfig
from linewalk.edge.io.sweep_ranking import feasibility, outcomes, reasons_text
from linewalk.edge.io.sweep_tables import parameter_columns
from linewalk.running.sweep.store import SweepStore

#: plan totals: column → how sections add up
PLAN_COLUMNS: dict[str, str] = {
    "max_abs_winding_temperature_difference_k": "max",
    "energy_to_battery_wh": "sum",
    "battery_charge_drawn_wh": "sum",
    "thermal_stop_time_s": "sum",
    "thermal_stop_count": "sum",
    "mission_time_s": "sum",
    "completed": "all",
    "distance_m": "sum",
    "line_length_m": "sum",
}


def plan_keys(frame: pd.DataFrame) -> list[str]:
    return ["design", "strategy", "ambient_temperature_c", "ambient_label", "line"] + [
        c for c in parameter_columns(frame)
    ]


def plans(scenarios: pd.DataFrame) -> pd.DataFrame:
    """One row per plan (see the module's docstring), from the scenarios that ran (a failed
    one is a section not completed): the totals, ``sections``, ``sections_completed``,
    ``completed_share`` and ``incomplete`` (why the others were not, e.g. ``cannot_proceed
    ×5``)."""
    rows = outcomes(scenarios)
    if rows.empty:
        return rows
    for column in PLAN_COLUMNS:
        if column not in rows:
            rows[column] = np.nan
    keys = plan_keys(rows)
    out = rows.groupby(keys, dropna=False).agg(
        **{c: (c, how) for c, how in PLAN_COLUMNS.items()},
        sections=("section", "count"),
        sections_completed=("completed", "sum"),
        incomplete=("reason", reasons_text),
    )
    out["completed_share"] = out["sections_completed"] / out["sections"]
    return out.reset_index()


def setting_text(manifest: dict[str, Any] | None) -> str:
    """The weather and the wire a sweep's missions ran in, in words (for the figures' titles),
    from its ``[mission]`` settings; the missions named by file keep their own."""
    sweep = (manifest or {}).get("sweep", {})
    mission = sweep.get("mission", {}) or {}
    fields = MissionConfig.model_fields
    weather = (
        "the [mission.weather] table's wind and sun"
        if mission.get("weather")
        else "still air, no sun (each ambient constant)"
    )
    if mission.get("line_model", fields["line_model"].default) == "unloaded":
        wire = "wire: the ledger's catenary (unloaded)"
    else:
        wire = (
            f"wire {mission.get('wire', fields['wire'].default)} (loaded: bent under each design)"
        )
    named = (
        " (missions named by file: their own)" if (sweep.get("lines") or {}).get("missions") else ""
    )
    return f"{weather}; {wire}{named}"


def ambient_order(plan: pd.DataFrame, manifest: dict[str, Any] | None) -> list[str]:
    """The ambients' labels in the sweep file's order (the months in the calendar's), else by
    temperature."""
    named = list((manifest or {}).get("sweep", {}).get("ambient_labels", []))
    present = set(plan["ambient_label"])
    if named and present <= set(named):
        return [label for label in dict.fromkeys(named) if label in present]
    by_t = plan.drop_duplicates("ambient_label").sort_values("ambient_temperature_c")
    return [str(label) for label in by_t["ambient_label"]]


def designs(scenarios: pd.DataFrame) -> pd.DataFrame:
    """Each design with the parameter values it sets (those that vary between scenarios)."""
    cols = parameter_columns(scenarios)
    table = scenarios.groupby("design")[cols].first().reset_index()
    table[cols] = table[cols].astype(object).where(table[cols].notna(), "preset")
    return table.rename(columns={c: c.removeprefix("param_") for c in cols})


def hottest(plan: pd.DataFrame) -> tuple[float, str]:
    t = float(plan["ambient_temperature_c"].max())
    label = str(plan.loc[plan["ambient_temperature_c"] == t, "ambient_label"].iloc[0])
    return t, label


def _named(t: float, label: str) -> str:
    plain = f"{t:g} °C"
    return plain if label == plain else f"{label} ({plain})"


def answer(plan: pd.DataFrame) -> list[str]:
    """Which design needs no thermal stop at the hottest ambient and, of those, recovers the
    most energy (per strategy)."""
    t, label = hottest(plan)
    lines = []
    hot = plan[plan["ambient_temperature_c"] == t]
    for strategy, rows in hot.groupby("strategy"):
        per = rows.groupby("design").agg(
            stops=("thermal_stop_count", "sum"),
            energy=("energy_to_battery_wh", "sum"),
            completed=("completed", "all"),
        )
        clear = per[(per["stops"] == 0) & per["completed"]]
        if clear.empty:
            lines.append(
                f"- **{strategy}**: at {_named(t, label)} every design stops to cool or does not "
                f"complete; fewest stops: {per['stops'].idxmin()!r} ({int(per['stops'].min())})."
            )
            continue
        best = clear["energy"].idxmax()
        others = ", ".join(f"{d!r}" for d in clear.index if d != best) or "none other"
        lines.append(
            f"- **{strategy}**: at {_named(t, label)} no thermal stop and every section done "
            f"with {', '.join(repr(d) for d in clear.index)}; the most energy recovered: "
            f"**{best!r}**, {clear.loc[best, 'energy']:.1f} Wh (also clear: {others})."
        )
    return lines


def _markdown_table(frame: pd.DataFrame) -> list[str]:
    cols = list(frame.columns)
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in frame.itertuples(index=False):
        cells = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in row]
        out.append("| " + " | ".join(cells) + " |")
    return out


def summary_lines(
    store: SweepStore, scenarios: pd.DataFrame, plan: pd.DataFrame, ranking: dict[str, Any]
) -> list[str]:
    manifest = store.manifest() or {}
    name = manifest.get("sweep", {}).get("name", store.root.name)
    total = manifest.get("scenario_count", len(scenarios))
    errors = scenarios[scenarios["status"] != "ok"] if not scenarios.empty else scenarios
    out = [
        f"# Sweep {name!r}",
        "",
        f"{len(scenarios)} of {total} scenarios in the dataset, {len(errors)} of them errors.",
    ]
    if len(scenarios) < total:
        out.append(
            f"**Partial**: {total - len(scenarios)} scenarios not run yet (rerun `linewalk "
            "sweep` to finish); the totals below cover the sections run so far."
        )
    ok = scenarios[scenarios["status"] == "ok"] if not scenarios.empty else scenarios
    if not ok.empty:
        simulated_s = float(ok["mission_time_s"].sum())
        cost, name = ("cpu_time_s", "CPU") if "cpu_time_s" in ok else ("wall_time_s", "wall")
        spent_s = float(ok[cost].sum())
        out.append(
            f"Simulated {simulated_s / 3600.0:.1f} scenario-hours in {spent_s:.0f} s of worker "
            f"{name} time ({simulated_s / max(spent_s, 1e-9):,.0f}× real time per worker)."
        )
        if "engine_used" in ok:
            used = ok["engine_used"].value_counts()
            out.append("Run on: " + ", ".join(f"{k} {n}" for k, n in used.items()) + ".")
            why = ok.loc[ok["engine_used"] != "kernel", "engine_reason"]
            why = why[why != ""].value_counts()
            out += [f"- on the reference simulator, {n}: {k}" for k, n in why.head(5).items()]
    if not errors.empty:
        out += ["", "Errors (first 5):", ""]
        out += [f"- {r.scenario_id}: {r.error}" for r in errors.head(5).itertuples()]
    if plan.empty:
        return out
    out += ["", *recommendation_lines(ranking)]
    t, label = hottest(plan)
    out += ["", f"## At the hottest ambient, {_named(t, label)}", "", *answer(plan), ""]
    by = (
        plan.groupby(["design", "strategy"])
        .agg(
            energy_to_battery_wh=("energy_to_battery_wh", "sum"),
            thermal_stops=("thermal_stop_count", "sum"),
            thermal_stop_time_h=("thermal_stop_time_s", lambda s: s.sum() / 3600.0),
            mission_time_h=("mission_time_s", lambda s: s.sum() / 3600.0),
            sections_completed=("sections_completed", "sum"),
            sections=("sections", "sum"),
            plans_completed=("completed", "sum"),
            plans=("completed", "count"),
        )
        .reset_index()
    )
    out += ["## Designs", "", *_markdown_table(designs(scenarios)), ""]
    out += ["## Over every ambient", "", *_markdown_table(by), ""]
    return out


def write_sweep_report(root: str | Path, plots: bool = True) -> list[Path]:
    """Write ``summary.md`` (and the figures) into DIR/report; return the files written."""
    store = SweepStore(root)
    scenarios = store.read("scenarios")
    if scenarios.empty:
        raise FileNotFoundError(f"{root}/scenarios: no scenario rows (run `linewalk sweep` first)")
    plan = plans(scenarios)
    order = ambient_order(plan, store.manifest()) if not plan.empty else []
    ranking = feasibility(scenarios, order)
    out = Path(root) / "report"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if plots and not plan.empty:
        from linewalk.edge.io.plots.sweep import plot_front, plot_heat_maps, plot_stop_positions

        setting = setting_text(store.manifest())
        written += plot_heat_maps(plan, order, out, setting)
        events = store.read("events")
        stops = out / "thermal-stops-along-line.png"
        written.append(plot_stop_positions(scenarios, events, order, stops, setting))
        written.append(plot_front(plan, out / "energy-time-front.png", setting))
    summary = summary_lines(store, scenarios, plan, ranking)
    if written:
        summary += ["## Figures", "", *[f"- `{p.name}`" for p in written], ""]
    path = out / "summary.md"
    path.write_text("\n".join(summary), encoding="utf-8")
    doc = out / "summary.json"
    doc.write_text(json.dumps(ranking, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    plan.to_csv(out / "plans.csv", index=False)
    return [path, doc, out / "plans.csv", *written]


def recommendation_lines(ranking: dict[str, Any]) -> list[str]:
    """The recommended design and the rankings of the designs, strategies and months, and
    each month's and section's recommended design, as markdown."""
    best = ranking["designs"][0]
    out = [
        f"## Recommended design: **{ranking['recommended_design']}**",
        "",
        f"It completes {best['sections_completed']} of {best['sections']} sections "
        f"({best['completed_share']:.0%}), {best['energy_to_battery_wh']:.1f} Wh to the battery, "
        f"{best['mission_time_s'] / 3600.0:.1f} h. Ranked by {ranking['ranking']}; a section "
        "not completed counts against a choice whatever energy it recovered on the way.",
        "",
    ]
    for key in ("designs", "strategies", "months"):
        name = key.removesuffix("s") if key != "strategies" else "strategy"
        out += [f"### {key.capitalize()}", "", *_ranking_table(ranking[key], name), ""]
    for key, label in (("per_month", "month"), ("per_section", "section")):
        out += [f"### Recommended design per {label}", ""]
        out += [
            "| " + label + " | design | sections done | energy [Wh] | others |",
            "|---|---|---|---|---|",
        ]
        for group in ranking[key]:
            first, *rest = group["designs"]
            where = group["month"] if label == "month" else f"{group['line']} #{group['section']}"
            others = ", ".join(
                f"{d['design']} {d['sections_completed']}/{d['sections']}" for d in rest
            )
            out.append(
                f"| {where} | {first['design']} | {first['sections_completed']} of "
                f"{first['sections']} | {first['energy_to_battery_wh']:.1f} | {others} |"
            )
        out.append("")
    return out


def _ranking_table(entries: list[dict[str, Any]], name: str) -> list[str]:
    out = [
        f"| rank | {name} | sections done | energy to battery [Wh] | mission time [h] | not completed |",
        "|---|---|---|---|---|---|",
    ]
    for k, e in enumerate(entries, start=1):
        out.append(
            f"| {k} | {e[name]} | {e['sections_completed']} of {e['sections']} "
            f"({e['completed_share']:.0%}) | {e['energy_to_battery_wh']:.1f} | "
            f"{e['mission_time_s'] / 3600.0:.1f} | {e['incomplete'] or '—'} |"
        )
    return out
