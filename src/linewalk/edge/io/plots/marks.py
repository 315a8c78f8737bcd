"""What a run's figures mark on their axes: the drive modes, the supervisor's escalations and
halts, the towers, the ΔT thresholds and the title."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Patch

from linewalk.edge.io.plots.setting import TemperatureLimits
from linewalk.running.sim.result import SimulationResult

#: mode_code → (label, shading colour), as recorded by the simulator (0 brake, 1 servo, 2 hold).
MODE_STYLE: dict[int, tuple[str, str]] = {
    0: ("braking unpowered", "#f4a261"),
    1: ("servo drive", "#8ecae6"),
    2: ("holding (clamped)", "#adb5bd"),
}
MODE_ALPHA = 0.18


# ---------------------------------------------------------------- run annotations


def tower_labels(result: SimulationResult) -> list[str]:
    """Tower labels ('#114', ...) from the span names '#114-#115' in the metadata."""
    spans: list[str] = list(result.metadata.get("span_names", []))
    if not spans:
        return []
    heads = [s.split("-#", 1)[0] for s in spans]
    tail = spans[-1].split("-#", 1)
    return [*heads, "#" + tail[1] if len(tail) == 2 else ""]


def tower_passing_times_s(result: SimulationResult) -> list[float]:
    """Time at which the robot first reaches each tower [s] (NaN if it never does)."""
    t = result.signals["time_s"]
    reach = np.maximum.accumulate(result.signals["position_m"])
    times = []
    for pos in result.metadata.get("tower_positions_m", []):
        k = int(np.searchsorted(reach, float(pos) - 1e-3))
        times.append(float(t[k]) if k < len(t) else float("nan"))
    return times


def shade_modes(ax: Axes, result: SimulationResult) -> None:
    """Shade the background by drive mode; a sample's mode holds over the step that ends there."""
    t = result.signals["time_s"]
    mode = result.signals["mode_code"]
    for code, (_, colour) in MODE_STYLE.items():
        mask = mode == code
        if np.any(mask):
            ax.fill_between(
                t,
                0.0,
                1.0,
                where=mask,
                step="pre",
                color=colour,
                alpha=MODE_ALPHA,
                linewidth=0.0,
                transform=ax.get_xaxis_transform(),
            )


#: escalation_code → (label, hatch), the supervisor's escalations as recorded by the simulator
ESCALATION_STYLE: dict[int, tuple[str, str]] = {
    1: ("braking above the continuous rating", "//"),
    2: ("powered braking (servo amplifiers)", "xx"),
    3: ("halting before a stretch it cannot pass", ".."),
}
HALT_COLOUR = "#c1121f"
#: check stretch kind → colour of its band on the profile (plot_envelope)
STRETCH_COLOURS = {
    "above_rating": "#ffd166",
    "powered_braking": "#f77f00",
    "cannot_proceed": HALT_COLOUR,
    "battery_reserve": "#6a040f",
    "brake_resistor_limit": "#9d4edd",
}


def mark_escalations(ax: Axes, result: SimulationResult, in_position: bool) -> None:
    """Hatch where the supervisor escalated; a red line where it halted the robot for good."""
    s = result.signals
    if "escalation_code" not in s:
        return
    xs = s["position_m"] if in_position else s["time_s"]
    code = s["escalation_code"]
    for value, (_, hatch) in ESCALATION_STYLE.items():
        mask = code == value
        if np.any(mask):
            ax.fill_between(
                xs,
                0.0,
                1.0,
                where=mask,
                step="pre",
                facecolor="none",
                edgecolor="0.35",
                hatch=hatch,
                linewidth=0.0,
                alpha=0.5,
                transform=ax.get_xaxis_transform(),
            )
    for ev in result.events:
        if ev.kind in ("cannot_proceed", "battery_reserve"):
            ax.axvline(ev.position_m if in_position else ev.time_s, color=HALT_COLOUR, lw=1.6)
            ax.text(
                ev.position_m if in_position else ev.time_s,
                0.5,
                f" {ev.kind}",
                transform=ax.get_xaxis_transform(),
                color=HALT_COLOUR,
                fontsize=8,
                rotation=90,
                va="center",
            )


