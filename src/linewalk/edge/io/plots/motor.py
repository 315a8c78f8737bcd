"""The motor curves' figures: derating and heating (``linewalk derating``, ``linewalk heating``),
each title naming the wind and sun its curves were computed in."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from linewalk.core.params.records import MotorParams
from linewalk.edge.io.export import derating_table, heating_table
from linewalk.edge.io.plots.figure import new_figure, save_figure

#: the conditions of a motor curve without wind or sun: the datasheet's own
STILL_AIR = "still air, no sun (the datasheet's R_th2)"

# ---------------------------------------------------------------- motor curves


def plot_derating(
    motor: MotorParams,
    path: str | Path,
    mountings: Sequence[float] = (1.0, 0.5),
    table: pd.DataFrame | None = None,
    motor_speed_rad_per_s: float | None = None,
    conditions: str = STILL_AIR,
) -> Path:
    """k_A = I_N(T_A)/I_N(25 °C) and k_M = M_N(T_A)/M_N(25 °C) against ambient (paper Fig. 7).

    One line per mounting factor f (R_th2,mod = f·R_th2); the paper's printed eq. 9 is dashed.
    ``table`` is a :func:`linewalk.edge.io.export.derating_table`; computed over −30…140 °C if None
    (in still air); ``conditions`` names the wind and sun the table was computed in (title).
    """
    if table is None:
        table = derating_table(
            motor, mountings, np.arange(-30.0, 140.0 + 1e-9, 1.0), motor_speed_rad_per_s
        )
    fig = new_figure(13.0, 5.5)
    ax_a, ax_m = fig.subplots(1, 2, sharex=True)
    colours = ["#264653", "#e76f51", "#2a9d8f", "#f4a261", "#6a4c93", "#8d99ae"]
    ref_a = (
        float(table["rated_current_a"].iloc[0] / table["k_a"].iloc[0])
        if table["k_a"].iloc[0]
        else 1.0
    )
    ref_m = (
        float(table["rated_torque_n_m"].iloc[0] / table["k_m"].iloc[0])
        if table["k_m"].iloc[0]
        else 1.0
    )
    factor_col = "housing_ambient_thermal_resistance_factor"
    for k, (factor, group) in enumerate(table.groupby(factor_col, sort=False)):
        c = colours[k % len(colours)]
        ta = group["ambient_temperature_c"]
        ax_a.plot(
            ta,
            group["k_a"],
            color=c,
            lw=1.6,
            label=f"R_th2,mod = {factor:g}·R_th2 (model, with P₀)",
        )
        ax_a.plot(
            ta,
            group["paper_eq9_rated_current_a"] / motor.nominal_current_a,
            color=c,
            lw=0.9,
            ls="--",
            label=f"R_th2,mod = {factor:g}·R_th2 (paper eq. 9 as printed)",
        )
        ax_m.plot(ta, group["k_m"], color=c, lw=1.6, label=f"R_th2,mod = {factor:g}·R_th2")
    for ax, name, ref, unit in (
        (ax_a, "k_A = I_N(T_A) / I_N(25 °C)", ref_a, "A"),
        (ax_m, "k_M = M_N(T_A) / M_N(25 °C)", ref_m, "N·m"),
    ):
        ax.axhline(1.0, color="0.5", lw=0.7)
        ax.axvline(25.0, color="0.5", lw=0.7, ls=":")
        ax.set_xlabel("ambient temperature T_A [°C]")
        ax.set_ylabel(name + " [-]")
        ax.set_xlim(
            float(table["ambient_temperature_c"].min()), float(table["ambient_temperature_c"].max())
        )
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        secondary = ax.secondary_yaxis(
            "right", functions=(lambda k, r=ref: k * r, lambda v, r=ref: v / r)
        )
        secondary.set_ylabel(
            ("rated current I_N" if unit == "A" else "rated torque M_N") + f" [{unit}]"
        )
    fig.suptitle(_derating_title(motor, table, ref_a, conditions), fontsize=10)
    return save_figure(fig, path)


def _derating_title(motor: MotorParams, table: pd.DataFrame, ref_a: float, conditions: str) -> str:
    p0 = float(table["no_load_loss_w"].iloc[0])
    return (
        f"Derating of {motor.name}: T_max = {motor.max_winding_temperature_c:g} °C, "
        f"R_th1 = {motor.thermal_resistance_winding_housing_k_per_w:g} K/W, "
        f"R_th2 = {motor.thermal_resistance_housing_ambient_k_per_w:g} K/W, "
        f"P₀ = {p0:.2f} W; I_N(25 °C) = {ref_a:.3f} A modelled, "
        f"{motor.nominal_current_a:g} A datasheet\n{conditions}"
    )


def plot_heating(
    motor: MotorParams,
    path: str | Path,
    currents_a: Sequence[float],
    ambient_c: float,
    duration_s: float = 7200.0,
    table: pd.DataFrame | None = None,
    motor_speed_rad_per_s: float | None = None,
    mounting_factor: float = 1.0,
    conditions: str = STILL_AIR,
) -> Path:
    """Winding temperature against time for constant RMS currents, with T_max (paper Fig. 5);
    ``conditions`` names the wind and sun ``table`` was computed in (title).

    Currents at or above the runaway current (no steady state) are dashed and labelled so.
    ``table`` is a :func:`linewalk.edge.io.export.heating_table`; computed (2 s steps) if None.
    """
    if table is None:
        table = heating_table(
            motor, currents_a, ambient_c, duration_s, 2.0, mounting_factor, motor_speed_rad_per_s
        )
    fig = new_figure(11.0, 6.5)
    ax = fig.subplots()
    t_max = motor.max_winding_temperature_c
    runaway_a = float(table["runaway_current_a"].iloc[0])
    cmap_colours = ["#264653", "#2a9d8f", "#e9c46a", "#f4a261", "#e76f51", "#9d0208", "#6a4c93"]
    top = t_max + 40.0
    for k, (current, group) in enumerate(table.groupby("current_a", sort=False)):
        c = cmap_colours[k % len(cmap_colours)]
        runaway = bool(group["runaway"].iloc[0])
        tw = group["winding_temperature_c"].to_numpy()
        label = f"I = {current:g} A" + (" — thermal runaway, no steady state" if runaway else "")
        crossing = np.nonzero(tw >= t_max)[0]
        if crossing.size:
            label += f", reaches T_max at {group['time_s'].iloc[crossing[0]]:.0f} s"
        if not runaway:
            steady = float(group["steady_winding_temperature_c"].iloc[0])
            label += f", steady {steady:.1f} °C"
        ax.plot(group["time_s"], tw, color=c, lw=1.6, ls="--" if runaway else "-", label=label)
        top = max(top, min(float(np.nanmax(tw)), t_max + 120.0) + 5.0)
    ax.axhline(t_max, color="k", lw=1.2, ls="-.", label=f"T_max = {t_max:g} °C")
    ax.axhline(ambient_c, color="0.5", lw=0.7, ls=":", label=f"ambient {ambient_c:g} °C")
    ax.set_ylim(min(ambient_c, float(table["winding_temperature_c"].min())) - 5.0, top)
    ax.set_xlim(0.0, float(table["time_s"].max()))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("winding temperature [°C]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    p0 = float(table["no_load_loss_w"].iloc[0])
    ax.set_title(
        f"Heating of {motor.name} at constant current: ambient {ambient_c:g} °C, "
        f"R_th2,mod = {mounting_factor:g}·R_th2, P₀ = {p0:.2f} W, runaway above "
        f"{runaway_a:.2f} A\n{conditions}",
        fontsize=10,
    )
    return save_figure(fig, path)
