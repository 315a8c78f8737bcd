"""Figures of one run: temperatures, controls, and the envelope the supervisor enforced. Split
out of :mod:`linewalk.edge.io.plots`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from linewalk.edge.io.plots_common import (
    DIFFERENCE_COLOUR,
    FRONT_COLOUR,
    HALT_COLOUR,
    PROFILE_COLOUR,
    REAR_COLOUR,
    STRETCH_COLOURS,
    _difference_limits,
    _figure,
    _save,
    _title,
    escalation_legend_handles,
    mark_escalations,
    mark_towers_in_position,
    mark_towers_in_time,
    mode_legend_handles,
    shade_modes,
)
from linewalk.running.sim.result import SimulationResult

if TYPE_CHECKING:
    from linewalk.core.line.section import LineSection
    from linewalk.running.planning.check import CheckResult


# ---------------------------------------------------------------- one run


def plot_temperatures(
    result: SimulationResult,
    path: str | Path,
    temperature_difference_limit_k: float | None = None,
    temperature_difference_release_k: float | None = None,
) -> Path:
    """Winding temperatures of both motors and ΔT = T_w,front − T_w,rear (paper Fig. 14-16).

    Left column against time, drive mode shaded; right column against position along the wire
    with the towers, span names and the elevation profile. The threshold lines ±ΔT_max [K]
    (and the release threshold) are drawn only for the 'paper' strategy and only if given.
    """
    s = result.signals
    t, x = s["time_s"], s["position_m"]
    fig = _figure(15.0, 8.5)
    axes = fig.subplots(2, 2, sharex="col", height_ratios=(3, 2))
    (ax_t, ax_x), (ax_dt, ax_dx) = axes
    is_paper = result.metadata.get("strategy") == "paper"
    limit = temperature_difference_limit_k if is_paper else None
    release = temperature_difference_release_k if is_paper else None
    for ax, xs in ((ax_t, t), (ax_x, x)):
        ax.plot(
            xs,
            s["winding_temperature_front_c"],
            color=FRONT_COLOUR,
            lw=1.4,
            label="front winding (regenerative)",
        )
        ax.plot(
            xs,
            s["winding_temperature_rear_c"],
            color=REAR_COLOUR,
            lw=1.4,
            label="rear winding (PWM resistor)",
        )
        if ax is ax_t and "estimated_winding_temperature_front_c" in s:
            ax.plot(
                xs,
                s["estimated_winding_temperature_front_c"],
                color=FRONT_COLOUR,
                lw=0.5,
                ls="--",
                alpha=0.5,
                label="front, controller's estimate",
            )
            ax.plot(
                xs,
                s["estimated_winding_temperature_rear_c"],
                color=REAR_COLOUR,
                lw=0.5,
                ls="--",
                alpha=0.5,
                label="rear, controller's estimate",
            )
        ax.set_ylabel("winding temperature [°C]")
        ax.grid(True, alpha=0.3)
    diff = s["winding_temperature_difference_k"]
    for ax, xs in ((ax_dt, t), (ax_dx, x)):
        ax.plot(xs, diff, color=DIFFERENCE_COLOUR, lw=1.3, label="ΔT = T_w,front − T_w,rear")
        _difference_limits(ax, limit, release)
        ax.set_ylabel("ΔT winding front − rear [K]")
        ax.grid(True, alpha=0.3)
    for ax in (ax_t, ax_dt):
        shade_modes(ax, result)
        mark_escalations(ax, result, in_position=False)
        mark_towers_in_time(ax, result, label=ax is ax_t)
    for ax in (ax_x, ax_dx):
        mark_escalations(ax, result, in_position=True)
        mark_towers_in_position(ax, result, label=ax is ax_x)
    profile = ax_x.twinx()
    elevation = s["elevation_m"]
    low = float(np.min(elevation))
    span = max(float(np.max(elevation)) - low, 1.0)
    profile.fill_between(x, low - 0.05 * span, elevation, color=PROFILE_COLOUR, alpha=0.12, lw=0.0)
    profile.plot(x, elevation, color=PROFILE_COLOUR, lw=0.9, alpha=0.8)
    profile.set_ylim(low - 0.05 * span, low + 2.2 * span)  # the profile keeps to the lower part
    profile.set_ylabel("elevation of the robot [m]", color=PROFILE_COLOUR)
    profile.tick_params(axis="y", colors=PROFILE_COLOUR)
    ax_dt.set_xlabel("time [s]")
    ax_dx.set_xlabel("position along the wire (arc length) [m]")
    handles, labels = ax_t.get_legend_handles_labels()
    extra = mode_legend_handles(result) + escalation_legend_handles(result)
    ax_t.legend(
        handles + extra,
        labels + [h.get_label() for h in extra],
        loc="upper left",
        fontsize=8,
        ncols=2,
    )
    ax_x.plot([], [], color=PROFILE_COLOUR, lw=0.9, label="wire profile: elevation (right axis)")
    ax_x.legend(loc="upper left", fontsize=8, bbox_to_anchor=(0.0, 0.93))
    ax_dt.legend(loc="upper left", fontsize=8)
    fig.suptitle("Winding temperatures — " + _title(result))
    return _save(fig, path)


def plot_controls(result: SimulationResult, path: str | Path) -> Path:
    """Speed, front share λ and rear duty u, armature currents, SOC and elevation against time."""
    s = result.signals
    t = s["time_s"]
    fig = _figure(13.0, 12.0)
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
    fig.suptitle("Controls — " + _title(result))
    return _save(fig, path)


def plot_envelope(
    result: SimulationResult, check: CheckResult, path: str | Path, line: LineSection | None = None
) -> Path:
    """What the robot does where physics says no, against position: the wire's profile (the
    whole ``line`` if given) with the check's stretches (above the rating, powered braking,
    cannot proceed) and thermal stops; the speed with its reference band and the maximum; the
    winding and housing temperatures."""
    s = result.signals
    x = s["position_m"]
    fig = _figure(13.0, 10.0)
    ax_z, ax_v, ax_t = fig.subplots(3, 1, sharex=True, height_ratios=(3, 2, 2))
    env = result.envelope
    if line is not None:
        grid = np.linspace(0.0, line.total_arc_length_m, 2000)
        ax_z.plot(
            grid,
            line.profile(grid).elevation_m,
            color=PROFILE_COLOUR,
            lw=1.0,
            label="wire (whole line)",
        )
    ax_z.plot(x, s["elevation_m"], color="k", lw=1.6, label="the robot's path")
    seen: set[str] = set()
    for st in check.stretches:
        if st.kind in STRETCH_COLOURS:
            label = st.kind.replace("_", " ") + ("" if st.reached else " (not reached)")
            ax_z.axvspan(
                st.start_m,
                st.end_m,
                color=STRETCH_COLOURS[st.kind],
                alpha=0.35 if st.reached else 0.12,
                label=None if label in seen else label,
            )
            seen.add(label)
        elif st.kind == "thermal_stop":
            z = float(np.interp(st.start_m, x, s["elevation_m"]))
            ax_z.plot(
                [st.start_m],
                [z],
                marker="v",
                color="#3a86ff",
                ms=9,
                ls="none",
                label=None if "thermal stop" in seen else "thermal stop",
            )
            seen.add("thermal stop")
    ax_z.set_ylabel("elevation [m]")
    ax_z.legend(loc="best", fontsize=8)
    ref = (
        env.speed_m_per_s[
            np.clip(np.searchsorted(env.start_m, x, side="right") - 1, 0, len(env.start_m) - 1)
        ]
        if env is not None
        else None
    )
    ax_v.plot(x, s["speed_m_per_s"], color="k", lw=1.0, label="speed")
    if ref is not None:
        tol = float(result.metadata.get("speed_tolerance", 0.1))
        ax_v.fill_between(
            x,
            ref,
            ref * (1.0 + tol),
            step="pre",
            color="#2a9d8f",
            alpha=0.25,
            label=f"reference speed and its {tol:.0%} band",
        )
    vmax = float(result.metadata.get("max_speed_m_per_s", math.nan))
    if np.isfinite(vmax):
        ax_v.axhline(vmax, color=HALT_COLOUR, ls="--", lw=1.0, label="maximum speed")
    ax_v.set_ylabel("speed [m/s]")
    ax_v.legend(loc="upper right", fontsize=8)
    ax_t.plot(
        x, s["winding_temperature_front_c"], color=FRONT_COLOUR, lw=1.2, label="front winding"
    )
    ax_t.plot(x, s["winding_temperature_rear_c"], color=REAR_COLOUR, lw=1.2, label="rear winding")
    ax_t.plot(
        x,
        s["housing_temperature_front_c"],
        color=FRONT_COLOUR,
        lw=0.8,
        ls=":",
        label="front housing (flange)",
    )
    ax_t.plot(
        x,
        s["housing_temperature_rear_c"],
        color=REAR_COLOUR,
        lw=0.8,
        ls=":",
        label="rear housing (flange)",
    )
    ax_t.set_ylabel("temperature [°C]")
    ax_t.set_xlabel("position along the wire (arc length) [m]")
    ax_t.legend(loc="upper left", fontsize=8, ncols=2)
    for ax in (ax_z, ax_v, ax_t):
        mark_escalations(ax, result, in_position=True)
        mark_towers_in_position(ax, result, label=ax is ax_z)
        ax.grid(True, alpha=0.3)
    verdict = check.lines()[-1]
    fig.suptitle(f"{_title(result)}\ncheck before departure — {verdict}")
    return _save(fig, path)
