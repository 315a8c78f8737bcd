"""From a sweep file to scenarios: one self-contained, hashable record per run.

A :class:`ScenarioSpec` carries everything a worker needs, with no file to read: the section's
tower ledger as CSV text, the mission settings, the base robot's, motors' and gearhead's
parameters (and the wire's on the loaded line, the weather's samples and the housing's with
a ``[weather]`` table), the design's and the sampled parameter values, the ambient and the
strategy. Its id is a hash of that content, so a rerun of the same sweep
finds the scenarios already done (and a changed ledger, preset or setting makes a new scenario
rather than reusing an old row).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from linewalk.core.line import generate
from linewalk.core.line.ledger import load_ledger, parse_ledger
from linewalk.core.line.section import LineSection, TowerRecord
from linewalk.core.mission import (
    Mission,
    check_robot_in_mission,
    load_mission,
    load_mission_weather,
    ridden_line,
)
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError, Record, build
from linewalk.core.params.mission import MissionConfig
from linewalk.core.params.records import (
    BrakeChopperParams,
    GearheadParams,
    HousingParams,
    MotorParams,
    MotorToleranceParams,
    RobotParams,
    SensorAccuracyParams,
    WireParams,
)
from linewalk.core.params.sweep import PARAMETERS, Range, SweepConfig
from linewalk.core.weather.series import Weather

#: the spec's fields that are left out of its id while None (so that a field added later
#: keeps the ids of the specs that do not use it)
OPTIONAL_FIELDS = ("wire", "weather", "housing")
#: robot fields added after sweeps were first stored, left out of a scenario's id at their
#: default (a robot that states its own keeps them in)
ADDED_ROBOT_DEFAULTS: dict[str, Any] = {
    "sensor_accuracy": SensorAccuracyParams().model_dump(mode="json"),
    "motor_tolerance": MotorToleranceParams().model_dump(mode="json"),  # issue 22's learning band
}
#: the same for fields added to the robot's ``[brake_chopper]`` (issue 24 item 5: the brake
#: resistor's thermal figures)
ADDED_CHOPPER_DEFAULTS: dict[str, Any] = {
    name: BrakeChopperParams.model_fields[name].default
    for name in (
        "resistor_thermal_resistance_k_per_w",
        "resistor_heat_capacity_j_per_k",
        "resistor_temperature_coefficient_per_k",
        "resistor_max_temperature_c",
        "resistance_follows_temperature",
    )
}


def _without_added_defaults(robot: dict[str, Any]) -> None:
    """Drop the robot's fields added later that are at their defaults (in place)."""
    for name, default in ADDED_ROBOT_DEFAULTS.items():
        if robot.get(name) == default:  # the field and its mention among the estimates
            del robot[name]
            robot["estimates"] = [e for e in robot.get("estimates", []) if e != name]
    chopper = robot.get("brake_chopper", {})
    for name, default in ADDED_CHOPPER_DEFAULTS.items():
        if chopper.get(name) == default:
            del chopper[name]


