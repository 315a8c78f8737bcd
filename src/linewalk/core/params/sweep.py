"""A sweep as declarative data (``linewalk sweep SWEEP.toml``): lines, ambients, robot designs,
swept parameters, strategies and how to sample them.

The file names *what* varies; :mod:`linewalk.running.sweep.scenarios` turns it into one scenario per
combination (grid) or per draw (random, from a seed). Every key is checked here, so a typo fails
before a cluster starts; a robot parameter's value is checked where the scenario runs (a
combination that makes no valid robot becomes an error row, not a dead sweep).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, model_validator

from linewalk.core.params import presets
from linewalk.core.params.base import (
    ParameterError,
    Record,
    build,
    check,
    suggestion,
    unknown_name,
    validate_field,
)
from linewalk.core.params.mission import MAX_STEP_S, MIN_STEP_S, MissionConfig

#: a swept (or designed) parameter's name → (record it changes, dotted path inside it). The
#: record is "robot" (RobotParams), "gearhead" (GearheadParams) or "mission" (MissionConfig:
#: the supervisor's and the strategy's bounds).
PARAMETERS: dict[str, tuple[str, str]] = {
    "mass_kg": ("robot", "mass_kg"),
    "brake_resistance_ohm": ("robot", "brake_chopper.resistance_ohm"),
    "battery_capacity_ah": ("robot", "battery.capacity_ah"),
    "initial_state_of_charge": ("robot", "battery.initial_state_of_charge"),
    "descent_speed_m_per_s": ("robot", "descent_speed_m_per_s"),
    "servo_speed_m_per_s": ("robot", "servo_speed_m_per_s"),
    "max_speed_m_per_s": ("robot", "max_speed_m_per_s"),
    "auxiliary_power_w": ("robot", "auxiliary_power_w"),
    "gear_ratio": ("gearhead", "ratio"),
    "temperature_difference_limit_k": ("mission", "paper.temperature_difference_limit_k"),
    "temperature_difference_release_k": ("mission", "paper.temperature_difference_release_k"),
    "winding_stop_c": ("mission", "safety.winding_stop_c"),
    "winding_resume_c": ("mission", "safety.winding_resume_c"),
    "flange_stop_c": ("mission", "safety.flange_stop_c"),
    "flange_resume_c": ("mission", "safety.flange_resume_c"),
}

#: a value in a sweep file (a design's or a swept parameter's): a number, never NaN or ±inf
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]

#: the strategies a sweep may run (the look-ahead ones solve an optimisation per run)
SWEEP_STRATEGIES = ("servo", "baseline", "paper", "optimal")
#: the scenario engines a sweep file may name (:mod:`linewalk.running.sweep.runner` runs them)
SWEEP_ENGINES = ("batch", "reference")


def _known(field: str, names: Any) -> None:
    valid = list(PARAMETERS)
    for name in names:
        expected = f"a parameter a sweep sets{suggestion(name, valid)} (one of {', '.join(valid)})"
        check(name in PARAMETERS, field, name, expected)


class Range(Record):
    """A parameter drawn uniformly in [low, high] (random sampling only)."""

    low: float = Field(allow_inf_nan=False)
    high: float = Field(allow_inf_nan=False)

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        check(self.low <= self.high, "low", self.low, f"at most high = {self.high}")
        return self


class GeneratedLine(Record):
    """A line drawn by :mod:`linewalk.core.line.generate` from a seed when the sweep starts (so the
    file stays small and the line is the same on every run and machine)."""

    name: str = Field(min_length=1)
    spans: int = Field(ge=1, le=2000)
    seed: int
    max_tower_slope_deg: float = Field(default=35.0, gt=0.0, le=35.0, allow_inf_nan=False)
    first_elevation_m: float = Field(default=500.0, allow_inf_nan=False)


class Lines(Record):
    """Where the lines come from: mission files, a folder of tower ledgers (run with the
    ``[mission]`` settings), generated lines, or any mix."""

    missions: tuple[str, ...] = Field(default=(), strict=False)
    """mission TOML files, relative to the sweep file"""
    ledgers: str | None = None
    """a folder of tower-ledger CSV files, relative to the sweep file"""
    generated: tuple[GeneratedLine, ...] = Field(default=(), strict=False)
    section_spans: int | None = Field(default=None, ge=1)
    """cut every line into consecutive sections of this many spans, one deployment each (the
    robot starts each at the battery's initial charge and the ambient's temperature)"""

    @model_validator(mode="after")
    def _some(self) -> Lines:
        check(
            bool(self.missions or self.ledgers or self.generated),
            "missions",
            list(self.missions),
            "at least one line: missions = [...], ledgers = 'FOLDER' or [[lines.generated]]",
        )
        return self


class Sampling(Record):
    method: Literal["grid", "random"] = "grid"
    samples: int | None = Field(default=None, ge=1)
    """random: how many scenarios to draw"""
    seed: int = 0

    @model_validator(mode="after")
    def _samples(self) -> Sampling:
        check(
            (self.samples is not None) == (self.method == "random"),
            "samples",
            self.samples,
            "a count with method = 'random' and none with method = 'grid'",
        )
        return self


#: a swept parameter: a list of values, or a range (a table); told apart by the value's shape, so
#: that an error names the one that was meant (``parameters.mass_kg.values.1``)
Axis = Annotated[
    Annotated[list[FiniteFloat], Tag("values")] | Annotated[Range, Tag("range")],
    Discriminator(lambda v: "values" if isinstance(v, list | tuple) else "range"),
]


class SweepConfig(Record):
    """The whole sweep file. ``[mission]`` holds MissionConfig keys (safety, supervisor, paper,
    simulation, robot, ...) for ledger and generated lines; a mission file brings its own."""

    name: str = Field(min_length=1)
    engine: str = "batch"
    """the scenario engine: "batch" (the numba kernel where it covers a scenario, the reference
    simulator where not) or "reference" (:data:`SWEEP_ENGINES`)"""
    chunk_size: int = Field(default=24, ge=1, le=10_000)
    """scenarios per Dask task for the batch engine (a task's scenarios share the supervisor's
    envelope per line, design and ambient; resume and progress count in chunks)"""
    step_s: float | None = Field(default=None, ge=MIN_STEP_S, le=MAX_STEP_S, allow_inf_nan=False)
    """integration step [s] (default: each mission's own), within a mission file's
    ``[simulation] step_s`` bounds (:data:`linewalk.core.mission.MIN_STEP_S`: below it the models
    gain nothing and the run never ends)"""
    max_time_s: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    """a scenario's time limit [s] (default: each mission's own)"""
    traces: bool = False
    """also store every scenario's full signals (large)"""
    lines: Lines
    mission: dict[str, Any] = Field(default_factory=dict, strict=False)
    ambients_c: tuple[FiniteFloat, ...] = Field(default=(), strict=False)
    """ambient temperatures [°C] (default: each mission's own)"""
    ambient_labels: tuple[str, ...] = Field(default=(), strict=False)
    """a name per ambient (e.g. the month), shown in the report"""
    strategies: tuple[str, ...] = Field(default=("paper",), min_length=1, strict=False)
    designs: dict[str, dict[str, FiniteFloat]] = Field(default_factory=dict, strict=False)
    """robot designs: a name → the parameters (PARAMETERS) it changes from the base robot"""
    parameters: dict[str, Axis] = Field(default_factory=dict, strict=False)
    """swept parameters: a name (PARAMETERS) → a list of values, or a range (random only)"""
    sampling: Sampling = Sampling()

    @model_validator(mode="after")
    def _consistent(self) -> SweepConfig:
        for strategy in self.strategies:
            check(
                strategy in SWEEP_STRATEGIES,
                "strategies",
                strategy,
                unknown_name("strategies", strategy, SWEEP_STRATEGIES),
            )
        _known("parameters", self.parameters)
        for design, values in self.designs.items():
            _known(f"designs.{design}", values)
        check(
            not self.ambient_labels or len(self.ambient_labels) == len(self.ambients_c),
            "ambient_labels",
            list(self.ambient_labels),
            f"one label per ambient ({len(self.ambients_c)} in ambients_c)",
        )
        if self.sampling.method == "grid":
            for name, axis in self.parameters.items():
                check(
                    not isinstance(axis, Range),
                    f"parameters.{name}",
                    axis.model_dump() if isinstance(axis, Range) else axis,
                    "a list of values (a range needs sampling.method = 'random')",
                )
        check(
            self.engine in SWEEP_ENGINES,
            "engine",
            self.engine,
            unknown_name("engine", self.engine, SWEEP_ENGINES),
        )
        return self


def load_sweep(path: str | Path) -> SweepConfig:
    """Read and validate a sweep file; a bad key raises ParameterError naming it."""
    path = Path(path)
    config = build(SweepConfig, presets.read_toml(path), str(path))
    for i, ambient in enumerate(config.ambients_c):  # the mission file's own bounds
        validate_field(MissionConfig, "ambient_temperature_c", ambient, f"{path} ambients_c[{i}]")
    if config.mission:
        probe = {"name": "probe", "ledger": "-", "ambient_temperature_c": 20.0, **config.mission}
        try:
            build(MissionConfig, probe, f"{path} [mission]")
        except ParameterError as error:
            raise ParameterError(str(error).replace("MissionConfig", "[mission] table")) from None
    return config
