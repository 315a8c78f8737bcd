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

import json
import math
import time
import traceback
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from linewalk.core.line.ledger import parse_ledger
from linewalk.core.mission import Mission, check_robot_in_mission, ridden_line
from linewalk.core.params.base import ParameterError, build
from linewalk.core.params.mission import STRATEGIES, MissionConfig
from linewalk.core.params.records import (
    GearheadParams,
    HousingParams,
    MotorParams,
    RobotParams,
    WireParams,
)
from linewalk.core.params.sweep import PARAMETERS
from linewalk.core.units import joules_to_wh
from linewalk.core.vocabulary import EventKind
from linewalk.core.weather.series import Weather
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sweep.scenarios import ScenarioSpec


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
    """Every engine a sweep file may name."""
    return [*ENGINES, *CHUNK_ENGINES]


class ScenarioRows(NamedTuple):
    """What one scenario adds to each table of the dataset."""

    scenario: dict[str, Any]
    spans: list[dict[str, Any]]
    events: list[dict[str, Any]]
    trace: dict[str, list[float]] | None


def _set(data: dict[str, Any], dotted: str, value: float) -> None:
    *path, last = dotted.split(".")
    for part in path:
        data = data[part]
    data[last] = value


def build_mission(spec: ScenarioSpec) -> Mission:
    """The spec's mission with its design's and sampled parameters applied, validated as a
    mission file and its presets are (an invalid combination raises ParameterError), on the
    line its ``line_model`` says, in the weather the spec carries (with a ``[weather]``
    table: its samples and the robot's housing, loaded by the driver; the scenario's ambient
    shifts the weather's air temperature to start there, :meth:`Mission.motor_air`)."""
    records: dict[str, dict[str, Any]] = {
        "robot": json.loads(json.dumps(spec.robot)),
        "gearhead": dict(spec.gearhead),
        "mission": json.loads(json.dumps({**spec.mission, "ledger": "<sweep>"})),
    }
    for name, value in spec.parameters.items():
        target, dotted = PARAMETERS[name]
        _set(records[target], dotted, value)
    source = f"scenario {spec.scenario_id} ({spec.line} §{spec.section}, design {spec.design!r})"
    config = build(MissionConfig, {**records["mission"], "strategy": spec.strategy}, source)
    weather, housing = _weather_of(spec, config, source)
    robot = build(RobotParams, records["robot"], source)
    check_robot_in_mission(config, robot, source)
    # the line the robot rides (config.line_model): the ledger's, or bending under this
    # design's weight on the wire the spec carries (resolved by the driver: a worker has no
    # file of the sweep's)
    ledger = parse_ledger(spec.ledger_csv, f"{spec.line} §{spec.section}")
    wire = None if spec.wire is None else build(WireParams, dict(spec.wire), source)
    if wire is None and config.line_model == "loaded":
        raise ParameterError(
            f"{source}: line_model = 'loaded' and no wire in the spec: expected the wire's "
            "parameters (ScenarioSpec.wire, filled by linewalk.running.sweep.scenarios.expand)"
        )
    return Mission(
        config,
        ridden_line(ledger, config, robot, None, source, wire),
        robot,
        build(MotorParams, dict(spec.front_motor), source),
        build(MotorParams, dict(spec.rear_motor), source),
        build(GearheadParams, records["gearhead"], source),
        source,
        weather,
        housing,
    )


def _weather_of(
    spec: ScenarioSpec, config: MissionConfig, source: str
) -> tuple[Weather | None, HousingParams | None]:
    """The weather and housing the spec carries, which must be there with a ``[weather]``
    table and only then (the driver, linewalk.running.sweep.scenarios.expand, fills them)."""
    if config.weather is None:
        if spec.weather is not None or spec.housing is not None:
            given = "weather" if spec.weather is not None else "housing"
            raise ParameterError(
                f"{source}: {given} given and no [weather] table in the mission: expected "
                "ScenarioSpec.weather and .housing only with a [weather] table"
            )
        return None, None
    if spec.weather is None or spec.housing is None:
        missing = "weather" if spec.weather is None else "housing"
        raise ParameterError(
            f"{source}: {missing} = None: expected the {missing}'s data with a [weather] table "
            "(ScenarioSpec.weather and .housing, filled by linewalk.running.sweep.scenarios.expand: a "
            "worker reads no weather file)"
        )
    try:
        weather = spec.weather.weather()
    except ValueError as error:
        raise ParameterError(f"{source}: weather: {error}") from None
    return weather, build(HousingParams, dict(spec.housing), source)


def identity(spec: ScenarioSpec) -> dict[str, Any]:
    return {
        "scenario_id": spec.scenario_id,
        "sweep": spec.sweep,
        "engine": spec.engine,
        "line": spec.line,
        "section": spec.section,
        "section_start_m": spec.section_start_m,
        "design": spec.design,
        "ambient_temperature_c": spec.ambient_c,
        "ambient_label": spec.ambient_label,
        "strategy": spec.strategy,
        **{f"param_{k}": float(v) for k, v in sorted(spec.parameters.items())},
    }


