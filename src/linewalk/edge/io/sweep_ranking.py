"""Feasibility first: which design, month and strategy a sweep recommends.

A choice is ranked by the share of its sections completed (a scenario that ended before the
section's last tower, or failed, is a section not done), then by the energy recovered to the
battery (more first), then by the mission time (less first). An incomplete run recovers energy
only on the part it did, so energy alone would favour a design that cannot do the line; here it
never can outrank one that completes more.

:func:`feasibility` is the ranking that ``report/summary.json`` holds: the whole sweep's
``recommended_design`` and ``designs``, the ``strategies`` and ``months`` ranked the same way,
and per month and per section their own recommended design and designs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

#: how the choices are ranked (stated in the summary)
RANKING = (
    "completed share of sections (higher first), then energy to the battery [Wh] (more first), "
    "then mission time [s] (less first)"
)

#: the end of a completed run (the scenario row's ``end``)
COMPLETE = "mission_complete"


def outcomes(scenarios: pd.DataFrame) -> pd.DataFrame:
    """Every scenario row that ran (ok or an error of the scenario) with ``completed`` (bool)
    and ``reason``: "" if completed, else how the run ended (``cannot_proceed``,
    ``battery_reserve``, …) or ``error`` for a scenario that failed."""
    rows = scenarios.copy()
    ok = rows["status"] == "ok"
    completed = rows["completed"].astype("boolean").fillna(False) if "completed" in rows else ok
    rows["completed"] = (ok & completed.astype(bool)).astype(bool)
    end = rows["end"].fillna("").astype(str) if "end" in rows else pd.Series("", index=rows.index)
    reason = end.where(end != "", "not completed")
    reason = reason.where(ok, "error")
    rows["reason"] = reason.where(~rows["completed"], "")
    for column in ("energy_to_battery_wh", "mission_time_s"):
        if column not in rows:
            rows[column] = np.nan
    return rows


def reasons_text(reasons: pd.Series) -> str:
    """``cannot_proceed ×5, error ×1`` for the reasons of the sections not completed ("" if
    none)."""
    counts = reasons[reasons != ""].value_counts()
    return ", ".join(f"{reason} ×{n}" for reason, n in counts.items())


def rank(rows: pd.DataFrame, by: str) -> pd.DataFrame:
    """The choices of column ``by`` ranked (see the module's docstring), from
    :func:`outcomes` rows: ``sections``, ``sections_completed``, ``completed_share``,
    ``energy_to_battery_wh`` and ``mission_time_s`` (summed over the scenarios that ran),
    ``incomplete`` (the reasons)."""
    grouped = rows.groupby(by, dropna=False, sort=False)
    table = grouped.agg(
        sections=("completed", "size"),
        sections_completed=("completed", "sum"),
        energy_to_battery_wh=("energy_to_battery_wh", "sum"),
        mission_time_s=("mission_time_s", "sum"),
        incomplete=("reason", reasons_text),
    ).reset_index()
    table["completed_share"] = table["sections_completed"] / table["sections"]
    ordered = table.sort_values(
        ["completed_share", "energy_to_battery_wh", "mission_time_s", by],
        ascending=[False, False, True, True],
        kind="mergesort",
    )
    return ordered.reset_index(drop=True)


def entries(table: pd.DataFrame, by: str, name: str) -> list[dict[str, Any]]:
    """The rows of a :func:`rank` table as JSON records, the choice under ``name``."""
    return [
        {
            name: _plain(row[by]),
            "completed_share": float(row["completed_share"]),
            "sections_completed": int(row["sections_completed"]),
            "sections": int(row["sections"]),
            "energy_to_battery_wh": float(row["energy_to_battery_wh"]),
            "mission_time_s": float(row["mission_time_s"]),
            "incomplete": str(row["incomplete"]),
        }
        for _, row in table.iterrows()
    ]


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def _per_group(rows: pd.DataFrame, keys: list[str]) -> list[dict[str, Any]]:
    """For each group of ``keys`` (in the order they appear): the keys, its recommended
    design and its designs ranked."""
    out = []
    for values, sub in rows.groupby(keys, dropna=False, sort=False):
        ranked = rank(sub, "design")
        values = values if isinstance(values, tuple) else (values,)
        out.append(
            {
                **{k: _plain(v) for k, v in zip(keys, values, strict=True)},
                "recommended_design": str(ranked["design"].iloc[0]),
                "designs": entries(ranked, "design", "design"),
            }
        )
    return out


def feasibility(scenarios: pd.DataFrame, month_order: list[str] | None = None) -> dict[str, Any]:
    """The sweep's ranking (see the module's docstring); the months in ``month_order`` (the
    sweep file's) if given, else as they appear."""
    rows = outcomes(scenarios)
    designs = rank(rows, "design")
    labels = rows["ambient_label"].astype(str)
    order = [m for m in (month_order or []) if m in set(labels)]
    by_month = rows.assign(month=labels)
    if order:
        by_month = by_month.assign(
            month=pd.Categorical(labels, categories=order, ordered=True)
        ).sort_values("month", kind="mergesort")
    months = _per_group(by_month.assign(month=by_month["month"].astype(str)), ["month"])
    sections = _per_group(
        rows.sort_values(["line", "section"], kind="mergesort"), ["line", "section"]
    )
    return {
        "ranking": RANKING,
        "recommended_design": str(designs["design"].iloc[0]),
        "designs": entries(designs, "design", "design"),
        "strategies": entries(rank(rows, "strategy"), "strategy", "strategy"),
        "months": entries(rank(rows.assign(month=labels), "month"), "month", "month"),
        "per_month": months,
        "per_section": sections,
    }


def pareto(points: np.ndarray) -> np.ndarray:
    """The indices of the points no other beats in both shorter time and more energy
    (columns: time, energy), sorted by time."""
    order = np.lexsort((-points[:, 1], points[:, 0]))
    best, keep = -np.inf, []
    for i in order:
        if points[i, 1] > best:
            keep.append(i)
            best = points[i, 1]
    return np.asarray(keep, dtype=int)


def energy_time_front(plan: pd.DataFrame) -> np.ndarray:
    """The positions (in ``plan``'s rows) of the plans on the energy–time front: of the plans
    that completed every section, those no other beats on both. A plan that left a section
    undone is never on it, however much it recovered on the part it did."""
    complete = np.flatnonzero(plan["completed"].to_numpy(dtype=bool))
    if complete.size == 0:
        return complete
    points = plan[["mission_time_s", "energy_to_battery_wh"]].to_numpy(dtype=float)[complete]
    return complete[pareto(points)]
