"""The strategy comparison's figure. Split out of :mod:`linewalk.edge.io.plots`."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.patches import Patch

from linewalk.edge.io.plots_common import (
    DIFFERENCE_COLOUR,
    FRONT_COLOUR,
    MODE_ALPHA,
    MODE_STYLE,
    REAR_COLOUR,
    _difference_limits,
    _figure,
    _save,
    mark_towers_in_time,
    shade_modes,
)
from linewalk.running.sim.result import SimulationResult


def cumulative_energy_wh(result: SimulationResult, power_signal: str) -> np.ndarray:
    """Cumulative energy of a recorded power [Wh]; a sample's power is the mean over the step
    ending there, so E_k = Σ_{j≤k} P_j·(t_j − t_{j−1}), which closes with the energy audit."""
    t = result.signals["time_s"]
    p = np.nan_to_num(result.signals[power_signal], nan=0.0)
    steps = np.diff(t, prepend=t[:1])
    return np.cumsum(p * steps) / 3600.0


def plot_compare(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    temperature_difference_limit_k: float | None = None,
) -> Path:
    """Strategies side by side (one column each, shared axes per row): winding temperatures,
    ΔT, λ, u, cumulative energy in the brake resistor [Wh] and state of charge, against time."""
    if not results:
        raise ValueError("plot_compare needs at least one result")
    names = list(results)
    rows = ("temperature", "difference", "share", "duty", "resistor", "soc")
    fig = _figure(5.2 * len(names) + 1.0, 14.0)
    grid = np.asarray(fig.subplots(len(rows), len(names), sharex=True, sharey="row", squeeze=False))
    for j, name in enumerate(names):
        r = results[name]
        s = r.signals
        t = s["time_s"]
        summary = r.summary()
        peak_front = summary["peak_winding_temperature_front_c"]
        peak_rear = summary["peak_winding_temperature_rear_c"]
        ax = grid[0, j]
        ax.plot(
            t, s["winding_temperature_front_c"], color=FRONT_COLOUR, lw=1.2, label="front winding"
        )
        ax.plot(t, s["winding_temperature_rear_c"], color=REAR_COLOUR, lw=1.2, label="rear winding")
        ax.set_title(
            f"{name}\npeak {max(peak_front, peak_rear):.1f} °C, "
            f"max |ΔT| {summary['max_abs_winding_temperature_difference_k']:.1f} K, "
            f"{summary['mission_time_s']:.0f} s",
            fontsize=10,
        )
        ax = grid[1, j]
        ax.plot(
            t,
            s["winding_temperature_difference_k"],
            color=DIFFERENCE_COLOUR,
            lw=1.1,
            label="ΔT front − rear",
        )
        _difference_limits(ax, temperature_difference_limit_k if name == "paper" else None, None)
        grid[2, j].plot(t, s["front_share"], color=FRONT_COLOUR, lw=0.9, label="front share λ")
        if "servo_front_share" in s and np.any(np.isfinite(s["servo_front_share"])):
            grid[2, j].plot(
                t,
                s["servo_front_share"],
                color=FRONT_COLOUR,
                lw=0.7,
                ls=":",
                label="front share of the driving force (servo)",
            )
        if not np.any(np.isfinite(s["front_share"])):
            grid[2, j].text(
                0.5,
                0.5,
                "no unpowered braking (λ undefined)",
                ha="center",
                va="center",
                transform=grid[2, j].transAxes,
                fontsize=9,
                color="0.4",
            )
        grid[3, j].plot(t, s["rear_duty"], color=REAR_COLOUR, lw=0.9, label="rear duty u")
        grid[4, j].plot(
            t,
            cumulative_energy_wh(r, "power_brake_resistor_w"),
            color=REAR_COLOUR,
            lw=1.2,
            label="energy into the brake resistor",
        )
        grid[4, j].text(
            0.98,
            0.05,
            f"resistor {summary['energy_dissipated_brake_resistor_wh']:.2f} Wh, "
            f"to battery {summary['energy_to_battery_wh']:.2f} Wh (audit)",
            transform=grid[4, j].transAxes,
            fontsize=8,
            ha="right",
            va="bottom",
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
        )
        grid[5, j].plot(t, s["state_of_charge"], color="#2a9d8f", lw=1.2, label="state of charge")
        for i in range(len(rows)):
            shade_modes(grid[i, j], r)
            mark_towers_in_time(grid[i, j], r, label=False)
            grid[i, j].grid(True, alpha=0.3)
        grid[-1, j].set_xlabel("time [s]")
    for i, label in enumerate(
        (
            "winding temperature [°C]",
            "ΔT front − rear [K]",
            "front share λ [-]",
            "rear duty u [-]",
            "brake resistor energy [Wh]",
            "state of charge [-]",
        )
    ):
        grid[i, 0].set_ylabel(label)
        grid[i, 0].legend(loc="upper left", fontsize=8)
    grid[2, 0].set_ylim(-0.05, 1.05)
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
        ncols=len(present),
        fontsize=9,
    )
    md = results[names[0]].metadata
    fig.suptitle(
        f"Strategy comparison — {md.get('mission', '')}, ambient "
        f"{md.get('ambient_temperature_c', float('nan')):g} °C (dotted lines: towers reached)"
    )
    return _save(fig, path)