def _scenario_row(spec: ScenarioSpec, result: SimulationResult) -> dict[str, Any]:
    summary = result.summary()
    counts = summary.pop("event_counts")
    for key in ("mission", "strategy", "ambient_temperature_c"):
        summary.pop(key)
    return {
        **identity(spec),
        "status": "ok",
        "error": "",
        "error_kind": "",
        "end": result.end,
        "spans": len(result.metadata["span_names"]),
        "line_length_m": float(result.metadata["tower_positions_m"][-1]),
        "distance_m": float(result["position_m"][-1]),
        **summary,
        "event_counts": json.dumps(counts, sort_keys=True),
        "engine_used": "reference",
        "engine_reason": "",
    }


def thermal_stop_time_s(
    stops: list[tuple[float, str]], resume_times_s: list[float], end_s: float, span: str
) -> float:
    """Time [s] in the thermal stops begun in ``span``: ``stops`` are (time [s], span) in
    order, the k-th resume ends the k-th stop, one still open at the end lasts to ``end_s``."""
    return math.fsum(
        (resume_times_s[k] if k < len(resume_times_s) else end_s) - t
        for k, (t, where) in enumerate(stops)
        if where == span
    )


def _span_rows(spec: ScenarioSpec, result: SimulationResult) -> list[dict[str, Any]]:
    s = result.signals
    span = s["span_index"].astype(int)
    time_s = s["time_s"]
    dt = np.diff(time_s, prepend=time_s[0])
    diff = np.abs(s["winding_temperature_front_c"] - s["winding_temperature_rear_c"])
    towers = result.metadata["tower_positions_m"]
    stops = result.events_of(EventKind.THERMAL_STOP)
    stop_marks = [(e.time_s, e.span) for e in stops]
    resume_times = [e.time_s for e in result.events_of(EventKind.THERMAL_RESUME)]
    rows = []
    for i, (name, flows) in enumerate(result.audit.per_span):
        here = span == i
        stop_s = thermal_stop_time_s(stop_marks, resume_times, float(time_s[-1]), name)
        rows.append(
            {
                "scenario_id": spec.scenario_id,
                "strategy": spec.strategy,
                "span_index": i,
                "span": name,
                "start_m": spec.section_start_m + towers[i],
                "length_m": towers[i + 1] - towers[i],
                "reached": bool(here.any()),
                "time_in_span_s": float(dt[here].sum()),
                "max_abs_winding_temperature_difference_k": float(diff[here].max())
                if here.any()
                else float("nan"),
                "energy_to_battery_wh": joules_to_wh(result.audit.recovered_per_span_j[i]),
                "battery_charge_drawn_wh": joules_to_wh(flows.battery_discharged_j),
                "energy_dissipated_brake_resistor_wh": joules_to_wh(flows.brake_resistor_j),
                "thermal_stop_count": sum(e.span == name for e in stops),
                "thermal_stop_time_s": stop_s,
            }
        )
    return rows


def _event_rows(spec: ScenarioSpec, result: SimulationResult) -> list[dict[str, Any]]:
    return [
        {
            "scenario_id": spec.scenario_id,
            "strategy": spec.strategy,
            "kind": str(e.kind),
            "time_s": e.time_s,
            "position_m": e.position_m,
            "line_position_m": spec.section_start_m + e.position_m,
            "span": e.span,
            "detail": e.detail,
        }
        for e in result.events
    ]


def error_rows(spec: ScenarioSpec, error: BaseException, wall_s: float, kind: str) -> ScenarioRows:
    """The one row of a scenario that failed: ``kind`` "scenario" (the run raised; a rerun
    gives the same) or "cluster" (its worker was lost; a rerun tries again)."""
    text = "".join(traceback.format_exception_only(type(error), error)).strip()
    row = {
        **identity(spec),
        "status": "error",
        "error": text,
        "error_kind": kind,
        "engine_used": "",
        "engine_reason": "",
        "wall_time_s": wall_s,
    }
    return ScenarioRows(row, [], [], None)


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
        row = _scenario_row(spec, result)
        spans, events = _span_rows(spec, result), _event_rows(spec, result)
    except Exception as error:  # a failed scenario is a row, not a dead sweep
        return error_rows(spec, error, time.perf_counter() - start, "scenario")
    # wall time depends on what else the machine runs; CPU time is the scenario's own cost
    row["wall_time_s"] = time.perf_counter() - start
    row["cpu_time_s"] = time.process_time() - cpu
    trace = (
        {name: values.tolist() for name, values in result.signals.items()} if spec.traces else None
    )
    return ScenarioRows(row, spans, events, trace)
