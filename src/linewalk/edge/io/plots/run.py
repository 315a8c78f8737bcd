"""Figures of one run: its temperatures against the limits, and its controls."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from linewalk.edge.io.plots.figure import (
    DIFFERENCE_COLOUR,
    FRONT_COLOUR,
    PROFILE_COLOUR,
    REAR_COLOUR,
    new_figure,
    save_figure,
)
from linewalk.edge.io.plots.marks import (
    difference_limits,
    escalation_legend_handles,
    mark_escalations,
    mark_temperature_limits,
    mark_towers_in_position,
    mark_towers_in_time,
    mode_legend_handles,
    run_title,
    shade_modes,
)
from linewalk.edge.io.plots.setting import RunSetting
from linewalk.running.sim.result import SimulationResult


def draw_temperature_traces(
    ax: Axes, result: SimulationResult, xs: np.ndarray, estimates: bool = False
) -> None:
    """Both windings (solid) and both flanges, the motors' housings (dotted), against ``xs``;
    with ``estimates``, the controller's estimates of the windings (thin dashed) if recorded."""
    s = result.signals
    for side, colour, role in (
        ("front", FRONT_COLOUR, "regenerative"),
        ("rear", REAR_COLOUR, "PWM resistor"),
    ):
        ax.plot(
            xs,
            s[f"winding_temperature_{side}_c"],
            color=colour,
            lw=1.4,
            label=f"{side} winding ({role})",
        )
        ax.plot(
            xs,
            s[f"housing_temperature_{side}_c"],
            color=colour,
            lw=1.0,
            ls=":",
            label=f"{side} flange",
        )
        estimate = f"estimated_winding_temperature_{side}_c"
        if estimates and estimate in s:
            ax.plot(
                xs,
                s[estimate],
                color=colour,
                lw=0.5,
                ls="--",
                alpha=0.5,
                label=f"{side} winding, controller's estimate",
            )


def plot_temperatures(
    result: SimulationResult,
    path: str | Path,
    setting: RunSetting,
    temperature_difference_limit_k: float | None = None,
    temperature_difference_release_k: float | None = None,
) -> Path:
    """:func:`temperatures_figure` written to ``path``."""
    fig = temperatures_figure(
        result, setting, temperature_difference_limit_k, temperature_difference_release_k
    )
    return save_figure(fig, path)


def temperatures_figure(
    result: SimulationResult,
    setting: RunSetting,
    temperature_difference_limit_k: float | None = None,
    temperature_difference_release_k: float | None = None,
) -> Figure:
    """Winding and flange temperatures of both motors against their limits, and
    ΔT = T_w,front − T_w,rear (paper Fig. 14-16).

    Left column against time, drive mode shaded; right column against position along the wire
    with the towers, span names and the elevation profile. The threshold lines ±ΔT_max [K]
    (and the release threshold) are drawn only for the 'paper' strategy and only if given.
    """
    s = result.signals
    t, x = s["time_s"], s["position_m"]
    fig = new_figure(15.0, 9.5)
    (ax_t, ax_x), (ax_dt, ax_dx) = fig.subplots(2, 2, sharex="col", height_ratios=(3, 2))
    is_paper = result.metadata.get("strategy") == "paper"
    limit = temperature_difference_limit_k if is_paper else None
    release = temperature_difference_release_k if is_paper else None
    for ax, xs in ((ax_t, t), (ax_x, x)):
        draw_temperature_traces(ax, result, xs, estimates=ax is ax_t)
        mark_temperature_limits(ax, setting.limits)
        ax.set_ylabel("temperature [°C]")
        ax.grid(True, alpha=0.3)
    for ax, xs in ((ax_dt, t), (ax_dx, x)):
        ax.plot(
            xs,
            s["winding_temperature_difference_k"],
            color=DIFFERENCE_COLOUR,
            lw=1.3,
            label="ΔT = T_w,front − T_w,rear",
        )
        difference_limits(ax, limit, release)
        ax.set_ylabel("ΔT winding front − rear [K]")
        ax.grid(True, alpha=0.3)
    for ax in (ax_t, ax_dt):
        shade_modes(ax, result)
        mark_escalations(ax, result, in_position=False)
        mark_towers_in_time(ax, result, label=ax is ax_t)
    for ax in (ax_x, ax_dx):
        mark_escalations(ax, result, in_position=True)
        mark_towers_in_position(ax, result, label=ax is ax_x)
    draw_elevation_profile(ax_x, result)
    ax_dt.set_xlabel("time [s]")
    ax_dx.set_xlabel("position along the wire (arc length) [m]")
    handles, labels = ax_t.get_legend_handles_labels()
    extra = mode_legend_handles(result) + escalation_legend_handles(result)
    fig.legend(
        handles + extra,
        labels + [h.get_label() for h in extra],
        loc="outside right upper",
        fontsize=8,
    )
    ax_dt.legend(loc="upper left", fontsize=8)
    fig.suptitle(f"Winding and flange temperatures — {run_title(result)}\n{setting.text()}")
    return fig