class WeatherSeries(Record):
    """A mission's ``[weather]`` as the driver loaded it (:class:`linewalk.core.weather.Weather`'s
    samples and settings), so that a worker reads no csv and computes no sun."""

    time_s: tuple[float, ...] = Field(min_length=1, strict=False)
    ambient_temperature_c: tuple[float, ...] = Field(min_length=1, strict=False)
    wind_speed_m_per_s: tuple[float, ...] = Field(min_length=1, strict=False)
    wind_direction_deg: tuple[float, ...] = Field(min_length=1, strict=False)
    irradiance_w_per_m2: tuple[float, ...] = Field(min_length=1, strict=False)
    line_azimuth_deg: float
    altitude_m: float
    source: str

    @classmethod
    def of(cls, weather: Weather, source: str) -> WeatherSeries:
        return cls(
            time_s=tuple(map(float, weather.time_s)),
            ambient_temperature_c=tuple(map(float, weather.ambient_temperature_c)),
            wind_speed_m_per_s=tuple(map(float, weather.wind_speed_m_per_s)),
            wind_direction_deg=tuple(map(float, weather.wind_direction_deg)),
            irradiance_w_per_m2=tuple(map(float, weather.irradiance_w_per_m2)),
            line_azimuth_deg=float(weather.line_azimuth_deg),
            altitude_m=float(weather.altitude_m),
            source=source,
        )

    def weather(self) -> Weather:
        """The :class:`linewalk.core.weather.Weather` again (its own checks: as many samples as
        times, times increasing)."""
        return Weather(
            np.array(self.time_s),
            np.array(self.ambient_temperature_c),
            np.array(self.wind_speed_m_per_s),
            np.array(self.wind_direction_deg),
            np.array(self.irradiance_w_per_m2),
            self.line_azimuth_deg,
            self.altitude_m,
            self.source,
        )


class ScenarioSpec(Record):
    """One scenario of a sweep, as plain data (see the module's docstring)."""

    sweep: str
    engine: str
    line: str
    section: int = Field(ge=0)
    section_start_m: float
    """arc position [m] of the section's first tower along its whole line"""
    ledger_csv: str
    mission: dict[str, Any] = Field(strict=False)
    robot: dict[str, Any] = Field(strict=False)
    front_motor: dict[str, Any] = Field(strict=False)
    rear_motor: dict[str, Any] = Field(strict=False)
    gearhead: dict[str, Any] = Field(strict=False)
    wire: dict[str, Any] | None = Field(default=None, strict=False)
    """the wire's parameters (WireParams) on the loaded line; None on the unloaded one"""
    weather: WeatherSeries | None = None
    """the mission's ``[weather]`` as loaded by the driver; None without one"""
    housing: dict[str, Any] | None = Field(default=None, strict=False)
    """the motors' housing (HousingParams) the weather acts on; None without weather"""
    design: str
    parameters: dict[str, float] = Field(strict=False)
    ambient_c: float
    ambient_label: str
    strategy: str
    traces: bool = False

    @property
    def scenario_id(self) -> str:
        """16 hex digits of the SHA-256 of the spec's canonical JSON (an optional field left
        at None is not part of it, so a field added later keeps the ids of the specs without
        it)."""
        data = self.model_dump(mode="json")
        for name in OPTIONAL_FIELDS:
            if data[name] is None:
                del data[name]
        _without_added_defaults(data["robot"])
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


class _Line:
    """A line as the sweep runs it: its name, towers, mission settings and robot presets."""

    def __init__(
        self, name: str, towers: list[TowerRecord], mission: dict[str, Any], base_dir: Path
    ) -> None:
        self.name, self.towers = name, towers
        # the weather is read here, once (its csv relative to base_dir); without an ambient
        # the mission's is the weather's at the start
        mission, weather = load_mission_weather(mission, base_dir, f"line {name!r}")
        robot = str(mission.get("robot", "default"))
        self.robots = _robot_dicts(robot, base_dir, housing=weather is not None)
        self.weather = None
        if weather is not None:
            csv = (mission.get("weather") or {}).get("csv")
            where = f" ({Path(str(csv)).name})" if csv else ""
            self.weather = WeatherSeries.of(weather, f"line {name!r} [weather]{where}")
        self.wire = _wire_dict(name, mission, base_dir)
        # the robot and the wire travel as their parameters (robots, wire); their names stay
        # for the record only
        self.mission = {**mission, "robot": Path(str(mission.get("robot", "default"))).stem}
        if "wire" in mission:
            self.mission["wire"] = Path(str(mission["wire"])).stem


