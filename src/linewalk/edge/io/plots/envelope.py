"""The figure of ``linewalk check``: where the supervisor escalated or halted, against position,
with the check's stretches on the wire's profile."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes

from linewalk.edge.io.plots.figure import PROFILE_COLOUR, new_figure, save_figure
from linewalk.edge.io.plots.marks import (
    HALT_COLOUR,
    STRETCH_COLOURS,
    mark_escalations,
    mark_temperature_limits,
    mark_towers_in_position,
    run_title,
)
from linewalk.edge.io.plots.run import draw_temperature_traces
from linewalk.edge.io.plots.setting import RunSetting
from linewalk.running.sim.result import SimulationResult

if TYPE_CHECKING:
    from linewalk.core.line.section import LineSection
    from linewalk.running.planning.check import CheckResult


def plot_envelope(
    result: SimulationResult,
    check: CheckResult,
    path: str | Path,
    setting: RunSetting,
    line: LineSection | None = None,
) -> Path:
    """What the robot does where physics says no, against position: the wire's profile (the
    whole ``line`` if given) with the check's stretches (above the rating, powered braking,
    cannot proceed) and thermal stops; the speed with its reference band and the maximum; the
    winding and flange temperatures against their limits."""
    x = result.signals["position_m"]
    fig = new_figure(13.0, 10.5)
    ax_z, ax_v, ax_t = fig.subplots(3, 1, sharex=True, height_ratios=(3, 2, 2))
    _draw_stretches(ax_z, result, check, line)
    _draw_speed(ax_v, result)
    draw_temperature_traces(ax_t, result, x)
    mark_temperature_limits(ax_t, setting.limits)
    ax_t.set_ylabel("temperature [°C]")
    ax_t.set_xlabel("position along the wire (arc length) [m]")
    ax_t.legend(loc="upper left", fontsize=7, ncols=3)
    for ax in (ax_z, ax_v, ax_t):
        mark_escalations(ax, result, in_position=True)
        mark_towers_in_position(ax, result, label=ax is ax_z)
        ax.grid(True, alpha=0.3)
    verdict = check.lines()[-1]
    fig.suptitle(f"{run_title(result)}\n{setting.text()}\ncheck before departure — {verdict}")
    return save_figure(fig, path)


def _draw_stretches(
    ax: Axes, result: SimulationResult, check: CheckResult, line: LineSection | None
) -> None:
    """The wire's profile and the robot's path, the check's stretches as bands and its thermal
    stops as markers."""
    s = result.signals
    x = s["position_m"]
    if line is not None:
        grid = np.linspace(0.0, line.total_arc_length_m, 2000)
        ax.plot(
            grid,
            line.profile(grid).elevation_m,
            color=PROFILE_COLOUR,
            lw=1.0,
            label="wire (whole line)",
        )
    ax.plot(x, s["elevation_m"], color="k", lw=1.6, label="the robot's path")
    seen: set[str] = set()
    for st in check.stretches:
        if st.kind in STRETCH_COLOURS:
            label = st.kind.replace("_", " ") + ("" if st.reached else " (not reached)")
            ax.axvspan(
                st.start_m,
                st.end_m,
                color=STRETCH_COLOURS[st.kind],
                alpha=0.35 if st.reached else 0.12,
                label=None if label in seen else label,
            )
            seen.add(label)
        elif st.kind == "thermal_stop":
            z = float(np.interp(st.start_m, x, s["elevation_m"]))
            ax.plot(
                [st.start_m],
                [z],
                marker="v",
                color="#3a86ff",
                ms=9,
                ls="none",
                label=None if "thermal stop" in seen else "thermal stop",
            )
            seen.add("thermal stop")
    ax.set_ylabel("elevation [m]")
    ax.legend(loc="best", fontsize=8)


def _draw_speed(ax: Axes, result: SimulationResult) -> None:
    """The speed, the envelope's reference speed with its band, and the maximum speed."""
    s = result.signals
    x = s["position_m"]
    env = result.envelope
    ax.plot(x, s["speed_m_per_s"], color="k", lw=1.0, label="speed")
    if env is not None:
        k = np.clip(np.searchsorted(env.start_m, x, side="right") - 1, 0, len(env.start_m) - 1)
        ref = env.speed_m_per_s[k]
        tol = float(result.metadata.get("speed_tolerance", 0.1))
        ax.fill_between(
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
        ax.axhline(vmax, color=HALT_COLOUR, ls="--", lw=1.0, label="maximum speed")
    ax.set_ylabel("speed [m/s]")
    ax.legend(loc="upper right", fontsize=8)
