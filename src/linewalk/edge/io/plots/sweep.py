"""The figures of ``linewalk sweep-report``: heat maps over ambient × a robot axis, where along
the line the thermal stops happen, and the energy vs mission-time front across designs. A plan
that left a section undone is hatched on each, and never on the front."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import ScalarFormatter

from linewalk.edge.io.plots.figure import new_figure, save_figure
from linewalk.edge.io.plots.marks import HALT_COLOUR
from linewalk.edge.io.sweep_ranking import energy_time_front
from linewalk.edge.io.sweep_tables import axes_of, grid

#: heat-map metric → (title, unit, colour map, scale from the plan's unit, cell format)
HEAT_METRICS: dict[str, tuple[str, str, str, float, str]] = {
    "completed_share": ("sections completed", "%", "Greens", 100.0, "{:.0f}"),
    "max_abs_winding_temperature_difference_k": (
        "max |ΔT| between windings",
        "K",
        "magma",
        1.0,
        "{:.1f}",
    ),
    "energy_to_battery_wh": ("energy recovered to the battery", "Wh", "viridis", 1.0, "{:.1f}"),
    "thermal_stop_time_s": ("time stopped to cool", "min", "Reds", 1.0 / 60.0, "{:.0f}"),
}
#: the hatch of a cell or point whose plans left a section undone
INCOMPLETE_HATCH = "////"


#: a cell's value stays readable on any colour
_LABEL = {"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.65, "linewidth": 0}


def _label(axis: str) -> str:
    return axis.removeprefix("param_")


def plot_heat_maps(
    plan: pd.DataFrame, order: list[str], out: Path, setting: str = ""
) -> list[Path]:
    """One figure per robot axis: a row per strategy, a column per metric (the share of
    sections completed first); a cell whose plans left a section undone is hatched."""
    written = []
    strategies = sorted(plan["strategy"].unique())
    for axis in axes_of(plan) or ["design"]:
        fig = new_figure(4.6 * len(HEAT_METRICS), 1.2 + 2.6 * len(strategies))
        grid_axes = fig.subplots(len(strategies), len(HEAT_METRICS), squeeze=False)
        for r, strategy in enumerate(strategies):
            _, _, done = grid(plan, "completed_share", axis, strategy, order)
            for c, metric in enumerate(HEAT_METRICS):
                _heat_map(fig, grid_axes[r][c], plan, metric, axis, strategy, order, done < 1.0)
        fig.suptitle(
            f"Sweep over ambient × {_label(axis)}: hatched cells left a section undone "
            f"(their energy covers only the part they did)\n{setting}",
            fontsize=10,
        )
        written.append(save_figure(fig, out / f"heatmap-{_label(axis)}.png"))
    return written


def cell_text(metric: str, value: float) -> str:
    """A heat-map cell's label: ``value`` (in the plan's unit) in the figure's unit, fixed
    notation (``206`` min, not ``1.24e+04`` s)."""
    _, _, _, scale, cell = HEAT_METRICS[metric]
    return cell.format(value * scale)


def _heat_map(
    fig: Figure,
    ax: Axes,
    plan: pd.DataFrame,
    metric: str,
    axis: str,
    strategy: str,
    order: list[str],
    incomplete: np.ndarray,
) -> None:
    """One metric's heat map: a cell per ambient × value of ``axis``, its value written in
    fixed notation, the ``incomplete`` cells hatched."""
    title, unit, cmap, scale, _ = HEAT_METRICS[metric]
    columns, rows, raw = grid(plan, metric, axis, strategy, order)
    values = raw * scale
    # nothing stopped or recovered reads as the colour map's lightest/darkest end
    low = 0.0 if metric != "max_abs_winding_temperature_difference_k" else None
    image = ax.imshow(values, aspect="auto", cmap=cmap, origin="lower", vmin=low)
    ax.set_xticks(range(len(columns)), columns, rotation=60, fontsize=7)
    shown = [f"{v:g}" if isinstance(v, float) else str(v) for v in rows]
    ax.set_yticks(range(len(rows)), shown, fontsize=7)
    ax.set_title(f"{strategy}: {title} [{unit}]", fontsize=8)
    ax.set_ylabel(_label(axis), fontsize=8)
    for (i, j), v in np.ndenumerate(raw):
        if incomplete[i, j]:
            ax.add_patch(
                Rectangle(
                    (j - 0.5, i - 0.5),
                    1.0,
                    1.0,
                    fill=False,
                    hatch=INCOMPLETE_HATCH,
                    lw=0.0,
                    edgecolor="0.2",
                )
            )
        if np.isfinite(v):
            ax.text(j, i, cell_text(metric, v), ha="center", va="center", fontsize=5.5, bbox=_LABEL)
    bar = fig.colorbar(image, ax=ax, shrink=0.85)
    bar.formatter = ScalarFormatter(useOffset=False)  # plain numbers, no 1e4 or +7.5 offset
    bar.formatter.set_scientific(False)
    bar.update_ticks()
    bar.set_label(unit)


#: the events that end a run before its section's last tower (drawn as halts)
HALTS = ("cannot_proceed", "battery_reserve", "battery_empty", "stalled", "timeout")


def plot_stop_positions(
    scenarios: pd.DataFrame, events: pd.DataFrame, order: list[str], path: Path, setting: str = ""
) -> Path:
    """Each thermal stop at its position along the line [km], by ambient (rows in ``order``),
    per strategy, a marker per design; where a run was halted short of its section's end, a red
    cross (the section not completed); the sections' first towers as faint lines."""
    ok = scenarios[scenarios["status"] == "ok"]
    strategies = sorted(ok["strategy"].unique())
    fig = new_figure(10.0, 1.2 + 2.4 * len(strategies))
    axes = fig.subplots(len(strategies), 1, squeeze=False)
    marks = pd.DataFrame(columns=["kind", "strategy", "design", "ambient_label"])
    if not events.empty:
        marks = events[events["kind"].isin(("thermal_stop", *HALTS))].merge(
            ok[["scenario_id", "design", "ambient_label", "line"]], on="scenario_id"
        )
    row = {label: i for i, label in enumerate(order)}
    designs = sorted(ok["design"].unique())
    markers = "os^Dv<>P*X"
    length_km = (ok["section_start_m"] + ok["line_length_m"]).max() / 1000.0
    for ax, strategy in zip(axes[:, 0], strategies, strict=True):
        here = marks[marks["strategy"] == strategy]
        halted = False
        for k, design in enumerate(designs):
            mine = here[here["design"] == design]
            offset = 0.25 * (k - (len(designs) - 1) / 2)  # designs side by side
            x, y = _positions(mine[mine["kind"] == "thermal_stop"], row, offset)
            ax.scatter(x, y, marker=markers[k % len(markers)], s=18, label=design, alpha=0.8)
            x, y = _positions(mine[mine["kind"].isin(HALTS)], row, offset)
            if x:
                label = None if halted else "halted: section not completed"
                ax.scatter(x, y, marker="x", s=30, color=HALT_COLOUR, label=label, zorder=3)
                halted = True
        for start_m in sorted(set(ok["section_start_m"]))[1:]:
            ax.axvline(start_m / 1000.0, color="0.8", lw=0.6, zorder=0)
        ax.set_yticks(range(len(order)), order, fontsize=7)
        ax.set_xlim(0.0, length_km)
        ax.set_title(f"{strategy}: thermal stops and halts along the line", fontsize=9)
        ax.set_xlabel("position along the line [km]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", title="design", title_fontsize=7)
    if setting:
        fig.suptitle(setting, fontsize=9)
    return save_figure(fig, path)


