"""The strategy comparison's figure (``linewalk compare``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from linewalk.edge.io.plots.figure import (
    DIFFERENCE_COLOUR,
    FRONT_COLOUR,
    REAR_COLOUR,
    new_figure,
    save_figure,
)
from linewalk.edge.io.plots.marks import (
    MODE_ALPHA,
    MODE_STYLE,
    difference_limits,
    mark_temperature_limits,
    mark_towers_in_time,
    shade_modes,
)
from linewalk.edge.io.plots.run import draw_temperature_traces
from linewalk.edge.io.plots.setting import RunSetting
from linewalk.running.sim.result import SimulationResult


def cumulative_energy_wh(result: SimulationResult, power_signal: str) -> np.ndarray:
    """Cumulative energy of a recorded power [Wh]; a sample's power is the mean over the step
    ending there, so E_k = Σ_{j≤k} P_j·(t_j − t_{j−1}), which closes with the energy audit."""
    t = result.signals["time_s"]
    p = np.nan_to_num(result.signals[power_signal], nan=0.0)
    steps = np.diff(t, prepend=t[:1])
    return np.cumsum(p * steps) / 3600.0


#: the rows of the comparison and their y labels
ROWS = (
    ("temperature", "temperature [°C]"),
    ("difference", "ΔT front − rear [K]"),
    ("share", "front share λ [-]"),
    ("duty", "rear duty u [-]"),
    ("resistor", "brake resistor energy [Wh]"),
    ("soc", "state of charge [-]"),
)


def plot_compare(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    setting: RunSetting,
    temperature_difference_limit_k: float | None = None,
) -> Path:
    """Strategies side by side (one column each, shared axes per row): winding and flange
    temperatures against their limits, ΔT, λ, u, cumulative energy in the brake resistor [Wh]
    and state of charge, against time."""
    if not results:
        raise ValueError("plot_compare needs at least one result")
    names = list(results)
    fig = new_figure(5.2 * len(names) + 1.0, 14.5)
    grid = np.asarray(fig.subplots(len(ROWS), len(names), sharex=True, sharey="row", squeeze=False))
    for j, name in enumerate(names):
        r = results[name]
        t = r.signals["time_s"]
        draw_temperature_traces(grid[0, j], r, t)
        mark_temperature_limits(grid[0, j], setting.limits)
        grid[0, j].set_title(_column_title(name, r), fontsize=10)
        grid[1, j].plot(
            t,
            r.signals["winding_temperature_difference_k"],
            color=DIFFERENCE_COLOUR,
            lw=1.1,
            label="ΔT front − rear",
        )
        limit = temperature_difference_limit_k if name == "paper" else None
        difference_limits(grid[1, j], limit, None)
        _draw_share(grid[2, j], r)
        grid[3, j].plot(t, r.signals["rear_duty"], color=REAR_COLOUR, lw=0.9, label="rear duty u")
        _draw_resistor_energy(grid[4, j], r)
        grid[5, j].plot(
            t, r.signals["state_of_charge"], color="#2a9d8f", lw=1.2, label="state of charge"
        )
        for i in range(len(ROWS)):
            shade_modes(grid[i, j], r)
            mark_towers_in_time(grid[i, j], r, label=False)
            grid[i, j].grid(True, alpha=0.3)
        grid[-1, j].set_xlabel("time [s]")
    for i, (_, label) in enumerate(ROWS):
        grid[i, 0].set_ylabel(label)
        grid[i, 0].legend(loc="upper left", fontsize=7 if i == 0 else 8, ncols=2 if i == 0 else 1)
    grid[2, 0].set_ylim(-0.05, 1.05)
    grid[4, 0].set_ylim(bottom=0.0)
    _mode_legend(fig, results)
    md = results[names[0]].metadata
    fig.suptitle(
        f"Strategy comparison — {md.get('mission', '')}, ambient "
        f"{md.get('ambient_temperature_c', float('nan')):g} °C (dotted lines: towers reached)\n"
        f"{setting.text()}"
    )
    return save_figure(fig, path)


def _column_title(name: str, result: SimulationResult) -> str:
    summary = result.summary()
    peak = max(
        summary["peak_winding_temperature_front_c"], summary["peak_winding_temperature_rear_c"]
    )
    flange = max(
        summary["peak_housing_temperature_front_c"], summary["peak_housing_temperature_rear_c"]
    )
    return (
        f"{name}\npeak winding {peak:.1f} °C, flange {flange:.1f} °C, "
        f"max |ΔT| {summary['max_abs_winding_temperature_difference_k']:.1f} K, "
        f"{summary['mission_time_s']:.0f} s"
    )


def _draw_share(ax: Axes, result: SimulationResult) -> None:
    s = result.signals
    t = s["time_s"]
    ax.plot(t, s["front_share"], color=FRONT_COLOUR, lw=0.9, label="front share λ")
    if "servo_front_share" in s and np.any(np.isfinite(s["servo_front_share"])):
        ax.plot(
            t,
            s["servo_front_share"],
            color=FRONT_COLOUR,
            lw=0.7,
            ls=":",
            label="front share of the driving force (servo)",
        )
    if not np.any(np.isfinite(s["front_share"])):
        ax.text(
            0.5,
            0.5,
            "no unpowered braking (λ undefined)",
            ha="center",
            va="center",
            transform=ax.transAxes,
            fontsize=9,
            color="0.4",
        )


def _draw_resistor_energy(ax: Axes, result: SimulationResult) -> None:
    summary = result.summary()
    ax.plot(
        result.signals["time_s"],
        cumulative_energy_wh(result, "power_brake_resistor_w"),
        color=REAR_COLOUR,
        lw=1.2,
        label="energy into the brake resistor",
    )
    ax.text(
        0.98,
        0.05,
        f"resistor {summary['energy_dissipated_brake_resistor_wh']:.2f} Wh, "
        f"to battery {summary['energy_to_battery_wh']:.2f} Wh (audit)",
        transform=ax.transAxes,
        fontsize=8,
        ha="right",
        va="bottom",
        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
    )


def _mode_legend(fig: Figure, results: Mapping[str, SimulationResult]) -> None:
    present: set[int] = set()
    for r in results.values():
        present |= set(np.unique(r.signals["mode_code"]).astype(int).tolist())
    fig.legend(
        handles=[
            Patch(facecolor=c, alpha=MODE_ALPHA * 2.5, label=label)
            for code, (label, c) in MODE_STYLE.items()
            if code in present
        ],
        loc="outside lower center",
        ncols=max(len(present), 1),
        fontsize=9,
    )
