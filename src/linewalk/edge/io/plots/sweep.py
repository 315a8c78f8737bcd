"""The figures of ``linewalk sweep-report``: heat maps over ambient × a robot axis, where along
the line the thermal stops happen, and the energy vs mission-time front across designs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from linewalk.edge.io.plots.figure import new_figure, save_figure
from linewalk.edge.io.sweep_report import axes_of, grid

#: heat-map metric → (title, unit, colour map)
HEAT_METRICS: dict[str, tuple[str, str, str]] = {
    "max_abs_winding_temperature_difference_k": ("max |ΔT| between windings", "K", "magma"),
    "energy_to_battery_wh": ("energy recovered to the battery", "Wh", "viridis"),
    "thermal_stop_time_s": ("time stopped to cool", "s", "Reds"),
}


#: a cell's value stays readable on any colour
_LABEL = {"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.65, "linewidth": 0}


def _label(axis: str) -> str:
    return axis.removeprefix("param_")


def plot_heat_maps(plan: pd.DataFrame, order: list[str], out: Path) -> list[Path]:
    """One figure per robot axis: a row per strategy, a column per metric."""
    written = []
    strategies = sorted(plan["strategy"].unique())
    for axis in axes_of(plan) or ["design"]:
        fig = new_figure(4.6 * len(HEAT_METRICS), 0.9 + 2.6 * len(strategies))
        grid_axes = fig.subplots(len(strategies), len(HEAT_METRICS), squeeze=False)
        for r, strategy in enumerate(strategies):
            for c, (metric, (title, unit, cmap)) in enumerate(HEAT_METRICS.items()):
                ax = grid_axes[r][c]
                columns, rows, values = grid(plan, metric, axis, strategy, order)
                # nothing stopped or recovered reads as the colour map's lightest/darkest end
                low = 0.0 if metric != "max_abs_winding_temperature_difference_k" else None
                image = ax.imshow(values, aspect="auto", cmap=cmap, origin="lower", vmin=low)
                ax.set_xticks(range(len(columns)), columns, rotation=60, fontsize=7)
                shown = [f"{v:g}" if isinstance(v, float) else str(v) for v in rows]
                ax.set_yticks(range(len(rows)), shown, fontsize=7)
                ax.set_title(f"{strategy}: {title}", fontsize=8)
                ax.set_ylabel(_label(axis), fontsize=8)
                for (i, j), v in np.ndenumerate(values):
                    if np.isfinite(v):
                        ax.text(
                            j, i, f"{v:.3g}", ha="center", va="center", fontsize=5.5, bbox=_LABEL
                        )
                fig.colorbar(image, ax=ax, label=unit, shrink=0.85)
        written.append(save_figure(fig, out / f"heatmap-{_label(axis)}.png"))
    return written


def plot_stop_positions(
    scenarios: pd.DataFrame, events: pd.DataFrame, order: list[str], path: Path
) -> Path:
    """Each thermal stop at its position along the line [km], by ambient (rows in ``order``),
    per strategy; a marker per design, the sections' first towers as faint lines."""
    ok = scenarios[scenarios["status"] == "ok"]
    strategies = sorted(ok["strategy"].unique())
    fig = new_figure(10.0, 1.2 + 2.4 * len(strategies))
    axes = fig.subplots(len(strategies), 1, squeeze=False)
    stops = pd.DataFrame()
    if not events.empty:
        stops = events[events["kind"] == "thermal_stop"].merge(
            ok[["scenario_id", "design", "ambient_label", "line"]], on="scenario_id"
        )
    row = {label: i for i, label in enumerate(order)}
    designs = sorted(ok["design"].unique())
    markers = "os^Dv<>P*X"
    length_km = (ok["section_start_m"] + ok["line_length_m"]).max() / 1000.0
    for ax, strategy in zip(axes[:, 0], strategies, strict=True):
        here = stops[stops["strategy"] == strategy] if not stops.empty else stops
        for k, design in enumerate(designs):
            x: list[float] = []
            y: list[float] = []
            if not here.empty:
                mine = here[here["design"] == design]
                offset = 0.25 * (k - (len(designs) - 1) / 2)  # designs side by side
                x = list(mine["line_position_m"] / 1000.0)
                y = [row[label] + offset for label in mine["ambient_label"]]
            ax.scatter(x, y, marker=markers[k % len(markers)], s=18, label=design, alpha=0.8)
        for start_m in sorted(set(ok["section_start_m"]))[1:]:
            ax.axvline(start_m / 1000.0, color="0.8", lw=0.6, zorder=0)
        ax.set_yticks(range(len(order)), order, fontsize=7)
        ax.set_xlim(0.0, length_km)
        ax.set_title(f"{strategy}: thermal stops along the line", fontsize=9)
        ax.set_xlabel("position along the line [km]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", title="design", title_fontsize=7)
    return save_figure(fig, path)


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


def plot_front(plan: pd.DataFrame, path: Path) -> Path:
    """Energy recovered vs mission time of every plan, a colour per design and a marker per
    strategy; the front of plans that nothing beats on both."""
    fig = new_figure(7.5, 5.0)
    ax = fig.subplots()
    designs = sorted(plan["design"].unique())
    strategies = sorted(plan["strategy"].unique())
    markers = "os^Dv"
    for k, design in enumerate(designs):
        for m, strategy in enumerate(strategies):
            sub = plan[(plan["design"] == design) & (plan["strategy"] == strategy)]
            ax.scatter(
                sub["mission_time_s"] / 3600.0,
                sub["energy_to_battery_wh"],
                color=f"C{k}",
                marker=markers[m % len(markers)],
                s=22,
                alpha=0.8,
                label=f"{design}, {strategy}",
            )
    points = plan[["mission_time_s", "energy_to_battery_wh"]].to_numpy(dtype=float)
    front = pareto(points)
    ax.plot(
        points[front, 0] / 3600.0,
        points[front, 1],
        "k--o",
        lw=1.0,
        ms=10,
        mfc="none",
        label="front",
    )
    ax.set_xlabel("mission time [h] (sections added up)")
    ax.set_ylabel("energy recovered to the battery [Wh]")
    ax.set_title("energy vs mission time across designs (a point per ambient)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncols=2)
    return save_figure(fig, path)
