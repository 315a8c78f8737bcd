"""Several strategies over one mission: one simulation each, side by side.

``linewalk compare`` runs this and writes each run's files and the comparison report
(:mod:`linewalk.edge.io.report`); ``linewalk.compare`` is this function.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from linewalk.core.mission import Mission
from linewalk.core.params.base import ParameterError, unknown_name
from linewalk.core.params.mission import STRATEGIES, run_ambient_c
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

if TYPE_CHECKING:
    import pandas as pd

#: the strategies that need an optional library: strategy → (module, the extra that has it)
STRATEGY_NEEDS = {"offline-optimum": ("casadi", "planning")}


@dataclass(frozen=True)
class Comparison(Mapping[str, SimulationResult]):
    """The runs of a comparison by strategy name, in the order they were asked for (a
    mapping: ``comparison["paper"]`` is that strategy's :class:`SimulationResult`)."""

    mission: str
    ambient_c: float  # the ambient every run started in [°C]
    results: Mapping[str, SimulationResult]

    def __getitem__(self, strategy: str) -> SimulationResult:
        return self.results[strategy]

    def __iter__(self) -> Iterator[str]:
        return iter(self.results)

    def __len__(self) -> int:
        return len(self.results)

    def summaries(self) -> dict[str, dict[str, Any]]:
        """Each run's :meth:`SimulationResult.summary` by strategy."""
        return {name: result.summary() for name, result in self.results.items()}

    def to_dataframe(self) -> pd.DataFrame:
        """One row per strategy (the index, ``strategy``), one column per summary figure
        (``peak_winding_temperature_front_c``, ``energy_to_battery_wh``, …: each name spells
        its unit) and ``completed``; the events are each run's own
        (:attr:`SimulationResult.events`). Needs pandas (the ``demo`` extra)."""
        import pandas as pd

        rows = {
            name: {k: v for k, v in summary.items() if k not in ("mission", "strategy")}
            for name, summary in self.summaries().items()
        }
        for row in rows.values():
            row.pop("event_counts", None)
            row.pop("offline_optimum", None)
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.index.name = "strategy"
        return frame


def strategy_names(strategies: Sequence[str] | None) -> list[str]:
    """``strategies`` checked (known, each once, at least one, its library installed:
    :data:`STRATEGY_NEEDS`), before any run spends time on them; None: every strategy of
    :data:`linewalk.core.params.mission.STRATEGIES`."""
    if strategies is None:
        return list(STRATEGIES)
    if isinstance(strategies, str):  # one name, not its letters
        strategies = [strategies]
    names = list(strategies)
    if not names:
        raise ParameterError(
            f"strategies = []: expected at least one strategy (one of {', '.join(STRATEGIES)})"
        )
    for name in names:
        if name not in STRATEGIES:
            raise ParameterError(unknown_name("strategy", name, STRATEGIES))
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ParameterError(f"strategies = {names!r}: {', '.join(twice)} named twice")
    for name in names:
        module, extra = STRATEGY_NEEDS.get(name, ("", ""))
        if module and importlib.util.find_spec(module) is None:
            raise ParameterError(
                f"strategy = {name!r} needs {module}, which is not installed: "
                f"pip install -e '.[{extra}]' (make test installs it), or leave {name} out "
                f"(--strategies {','.join(n for n in names if n != name)})"
            )
    return names


def compare(
    mission: Mission,
    strategies: Sequence[str] | None = None,
    *,
    ambient_c: float | None = None,
    step_s: float | None = None,
    estimator: str | None = None,
    progress: bool = False,
) -> Comparison:
    """Run each of ``strategies`` (default: every strategy, :data:`STRATEGIES`) over
    ``mission`` with the same ambient [°C], step [s] and estimator name (each default: the
    mission's; see :func:`linewalk.running.sim.simulator.simulate`) and return them side by
    side (an estimator is named, not passed: each run builds its own). A misspelt strategy
    is refused before the first run (ParameterError)."""
    names = strategy_names(strategies)
    ambient = run_ambient_c(mission.config, ambient_c, "compare(ambient_c=...)")
    results = {
        name: simulate(
            mission,
            name,
            ambient_c=ambient_c,
            step_s=step_s,
            estimator=estimator,
            progress=progress,
        )
        for name in names
    }
    return Comparison(mission.config.name, ambient, results)
