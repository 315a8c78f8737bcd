"""Figures of a run, a strategy comparison and the motor curves (PNG, matplotlib Agg).

matplotlib is imported only here. Figures are drawn on :class:`matplotlib.figure.Figure`
objects with the Agg canvas, never through pyplot's global state, so nothing is shown and the
caller's backend is left alone. Every function writes one file and returns its path.

- :func:`plot_temperatures` — winding temperatures and their difference, against time and
  position (paper Fig. 14-16), with the drive mode shaded and the towers marked;
- :func:`plot_controls` — speed, front share λ, rear duty u, currents, SOC, elevation;
- :func:`plot_compare` — strategies side by side;
- :func:`plot_envelope` — where the supervisor escalated or halted, with the check's stretches;
- :func:`plot_derating` — k_A and k_M against ambient for several mountings (paper Fig. 7);
- :func:`plot_heating` — winding temperature for constant currents (paper Fig. 5).

The figures live in :mod:`linewalk.edge.io.plots_run` (one run), :mod:`linewalk.edge.io.plots_compare`,
:mod:`linewalk.edge.io.plots_motor` and what they share in :mod:`linewalk.edge.io.plots_common`; every
name is importable from here as before.
"""

from __future__ import annotations

from linewalk.edge.io.plots_common import (
    DIFFERENCE_COLOUR,
    DPI,
    ESCALATION_STYLE,
    FRONT_COLOUR,
    HALT_COLOUR,
    MODE_ALPHA,
    MODE_STYLE,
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
    tower_labels,
    tower_passing_times_s,
)
from linewalk.edge.io.plots_compare import cumulative_energy_wh, plot_compare
from linewalk.edge.io.plots_motor import plot_derating, plot_heating
from linewalk.edge.io.plots_run import plot_controls, plot_envelope, plot_temperatures

__all__ = [
    "DIFFERENCE_COLOUR",
    "DPI",
    "ESCALATION_STYLE",
    "FRONT_COLOUR",
    "HALT_COLOUR",
    "MODE_ALPHA",
    "MODE_STYLE",
    "PROFILE_COLOUR",
    "REAR_COLOUR",
    "STRETCH_COLOURS",
    "_difference_limits",
    "_figure",
    "_save",
    "_title",
    "cumulative_energy_wh",
    "escalation_legend_handles",
    "mark_escalations",
    "mark_towers_in_position",
    "mark_towers_in_time",
    "mode_legend_handles",
    "plot_compare",
    "plot_controls",
    "plot_derating",
    "plot_envelope",
    "plot_heating",
    "plot_temperatures",
    "shade_modes",
    "tower_labels",
    "tower_passing_times_s",
]