def _wire_dict(line: str, mission: dict[str, Any], base_dir: Path) -> dict[str, Any] | None:
    """The parameters of the wire the loaded line bends on (a preset name, or a TOML path
    relative to ``base_dir``), resolved here on the driver; None on any other line model."""
    fields = MissionConfig.model_fields
    if mission.get("line_model", fields["line_model"].default) != "loaded":
        return None
    name = mission.get("wire", fields["wire"].default)
    try:
        wire = presets.load("wire", str(name), base_dir)
    except ParameterError as error:
        raise ParameterError(
            f"line {line!r}: wire = {name!r}: {error} (expected a wire preset name or a TOML "
            "file, relative to the file that names it)"
        ) from None
    return wire.model_dump(mode="json")


def towers_of(line: LineSection) -> list[TowerRecord]:
    """The tower records a section was built from (inverse of LineSection.from_towers)."""
    towers = [
        TowerRecord(
            s.from_tower_id, s.start_horizontal_m, s.start_elevation_m, s.catenary_constant_m
        )
        for s in line.spans
    ]
    last = line.spans[-1]
    towers.append(
        TowerRecord(
            last.to_tower_id,
            last.start_horizontal_m + last.horizontal_length_m,
            last.end_elevation_m,
        )
    )
    return towers


def _lines(config: SweepConfig, base_dir: Path) -> list[_Line]:
    out: list[_Line] = []
    for name in config.lines.missions:
        path = base_dir / name
        mission = load_mission(path)  # validates the file and its ledger
        data = presets.read_toml(path)
        out.append(_Line(mission.config.name, towers_of(mission.line), data, path.parent))
    if config.lines.ledgers is not None:
        folder = base_dir / config.lines.ledgers
        files = sorted(folder.glob("*.csv"))
        if not files:
            raise ParameterError(
                f"lines.ledgers = {config.lines.ledgers!r}: no *.csv tower ledger in {folder}"
            )
        for path in files:
            out.append(
                _Line(path.stem, towers_of(load_ledger(path)), dict(config.mission), base_dir)
            )
    for g in config.lines.generated:
        rng = np.random.default_rng(g.seed)
        spans = generate.random_spans(rng, g.spans, g.max_tower_slope_deg)
        towers = generate.towers_from_spans(spans, g.first_elevation_m)
        out.append(_Line(g.name, towers, dict(config.mission), base_dir))
    return out


def _sections(line: _Line, section_spans: int | None) -> list[tuple[int, list[TowerRecord]]]:
    n = len(line.towers) - 1
    size = section_spans or n
    out = []
    for k, a in enumerate(range(0, n, size)):
        towers = line.towers[a : min(a + size, n) + 1]
        # a section's last tower starts no span of it
        out.append((k, [*towers[:-1], dataclasses.replace(towers[-1], catenary_constant_m=None)]))
    return out


def _robot_dicts(robot_name: str, base_dir: Path, housing: bool) -> dict[str, dict[str, Any]]:
    """The robot's, its motors' and gearhead's parameters (and its housing's, with weather)."""
    robot = presets.load("robot", robot_name, base_dir)
    robot_dir = (base_dir / robot_name).parent if robot_name.endswith(".toml") else base_dir
    out = {
        "robot": robot.model_dump(mode="json"),
        "front_motor": presets.load("motor", robot.front_motor, robot_dir).model_dump(mode="json"),
        "rear_motor": presets.load("motor", robot.rear_motor, robot_dir).model_dump(mode="json"),
        "gearhead": presets.load("gearhead", robot.gearhead, robot_dir).model_dump(mode="json"),
    }
    if housing:
        out["housing"] = presets.load("housing", robot.housing, robot_dir).model_dump(mode="json")
    return out


def _parameter_points(config: SweepConfig) -> list[dict[str, float]]:
    """Every combination of the swept parameters (grid sampling), in a fixed order."""
    axes = config.parameters
    names = sorted(axes)
    if config.sampling.method == "grid":
        values = [_values(axes[n]) for n in names]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]
    raise AssertionError("random sampling draws whole scenarios")  # pragma: no cover