def draw_elevation_profile(ax: Axes, result: SimulationResult) -> None:
    """The robot's elevation against position on a right axis, kept to the lower part."""
    s = result.signals
    x, elevation = s["position_m"], s["elevation_m"]
    profile = ax.twinx()
    low = float(np.min(elevation))
    span = max(float(np.max(elevation)) - low, 1.0)
    profile.fill_between(x, low - 0.05 * span, elevation, color=PROFILE_COLOUR, alpha=0.12, lw=0.0)
    profile.plot(x, elevation, color=PROFILE_COLOUR, lw=0.9, alpha=0.8)
    profile.set_ylim(low - 0.05 * span, low + 2.2 * span)
    profile.set_ylabel("elevation of the robot [m]", color=PROFILE_COLOUR)
    profile.tick_params(axis="y", colors=PROFILE_COLOUR)


def plot_controls(result: SimulationResult, path: str | Path, setting: RunSetting) -> Path:
    """Speed, front share λ and rear duty u, armature currents, SOC and elevation against time."""
    s = result.signals
    t = s["time_s"]
    fig = new_figure(13.0, 12.0)
    ax_v, ax_l, ax_i, ax_soc, ax_z = fig.subplots(5, 1, sharex=True)
    ax_v.plot(t, s["speed_m_per_s"], color="k", lw=1.0, label="speed")
    ax_v.set_ylabel("speed [m/s]")
    ax_l.plot(t, s["front_share"], color=FRONT_COLOUR, lw=1.0, label="front share λ = T₁/T_total")
    ax_l.plot(t, s["rear_duty"], color=REAR_COLOUR, lw=1.0, label="rear chopper duty u")
    ax_l.set_ylabel("λ, u [-]")
    ax_l.set_ylim(-0.05, 1.05)
    ax_i.plot(t, s["current_front_a"], color=FRONT_COLOUR, lw=0.9, label="front, mean")
    ax_i.plot(t, s["current_rear_a"], color=REAR_COLOUR, lw=0.9, label="rear, mean")
    ax_i.plot(
        t,
        s["current_rms_front_a"],
        color=FRONT_COLOUR,
        lw=0.7,
        ls="--",
        alpha=0.7,
        label="front, RMS",
    )
    ax_i.plot(
        t, s["current_rms_rear_a"], color=REAR_COLOUR, lw=0.7, ls="--", alpha=0.7, label="rear, RMS"
    )
    ax_i.set_ylabel("armature current [A]")
    ax_soc.plot(t, s["state_of_charge"], color="#2a9d8f", lw=1.2, label="state of charge")
    ax_soc.set_ylabel("state of charge [-]")
    volts = ax_soc.twinx()
    volts.plot(t, s["battery_voltage_v"], color=PROFILE_COLOUR, lw=0.7, alpha=0.7)
    volts.set_ylabel("battery voltage [V]", color=PROFILE_COLOUR)
    volts.tick_params(axis="y", colors=PROFILE_COLOUR)
    ax_soc.plot([], [], color=PROFILE_COLOUR, lw=0.7, label="battery voltage (right axis)")
    ax_z.plot(t, s["elevation_m"], color=PROFILE_COLOUR, lw=1.2, label="elevation of the robot")
    ax_z.set_ylabel("elevation [m]")
    slope = ax_z.twinx()
    slope.plot(t, s["slope_angle_deg"], color="#e9c46a", lw=0.8)
    slope.set_ylabel("slope angle [°] (> 0 uphill)", color="#b8860b")
    slope.tick_params(axis="y", colors="#b8860b")
    ax_z.plot([], [], color="#e9c46a", lw=0.8, label="slope angle (right axis)")
    ax_z.set_xlabel("time [s]")
    for ax in (ax_v, ax_l, ax_i, ax_soc, ax_z):
        shade_modes(ax, result)
        mark_escalations(ax, result, in_position=False)
        mark_towers_in_time(ax, result, label=ax is ax_v)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncols=2)
    handles = mode_legend_handles(result) + escalation_legend_handles(result)
    ax_v.legend(
        ax_v.get_legend_handles_labels()[0] + handles,
        ax_v.get_legend_handles_labels()[1] + [h.get_label() for h in handles],
        loc="upper right",
        fontsize=8,
        ncols=4,
    )
    fig.suptitle(f"Controls — {run_title(result)}\n{setting.text()}")
    return save_figure(fig, path)
