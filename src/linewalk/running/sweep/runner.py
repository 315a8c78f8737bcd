"""One scenario → its rows: ``run_scenario(spec)``, the function a Dask task runs for a
scenario of a per-scenario engine.

Two kinds of engine (the sweep file's ``engine``). :data:`ENGINES` maps a per-scenario engine's
name to a function ``(spec, mission) -> SimulationResult``: "reference" is
:func:`linewalk.running.sim.simulator.simulate`. :data:`CHUNK_ENGINES` names the engines that advance
many scenarios at once ("batch": :func:`linewalk.running.sweep.batched.run_chunk`, the numba kernel of
:mod:`linewalk.running.batch`); the driver (:mod:`linewalk.running.sweep.cluster`) hands them chunks of
scenarios, and ``run_scenario`` runs a chunk of one. Every engine writes the same rows (per
scenario, per span, events, traces), plus which engine ran the scenario (``engine_used``) and
why the reference did (``engine_reason``).

A scenario that raises (a parameter combination that makes no valid robot, a physics error)
returns one row with ``status = "error"`` and the message, never an exception.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from linewalk.core.mission import Mission
from linewalk.core.params.mission import STRATEGIES
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sweep.rows import (
    ScenarioRows,
    error_rows,
    event_rows,
    scenario_row,
    span_rows,
)
from linewalk.running.sweep.scenarios import ScenarioSpec, build_mission


def _reference(spec: ScenarioSpec, mission: Mission) -> SimulationResult:
    from linewalk.running.sim.simulator import simulate

    return simulate(mission, spec.strategy, ambient_c=spec.ambient_c)


#: engine name → (spec, mission) -> result; see the module's docstring
ENGINES: dict[str, Callable[[ScenarioSpec, Mission], SimulationResult]] = {
    "reference": _reference,
}
#: engines that run a chunk of scenarios per task (linewalk.running.sweep.batched)
CHUNK_ENGINES = ("batch",)


def engine_names() -> list[str]:
    """Every engine a sweep file may name (:data:`~linewalk.core.params.sweep.SWEEP_ENGINES`)."""
    return [*ENGINES, *CHUNK_ENGINES]


def run_scenario(spec: ScenarioSpec) -> ScenarioRows:
    """Run one scenario with its engine; its rows, or its error row (never raises)."""
    if spec.engine in CHUNK_ENGINES:
        from linewalk.running.sweep.batched import run_chunk

        return run_chunk([spec])[0]
    start, cpu = time.perf_counter(), time.process_time()
    try:
        if spec.strategy not in STRATEGIES:
            raise ValueError(f"strategy {spec.strategy!r}: expected one of {', '.join(STRATEGIES)}")
        result = ENGINES[spec.engine](spec, build_mission(spec))
        row = scenario_row(spec, result)
        spans, events = span_rows(spec, result), event_rows(spec, result)
    except Exception as error:  # a failed scenario is a row, not a dead sweep
        return error_rows(spec, error, time.perf_counter() - start, "scenario")
    # wall time depends on what else the machine runs; CPU time is the scenario's own cost
    row["wall_time_s"] = time.perf_counter() - start
    row["cpu_time_s"] = time.process_time() - cpu
    trace = (
        {name: values.tolist() for name, values in result.signals.items()} if spec.traces else None
    )
    return ScenarioRows(row, spans, events, trace)
