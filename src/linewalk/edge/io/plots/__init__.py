"""Figures of a run, a strategy comparison, the motor curves, a plan, a start window and a
sweep (PNG, matplotlib Agg).

matplotlib is imported only in this package. Every function writes one file and returns its
path. A figure's title names what its run assumed (weather, wire); every temperature axis
draws the limits it is judged against (:class:`linewalk.edge.io.plots.setting.TemperatureLimits`).

- :func:`plot_temperatures` — winding and flange temperatures and the windings' difference,
  against time and position (paper Fig. 14-16), with the drive mode shaded and the towers marked;
- :func:`plot_controls` — speed, front share λ, rear duty u, currents, SOC, elevation;
- :func:`plot_compare` — strategies side by side;
- :func:`plot_envelope` — where the supervisor escalated or halted, with the check's stretches;
- :func:`plot_derating` — k_A and k_M against ambient for several mountings (paper Fig. 7);
- :func:`plot_heating` — winding temperature for constant currents (paper Fig. 5).
- :func:`~linewalk.edge.io.plots.plan.plot_plan` — the offline optimum (``linewalk plan``);
- :func:`~linewalk.edge.io.plots.window.plot_start_window` — the start window (``linewalk window``).

The modules: :mod:`~linewalk.edge.io.plots.run` (one run), :mod:`~linewalk.edge.io.plots.compare`,
:mod:`~linewalk.edge.io.plots.envelope` (``linewalk check``), :mod:`~linewalk.edge.io.plots.plan`,
:mod:`~linewalk.edge.io.plots.motor`, :mod:`~linewalk.edge.io.plots.window` (``linewalk window``),
:mod:`~linewalk.edge.io.plots.sweep` (``linewalk sweep-report``); what they draw with in
:mod:`~linewalk.edge.io.plots.figure` (the figure, its file, the colours) and
:mod:`~linewalk.edge.io.plots.marks` (a run's modes, escalations, towers and thresholds).
"""

from __future__ import annotations

from linewalk.edge.io.plots.compare import cumulative_energy_wh, plot_compare
from linewalk.edge.io.plots.envelope import plot_envelope
from linewalk.edge.io.plots.motor import plot_derating, plot_heating
from linewalk.edge.io.plots.run import plot_controls, plot_temperatures

__all__ = [
    "cumulative_energy_wh",
    "plot_compare",
    "plot_controls",
    "plot_derating",
    "plot_envelope",
    "plot_heating",
    "plot_temperatures",
]