def escalation_legend_handles(result: SimulationResult) -> list[Patch]:
    present = set(
        np.unique(result.signals.get("escalation_code", np.zeros(1))).astype(int).tolist()
    )
    return [
        Patch(facecolor="none", edgecolor="0.35", hatch=hatch, label=label)
        for code, (label, hatch) in ESCALATION_STYLE.items()
        if code in present
    ]


def mode_legend_handles(result: SimulationResult) -> list[Patch]:
    present = set(np.unique(result.signals["mode_code"]).astype(int).tolist())
    return [
        Patch(facecolor=c, alpha=MODE_ALPHA * 2.5, label=label)
        for code, (label, c) in MODE_STYLE.items()
        if code in present
    ]


def mark_towers_in_time(ax: Axes, result: SimulationResult, label: bool) -> None:
    """Dotted lines when the robot reaches each tower; tower labels along the top if ``label``."""
    for name, tp in zip(tower_labels(result), tower_passing_times_s(result), strict=False):
        if np.isfinite(tp):
            ax.axvline(tp, color="k", linestyle=":", linewidth=0.7, alpha=0.6)
            if label:
                ax.text(
                    tp,
                    1.01,
                    name,
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    va="bottom",
                    fontsize=8,
                )


def mark_towers_in_position(ax: Axes, result: SimulationResult, label: bool) -> None:
    """Tower lines at their arc positions and, if ``label``, span names between them."""
    positions = [float(p) for p in result.metadata.get("tower_positions_m", [])]
    names = tower_labels(result)
    spans = result.metadata.get("span_names", [])
    for i, pos in enumerate(positions):
        ax.axvline(pos, color="k", linestyle="-", linewidth=0.8, alpha=0.45)
        if label and i < len(names):
            ax.text(
                pos,
                1.01,
                names[i],
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=8,
            )
    if label:
        for i, span in enumerate(spans[: max(len(positions) - 1, 0)]):
            ax.text(
                0.5 * (positions[i] + positions[i + 1]),
                0.98,
                span,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="top",
                fontsize=7,
                color="0.3",
            )


def run_title(result: SimulationResult) -> str:
    """The mission, strategy, ambient and step of a run, for a figure's title."""
    md = result.metadata
    return (
        f"{md.get('mission', '')} — strategy '{md.get('strategy', '')}', ambient "
        f"{md.get('ambient_temperature_c', float('nan')):g} °C, step {md.get('step_s', float('nan')):g} s"
    )


def difference_limits(ax: Axes, limit_k: float | None, release_k: float | None) -> None:
    """The ±ΔT_max [K] and ±release [K] lines (each if given) and the zero line."""
    if limit_k is not None:
        for sign in (1.0, -1.0):
            ax.axhline(
                sign * limit_k,
                color="k",
                linestyle="--",
                linewidth=1.0,
                label=f"ΔT_max = ±{limit_k:g} K" if sign > 0 else None,
            )
    if release_k is not None:
        for sign in (1.0, -1.0):
            ax.axhline(
                sign * release_k,
                color="k",
                linestyle=":",
                linewidth=0.9,
                label=f"release ±{release_k:g} K" if sign > 0 else None,
            )
    ax.axhline(0.0, color="0.5", linewidth=0.6)


#: the colour of the windings' limit lines and of the flanges'
WINDING_LIMIT_COLOUR = "#9d0208"
FLANGE_LIMIT_COLOUR = "#bc6c25"


def mark_temperature_limits(
    ax: Axes, limits: TemperatureLimits, parts: tuple[str, ...] = ("winding", "flange")
) -> None:
    """Horizontal lines at the limits of ``parts`` (``winding``, ``flange``): each rated limit
    solid, each stop to cool dashed, labelled with its value [°C]."""
    colours = {"winding": WINDING_LIMIT_COLOUR, "flange": FLANGE_LIMIT_COLOUR}
    for part, kind, value_c, label in limits.lines():
        if part in parts:
            ax.axhline(
                value_c,
                color=colours[part],
                linestyle="-" if kind == "limit" else "--",
                linewidth=0.9,
                alpha=0.8,
                label=label,
            )
