"""``linewalk sweep-report DIR``: what a planner reads from a sweep, as tables and a summary.

A scenario is one deployment (a line, or a section of one); a *plan* is everything a design does
with a strategy at an ambient: its sections added up (energies, times, stops; the largest |ΔT|
and whether every section was completed). The figures (:mod:`linewalk.io.plots_sweep`) and the
summary (``summary.md``) are drawn from these plan totals.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from linewalk.io.sweep_store import SweepStore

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


def parameter_columns(frame: pd.DataFrame) -> list[str]:
    """The swept or designed parameters that vary between scenarios (``param_*``)."""
    cols = [c for c in frame.columns if c.startswith("param_")]
    return [c for c in cols if frame[c].nunique(dropna=True) > 1]


def plan_keys(frame: pd.DataFrame) -> list[str]:
    return ["design", "strategy", "ambient_temperature_c", "ambient_label", "line"] + [
        c for c in parameter_columns(frame)
    ]


def plans(scenarios: pd.DataFrame) -> pd.DataFrame:
    """One row per plan (see the module's docstring), from the ok scenarios."""
    ok = scenarios[scenarios["status"] == "ok"].copy()
    if ok.empty:
        return ok
    ok["completed"] = ok["completed"].astype(bool)
    keys = plan_keys(ok)
    out = ok.groupby(keys, dropna=False).agg(
        **{c: (c, how) for c, how in PLAN_COLUMNS.items()}, sections=("section", "count")
    )
    return out.reset_index()


def grid(
    plan: pd.DataFrame, metric: str, axis: str, strategy: str
) -> tuple[list[str], list[Any], np.ndarray]:
    """``metric`` over ambient (columns, by temperature) × ``axis`` (rows) for one strategy,
    averaged over whatever else varies (other parameters, lines)."""
    sub = plan[plan["strategy"] == strategy]
    table = sub.pivot_table(
        index=axis, columns="ambient_temperature_c", values=metric, aggfunc="mean"
    )
    labels = sub.drop_duplicates("ambient_temperature_c").set_index("ambient_temperature_c")
    columns = [str(labels.loc[t, "ambient_label"]) for t in table.columns]
    return columns, list(table.index), table.to_numpy(dtype=float)


def axes_of(plan: pd.DataFrame) -> list[str]:
    """The robot axes to draw heat maps over: the design, if several, and each varying
    parameter."""
    out = ["design"] if plan["design"].nunique() > 1 else []
    return out + parameter_columns(plan)


def hottest(plan: pd.DataFrame) -> tuple[float, str]:
    t = float(plan["ambient_temperature_c"].max())
    label = str(plan.loc[plan["ambient_temperature_c"] == t, "ambient_label"].iloc[0])
    return t, label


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
                f"- **{strategy}**: at {label} ({t:g} °C) every design stops to cool or does not "
                f"complete; fewest stops: {per['stops'].idxmin()!r} ({int(per['stops'].min())})."
            )
            continue
        best = clear["energy"].idxmax()
        others = ", ".join(f"{d!r}" for d in clear.index if d != best) or "none other"
        lines.append(
            f"- **{strategy}**: at {label} ({t:g} °C) no thermal stop and every section done "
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


def summary_lines(store: SweepStore, scenarios: pd.DataFrame, plan: pd.DataFrame) -> list[str]:
    manifest = store.manifest() or {}
    name = manifest.get("sweep", {}).get("name", store.root.name)
    total = manifest.get("scenario_count", len(scenarios))
    errors = scenarios[scenarios["status"] != "ok"] if not scenarios.empty else scenarios
    out = [
        f"# Sweep {name!r}",
        "",
        f"{len(scenarios)} of {total} scenarios in the dataset, {len(errors)} of them errors.",
    ]
    if not errors.empty:
        out += ["", "Errors (first 5):", ""]
        out += [f"- {r.scenario_id}: {r.error}" for r in errors.head(5).itertuples()]
    if plan.empty:
        return out
    t, label = hottest(plan)
    out += ["", f"## At the hottest ambient, {label} ({t:g} °C)", "", *answer(plan), ""]
    by = (
        plan.groupby(["design", "strategy"])
        .agg(
            energy_to_battery_wh=("energy_to_battery_wh", "sum"),
            thermal_stops=("thermal_stop_count", "sum"),
            thermal_stop_time_h=("thermal_stop_time_s", lambda s: s.sum() / 3600.0),
            mission_time_h=("mission_time_s", lambda s: s.sum() / 3600.0),
            plans_completed=("completed", "sum"),
            plans=("completed", "count"),
        )
        .reset_index()
    )
    out += ["## Over every ambient", "", *_markdown_table(by), ""]
    return out


def write_sweep_report(root: str | Path, plots: bool = True) -> list[Path]:
    """Write ``summary.md`` (and the figures) into DIR/report; return the files written."""
    store = SweepStore(root)
    scenarios = store.read("scenarios")
    if scenarios.empty:
        raise FileNotFoundError(f"{root}/scenarios: no scenario rows (run `linewalk sweep` first)")
    plan = plans(scenarios)
    out = Path(root) / "report"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if plots and not plan.empty:
        from linewalk.io.plots_sweep import plot_front, plot_heat_maps, plot_stop_positions

        written += plot_heat_maps(plan, out)
        events = store.read("events")
        written.append(plot_stop_positions(scenarios, events, out / "thermal-stops-along-line.png"))
        written.append(plot_front(plan, out / "energy-time-front.png"))
    summary = summary_lines(store, scenarios, plan)
    if written:
        summary += ["## Figures", "", *[f"- `{p.name}`" for p in written], ""]
    path = out / "summary.md"
    path.write_text("\n".join(summary), encoding="utf-8")
    plan.to_csv(out / "plans.csv", index=False)
    return [path, out / "plans.csv", *written]
