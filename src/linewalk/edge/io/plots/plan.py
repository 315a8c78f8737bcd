"""The figure of ``linewalk plan``: the offline optimum's trajectory against position — the wire
with where the plan brakes, the winding and flange temperatures against their limits, the
windings' difference against the plan's bound, and the currents."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes

from linewalk.control.optimal.offline_result import OfflineResult
from linewalk.core.line.section import LineSection
from linewalk.edge.io.plots.figure import (
    DIFFERENCE_COLOUR,
    FRONT_COLOUR,
    PROFILE_COLOUR,
    REAR_COLOUR,
    new_figure,
    save_figure,
)
from linewalk.edge.io.plots.marks import MODE_ALPHA, MODE_STYLE, mark_temperature_limits
from linewalk.edge.io.plots.setting import RunSetting


def boundary_positions_m(result: OfflineResult) -> np.ndarray:
    """The plan's boundaries [m]: each segment's start and the last one's end (N + 1)."""
    start, length = result.position_m, result.segment_length_m
    return np.append(start, start[-1] + length[-1])


def plot_plan(
    result: OfflineResult, line: LineSection, path: str | Path, setting: RunSetting, name: str
) -> Path:
    """The offline optimum of mission ``name`` on ``line`` (see the module's docstring)."""
    fig = new_figure(13.0, 11.0)
    ax_z, ax_t, ax_d, ax_i = fig.subplots(4, 1, sharex=True, height_ratios=(2, 3, 2, 2))
    x = boundary_positions_m(result)
    _draw_profile(ax_z, result, line)
    for side, colour, winding, flange in (
        (
            "front",
            FRONT_COLOUR,
            result.winding_temperature_front_c,
            result.housing_temperature_front_c,
        ),
        ("rear", REAR_COLOUR, result.winding_temperature_rear_c, result.housing_temperature_rear_c),
    ):
        ax_t.plot(x, winding, color=colour, lw=1.4, label=f"{side} winding")
        ax_t.plot(x, flange, color=colour, lw=1.0, ls=":", label=f"{side} flange")
    mark_temperature_limits(ax_t, setting.limits)
    ax_t.set_ylabel("temperature [°C]")
    ax_t.legend(loc="upper left", fontsize=7, ncols=3)
    difference = result.winding_temperature_front_c - result.winding_temperature_rear_c
    ax_d.plot(x, difference, color=DIFFERENCE_COLOUR, lw=1.3, label="ΔT = T_w,front − T_w,rear")
    for sign in (1.0, -1.0):
        ax_d.axhline(
            sign * result.bound_k,
            color="k",
            ls="--",
            lw=1.0,
            label=f"the plan's bound ±{result.bound_k:g} K" if sign > 0 else None,
        )
    ax_d.axhline(0.0, color="0.5", lw=0.6)
    ax_d.set_ylabel("ΔT front − rear [K]")
    ax_d.legend(loc="upper left", fontsize=8)
    starts = result.position_m
    ax_i.step(
        starts,
        result.front_current_a,
        where="post",
        color=FRONT_COLOUR,
        lw=1.0,
        label="front current",
    )
    ax_i.step(
        starts,
        result.rear_mean_current_a,
        where="post",
        color=REAR_COLOUR,
        lw=1.0,
        label="rear mean current",
    )
    ax_i.set_ylabel("armature current [A]")
    ax_i.set_xlabel("position along the wire (arc length) [m]")
    ax_i.legend(loc="upper left", fontsize=8)
    for ax in (ax_z, ax_t, ax_d, ax_i):
        _shade_braking(ax, result)
        ax.grid(True, alpha=0.3)
    fig.suptitle(
        f"Offline optimum — {name}, ambient {result.ambient_c:g} °C, bound {result.bound_k:g} K: "
        f"{result.energy_to_battery_wh:.3f} Wh to the battery, max |ΔT| "
        f"{result.max_abs_winding_temperature_difference_k:.2f} K, grid {result.grid_m:g} m\n"
        f"{setting.text()}"
    )
    return save_figure(fig, path)


def _draw_profile(ax: Axes, result: OfflineResult, line: LineSection) -> None:
    """The wire's elevation over the planned route, the towers as lines."""
    x = boundary_positions_m(result)
    grid = np.linspace(float(x[0]), float(x[-1]), 1000)
    ax.plot(grid, line.profile(grid).elevation_m, color=PROFILE_COLOUR, lw=1.2, label="wire")
    for tower in line.tower_arc_positions_m:
        if x[0] <= tower <= x[-1]:
            ax.axvline(float(tower), color="k", lw=0.8, alpha=0.45)
    ax.set_ylabel("elevation [m]")
    ax.legend(loc="upper right", fontsize=8)


def _shade_braking(ax: Axes, result: OfflineResult) -> None:
    """Shade each run of segments the plan brakes unpowered on, and each it drives (servo)."""
    braking = result.braking.astype(bool)
    ends = result.position_m + result.segment_length_m
    cuts = np.flatnonzero(np.diff(braking.astype(int))) + 1
    for first, last in zip(np.r_[0, cuts], np.r_[cuts, len(braking)], strict=True):
        _, colour = MODE_STYLE[0 if braking[first] else 1]
        start, end = float(result.position_m[first]), float(ends[last - 1])
        ax.axvspan(start, end, color=colour, alpha=MODE_ALPHA, lw=0.0)
