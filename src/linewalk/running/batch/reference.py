"""A scenario on the reference simulator: the batch engine's hand-back, with the same result
record as the kernel's (:mod:`linewalk.running.batch.engine`)."""

from __future__ import annotations

from linewalk.running.batch.scenario import BatchResult, Scenario, scenario_mission
from linewalk.running.batch.summary import span_rows, summary_of
from linewalk.running.sim.simulator import simulate


def run_reference(
    index: int, scenario: Scenario, traces: bool = False, reason: str = ""
) -> BatchResult:
    """One scenario on :func:`linewalk.running.sim.simulator.simulate`."""
    mission = scenario_mission(scenario)
    h = scenario.time_step_s
    result = simulate(
        mission, scenario.strategy_name, ambient_c=scenario.ambient_temperature_c, step_s=h
    )
    return BatchResult(
        index,
        scenario.name,
        "reference",
        summary_of(result, h),
        span_rows(result),
        reference_reason=reason,
        signals=dict(result.signals) if traces else None,
    )