def _positions(
    events: pd.DataFrame, row: dict[str, int], offset: float
) -> tuple[list[float], list[float]]:
    """(position along the line [km], the ambient's row + ``offset``) of each event."""
    x = list(events["line_position_m"] / 1000.0) if not events.empty else []
    y = [row[label] + offset for label in events["ambient_label"]] if not events.empty else []
    return x, y


def plot_front(plan: pd.DataFrame, path: Path, setting: str = "") -> Path:
    """Energy recovered vs mission time of every plan, a colour per design and a marker per
    strategy; a plan that left a section undone is drawn hollow and hatched, with its reason,
    and is never on the front of the completed plans that nothing beats on both."""
    fig = new_figure(8.0, 5.5)
    ax = fig.subplots()
    designs = sorted(plan["design"].unique())
    strategies = sorted(plan["strategy"].unique())
    markers = "os^Dv"
    for k, design in enumerate(designs):
        for m, strategy in enumerate(strategies):
            sub = plan[(plan["design"] == design) & (plan["strategy"] == strategy)]
            done = sub["completed"].to_numpy(dtype=bool)
            style: dict[str, Any] = {"marker": markers[m % len(markers)], "s": 26, "alpha": 0.85}
            if done.any():
                ax.scatter(
                    sub["mission_time_s"][done] / 3600.0,
                    sub["energy_to_battery_wh"][done],
                    color=f"C{k}",
                    label=f"{design}, {strategy}",
                    **style,
                )
            if not done.all():
                why = reasons_text_of(sub[~done])
                ax.scatter(
                    sub["mission_time_s"][~done] / 3600.0,
                    sub["energy_to_battery_wh"][~done],
                    facecolor="none",
                    edgecolor=f"C{k}",
                    hatch=INCOMPLETE_HATCH,
                    label=f"{design}, {strategy}: NOT every section done ({why})",
                    **style,
                )
    front = energy_time_front(plan)
    if front.size:
        points = plan[["mission_time_s", "energy_to_battery_wh"]].to_numpy(dtype=float)[front]
        ax.plot(
            points[:, 0] / 3600.0,
            points[:, 1],
            "k--o",
            lw=1.0,
            ms=10,
            mfc="none",
            label="front (plans that completed every section)",
        )
    ax.set_xlabel("mission time [h] (sections added up)")
    ax.set_ylabel("energy recovered to the battery [Wh]")
    ax.set_title(
        "energy vs mission time across designs (a point per ambient); hatched: a section not "
        f"completed, never on the front\n{setting}",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6.5, ncols=2)
    return save_figure(fig, path)


def reasons_text_of(plans: pd.DataFrame) -> str:
    """How the sections of these plans that were not done ended, counted over the plans."""
    counts: dict[str, int] = {}
    for text in plans["incomplete"]:
        for part in str(text).split(", "):
            reason, _, n = part.partition(" ×")
            if reason:
                counts[reason] = counts.get(reason, 0) + int(n or 1)
    return ", ".join(f"{reason} ×{n}" for reason, n in counts.items())