def _values(axis: list[float] | Range) -> list[float]:
    if isinstance(axis, Range):  # the file's check allows none with a grid
        raise ParameterError(f"a range {axis.model_dump()} needs sampling.method = 'random'")
    return [float(v) for v in axis]


def _draw(axis: list[float] | Range, rng: np.random.Generator) -> float:
    if isinstance(axis, Range):
        return float(rng.uniform(axis.low, axis.high))
    return float(axis[int(rng.integers(len(axis)))])


def expand(config: SweepConfig, base_dir: Path) -> list[ScenarioSpec]:
    """Every scenario of the sweep in a fixed order (line, section, design, parameters,
    ambient, strategy for a grid; draws from ``sampling.seed`` for random sampling)."""
    designs = config.designs or {"base": {}}
    units: list[dict[str, Any]] = []  # one per (line, section): what does not vary per draw
    for line in _lines(config, base_dir):
        whole = LineSection.from_towers(line.towers)
        for k, towers in _sections(line, config.lines.section_spans):
            mission = _mission_settings(config, line, k)
            start_m = whole.tower_arc_positions_m[k * (config.lines.section_spans or 0)]
            units.append(
                {
                    "line": line.name,
                    "section": k,
                    "section_start_m": start_m,
                    "ledger_csv": generate.ledger_text(towers, f"{line.name}, section {k}"),
                    "mission": mission,
                    **line.robots,
                    "wire": line.wire,
                    "weather": line.weather,
                }
            )
    ambients: list[float | None] = [*config.ambients_c] or [None]
    labels: list[str | None] = [*config.ambient_labels] or [None] * len(ambients)
    common = {"sweep": config.name, "engine": config.engine, "traces": config.traces}
    specs: list[ScenarioSpec] = []

    def add(unit: dict[str, Any], design: str, params: dict[str, float], i: int, s: str) -> None:
        ambient = ambients[i]
        if ambient is None:
            ambient = float(unit["mission"]["ambient_temperature_c"])
        label = labels[i] or f"{ambient:g} °C"
        spec = {**common, **unit, "design": design, "parameters": params}
        spec.update(ambient_c=ambient, ambient_label=label, strategy=s)
        specs.append(build(ScenarioSpec, spec, f"sweep {config.name!r}"))

    if config.sampling.method == "grid":
        for unit, (design, fixed), point, i, s in itertools.product(
            units,
            designs.items(),
            _parameter_points(config),
            range(len(ambients)),
            config.strategies,
        ):
            add(unit, design, {**fixed, **point}, i, s)
        return specs
    rng = np.random.default_rng(config.sampling.seed)
    for _ in range(config.sampling.samples or 0):
        unit = units[int(rng.integers(len(units)))]
        design = sorted(designs)[int(rng.integers(len(designs)))]
        point = {n: _draw(config.parameters[n], rng) for n in sorted(config.parameters)}
        i = int(rng.integers(len(ambients)))
        s = config.strategies[int(rng.integers(len(config.strategies)))]
        add(unit, design, {**designs[design], **point}, i, s)
    return specs


def _mission_settings(config: SweepConfig, line: _Line, section: int) -> dict[str, Any]:
    data = {k: v for k, v in line.mission.items() if k != "ledger"}
    data.setdefault("name", line.name)
    data["name"] = f"{data['name']} §{section}" if config.lines.section_spans else data["name"]
    data.setdefault("ambient_temperature_c", 20.0)  # replaced by the scenario's ambient
    simulation = dict(data.get("simulation", {}))
    if config.step_s is not None:
        simulation["step_s"] = config.step_s
    if config.max_time_s is not None:
        simulation["max_time_s"] = config.max_time_s
    data["simulation"] = simulation
    build(MissionConfig, {**data, "ledger": "<sweep>"}, f"line {line.name!r}")
    return data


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
