"""A mission as declarative data: tower ledger, robot, ambient, strategy settings (TOML).

Units are converted once, here; everything downstream receives validated records.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.line.generate import SpanDraw, line_from_spans
from linewalk.core.line.ledger import load_ledger
from linewalk.core.line.section import LineSection
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError, build, unknown_name
from linewalk.core.params.mission import (
    ESTIMATORS,
    LINE_MODELS,
    MissionConfig,
    PlantSettings,
    strategy_names,
)
from linewalk.core.params.records import (
    GearheadParams,
    HousingParams,
    MotorParams,
    RobotParams,
    WireParams,
)
from linewalk.core.params.weather import WeatherParams
from linewalk.core.weather.series import Weather

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir
    from linewalk.core.weather.forecast import PlanForecast


@dataclass(frozen=True)
class PlantRobot:
    """The robot the twin's plant is when it is not the robot the controller believes
    (``[plant]`` in the mission file, ``--plant-robot``): its record, its two motors and its
    gearhead."""

    robot: RobotParams
    front_motor: MotorParams
    rear_motor: MotorParams
    gearhead: GearheadParams

    def drivetrain(self) -> Drivetrain:
        return Drivetrain.build(self.robot, self.front_motor, self.rear_motor, self.gearhead)

    def describe(self) -> str:
        """The robot's name, and its motors' where they are not the ones it names."""
        motors = (self.front_motor.name, self.rear_motor.name)
        return f"{self.robot.name} (motors {motors[0]} / {motors[1]})"


@dataclass(frozen=True)
class Mission:
    """A loaded, validated mission: the config plus everything it names."""

    config: MissionConfig
    line: LineSection
    """The line as the robot rides it (``config.line_model``): the one source of elevation and
    slope for the plant, the supervisor, the check before departure and the planners."""
    robot: RobotParams
    front_motor: MotorParams
    rear_motor: MotorParams
    gearhead: GearheadParams
    source: str
    weather: Weather | None = None
    housing: HousingParams | None = None
    plant: PlantRobot | None = None
    """the plant's robot apart from the controller's (None: the plant is ``robot``)"""

    def plant_drivetrain(self) -> Drivetrain:
        """The drivetrain the twin's plant is built from: the ``[plant]`` robot's, else the
        mission's own (:meth:`drivetrain`)."""
        return self.drivetrain() if self.plant is None else self.plant.drivetrain()

    def robot_names(self) -> tuple[str, str]:
        """(the controller's robot, the plant's robot) as a run's metadata names them."""
        own = self.robot.name
        return own, own if self.plant is None else self.plant.describe()

    def with_plant_robot(
        self,
        robot: str | None,
        front_motor: str | None = None,
        rear_motor: str | None = None,
        base_dir: Path | None = None,
    ) -> Mission:
        """This mission with the plant's robot (and motors) given (a preset name or a TOML
        path relative to ``base_dir``), as ``--plant-robot`` gives it; the controller's robot
        stays the mission's."""
        settings = build(
            PlantSettings,
            {
                k: v
                for k, v in (
                    ("robot", robot),
                    ("front_motor", front_motor),
                    ("rear_motor", rear_motor),
                )
                if v is not None
            },
            f"{self.source} [plant]",
        )
        plant = load_plant_robot(settings, self, base_dir or Path("."), self.source)
        return dataclasses.replace(self, plant=plant)

    def motor_air(self, ambient_c: float | None = None) -> MotorAir | None:
        """The weather on the motors (None without a ``[weather]`` table); ``ambient_c``
        shifts the air temperature so that it starts there."""
        if self.weather is None or self.housing is None:
            return None
        from linewalk.core.models.housing import HousingSurface
        from linewalk.core.weather.air import MotorAir

        weather = self.weather
        if ambient_c is not None:
            offset = ambient_c - weather.at(max(weather.start_s, 0.0)).ambient_temperature_c
            if offset != 0.0:
                weather = dataclasses.replace(
                    weather, ambient_temperature_c=weather.ambient_temperature_c + offset
                )
        altitude = weather.altitude_m
        surface = HousingSurface.calibrated(self.housing, self.front_motor, altitude)
        return MotorAir(weather, surface, robot_speed_cooling=self.config.robot_speed_cooling)

    def controller_model(
        self, ambient_c: float, air: MotorAir | None
    ) -> tuple[Drivetrain, float, PlanForecast | None]:
        """What the controllers of a run are built on: their model of the robot, their ambient
        [°C] and the forecast their plans propagate. In one constant ambient ``ambient_c`` in
        still air (``air`` None) the mission's drivetrain there, and no forecast; in the weather
        on the motors ``air``, its design point over the mission's expected time (R_th2 at its
        weakest wind, the highest sol-air ambient: :meth:`MotorAir.design`) and its forecast."""
        drivetrain = self.drivetrain()
        if air is None:
            return drivetrain, ambient_c, None
        from linewalk.core.weather.air import expected_duration_s
        from linewalk.core.weather.forecast import PlanForecast

        model, model_ambient = air.design(drivetrain, expected_duration_s(self.line, self.robot))
        return model, model_ambient, PlanForecast(air, model)

    def drivetrain(self, thermal_scale: float = 1.0) -> Drivetrain:
        return Drivetrain.build(
            self.robot, self.front_motor, self.rear_motor, self.gearhead, thermal_scale
        )


def load_mission_weather(
    data: dict[str, Any], base_dir: Path, source: str
) -> tuple[dict[str, Any], Weather | None]:
    """The mission's weather, and ``data`` with the start's ambient where it left it out (a
    given one must agree with the weather's)."""
    if not isinstance(data.get("weather"), dict):
        return data, None
    from linewalk.core.weather import load_weather

    params = build(WeatherParams, data["weather"], f"{source} [weather]")
    weather = load_weather(params, base_dir, f"{source} [weather]")
    start_c = weather.at(max(weather.start_s, 0.0)).ambient_temperature_c
    given = data.get("ambient_temperature_c")
    if given is None:
        return {**data, "ambient_temperature_c": start_c}, weather
    if isinstance(given, (int, float)) and abs(float(given) - start_c) > 1e-9:
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - ambient_temperature_c = {given!r} °C: "
            f"expected the [weather]'s ambient at the start, {start_c:g} °C (or leave it out)"
        )
    return data, weather


def load_plant_robot(
    settings: PlantSettings, mission: Mission, base_dir: Path, source: str
) -> PlantRobot:
    """The ``[plant]`` robot: its record (``settings.robot``, a preset or a TOML path relative
    to ``base_dir``; default the mission's robot) with its motors and gearhead as its file names
    them (relative to that file), the motors replaced by ``settings.front_motor`` and
    ``rear_motor`` where given (relative to ``base_dir``)."""
    try:
        if settings.robot is None:
            robot, front = mission.robot, mission.front_motor
            rear, gear = mission.rear_motor, mission.gearhead
        else:
            robot = presets.load("robot", settings.robot, base_dir)
            robot_dir = (
                (base_dir / settings.robot).parent if settings.robot.endswith(".toml") else base_dir
            )
            front = presets.load("motor", robot.front_motor, robot_dir)
            rear = presets.load("motor", robot.rear_motor, robot_dir)
            gear = presets.load("gearhead", robot.gearhead, robot_dir)
        if settings.front_motor is not None:
            front = presets.load("motor", settings.front_motor, base_dir)
        if settings.rear_motor is not None:
            rear = presets.load("motor", settings.rear_motor, base_dir)
    except ParameterError as error:
        raise ParameterError(f"{source} [plant]: {error}") from error
    return PlantRobot(robot, front, rear, gear)


def mission_from_dict(data: dict[str, Any], base_dir: Path, source: str = "<mission>") -> Mission:
    data, weather = load_mission_weather(data, base_dir, source)
    config = build(MissionConfig, data, source)
    for field, value, valid in (
        ("strategy", config.strategy, strategy_names()),
        ("estimator", config.estimator, ESTIMATORS),
        ("line_model", config.line_model, LINE_MODELS),
    ):
        if value not in valid:
            raise ParameterError(
                f"invalid MissionConfig in {source}:\n  - " + unknown_name(field, value, valid)
            )
    ledger_path = Path(config.ledger)
    if not ledger_path.is_absolute():
        ledger_path = base_dir / ledger_path
    if not ledger_path.is_file():
        found = "is a directory" if ledger_path.is_dir() else "file not found"
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - ledger = {config.ledger!r}: {found}:"
            f" {ledger_path} (expected a tower ledger CSV, relative to the mission file)"
        )
    robot: RobotParams = presets.load("robot", config.robot, base_dir)
    # a robot file names its motors and gearhead relative to itself
    robot_dir = (base_dir / config.robot).parent if config.robot.endswith(".toml") else base_dir
    front = presets.load("motor", robot.front_motor, robot_dir)
    rear = presets.load("motor", robot.rear_motor, robot_dir)
    gear = presets.load("gearhead", robot.gearhead, robot_dir)
    housing = None if weather is None else presets.load("housing", robot.housing, robot_dir)
    check_robot_in_mission(config, robot, source)
    line = ridden_line(load_ledger(ledger_path), config, robot, base_dir, source)
    mission = Mission(config, line, robot, front, rear, gear, source, weather, housing)
    if config.plant is None:
        return mission
    plant = load_plant_robot(config.plant, mission, base_dir, source)
    return dataclasses.replace(mission, plant=plant)


#: how far below the robot's ``encoder_max_temperature_c`` a mission's ``[safety]
#: flange_stop_c must be [K]. The supervisor stops on the flange sensor's reading, which lags
#: the housing (a first-order lag, ``flange_sensor.time_constant_s``, 10 s on the default
#: robot), and the housing keeps warming after the stop while the winding's heat flows into it:
#: the twin's flanges pass the stop level by 1.2 K on the reference line at 57 °C and by up to
#: 4.2 K on the steep spur (45-55 °C, a stop at 80 °C). 5 K covers that, and is the paper's own
#: margin (its robot stopped at 80 °C, the encoder's limit 85 °C); ``check`` still reports a
#: twin run that passes the encoder limit (``encoder_limit``).
ENCODER_MARGIN_K = 5.0


def check_encoder_limit(config: MissionConfig, robot: RobotParams, source: str) -> None:
    """Refuse a mission whose flange stop level would let the flanges pass the robot's
    encoder limit: the supervisor stops on ``flange_stop_c`` only, so that level (and with it
    ``flange_resume_c``, always below it) must sit :data:`ENCODER_MARGIN_K` under
    ``encoder_max_temperature_c``."""
    stop = config.safety.flange_stop_c
    encoder = robot.encoder_max_temperature_c
    if stop > encoder - ENCODER_MARGIN_K:
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - safety.flange_stop_c = {stop!r} °C: "
            f"expected at most {encoder - ENCODER_MARGIN_K:g} °C, {ENCODER_MARGIN_K:g} K below "
            f"the robot's encoder_max_temperature_c = {encoder!r} °C (robot {config.robot!r}; "
            f"the flange sensor lags and the housing warms on after a stop, so a stop at the "
            f"encoder's limit lets the flanges pass it)"
        )


def check_speed_thresholds(config: MissionConfig, robot: RobotParams, source: str) -> None:
    """Refuse a robot whose maximum speed is too close to its working speeds for the
    supervisor's thresholds: it brakes powered, unplanned, above
    :data:`~linewalk.control.safety.supervisor_records.NEAR_MAX_SPEED_FRACTION` × the maximum speed,
    and a working speed (descent, servo, the look-ahead's ``optimal.max_descent_speed_m_per_s``)
    may run ``(1 + supervisor.speed_tolerance)`` times over, plus
    :data:`~linewalk.control.safety.supervisor_records.SPEED_SLACK_M_PER_S`, before its braking counts
    as short. A maximum inside that band switches powered braking on at the working speed
    itself, off after ``unplanned_hold_s``, and on again (a run of 0.31 against 0.30 m/s
    alternated every 5 s, 453 times)."""
    from linewalk.core.params.safety import NEAR_MAX_SPEED_FRACTION, SPEED_SLACK_M_PER_S

    speeds = {
        "descent_speed_m_per_s": robot.descent_speed_m_per_s,
        "servo_speed_m_per_s": robot.servo_speed_m_per_s,
    }
    if config.optimal.max_descent_speed_m_per_s is not None:
        speeds["optimal.max_descent_speed_m_per_s"] = config.optimal.max_descent_speed_m_per_s
    name, fastest = max(speeds.items(), key=lambda item: item[1])
    tolerance = config.supervisor.speed_tolerance
    band = fastest * (1.0 + tolerance) + SPEED_SLACK_M_PER_S
    least = band / NEAR_MAX_SPEED_FRACTION
    if robot.max_speed_m_per_s < least:
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - max_speed_m_per_s = "
            f"{robot.max_speed_m_per_s!r} m/s (robot {config.robot!r}): expected at least "
            f"{least:.3g} m/s for {name} = {fastest!r} m/s: the supervisor brakes powered above "
            f"{NEAR_MAX_SPEED_FRACTION:g} × the maximum speed, and the working speed may run "
            f"to {band:.3g} m/s (1 + supervisor.speed_tolerance = {tolerance!r}, plus "
            f"{SPEED_SLACK_M_PER_S:g} m/s) before its braking counts as short; closer, powered "
            "braking switches on and off at the working speed"
        )


def check_robot_in_mission(config: MissionConfig, robot: RobotParams, source: str) -> None:
    """The checks where a robot and a mission's settings meet (ParameterError):
    :func:`check_encoder_limit` and :func:`check_speed_thresholds`."""
    check_encoder_limit(config, robot, source)
    check_speed_thresholds(config, robot, source)


def ridden_line(
    ledger: LineSection,
    config: MissionConfig,
    robot: RobotParams,
    base_dir: Path | None = None,
    source: str = "<mission>",
    wire: WireParams | None = None,
) -> LineSection:
    """The line the robot rides for ``config.line_model``: ``ledger`` itself when "unloaded",
    else the ledger's spans bending under the robot's weight on its two wheels, on the wire
    ``wire`` if given (a record already loaded, as a sweep's worker has it), else
    ``config.wire`` (a preset name, or a TOML path relative to ``base_dir``); the wire must be
    the ledger's (its weight turns the ledger's catenary constants into tensions)."""
    if config.line_model not in LINE_MODELS:
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - "
            + unknown_name("line_model", config.line_model, LINE_MODELS)
        )
    if config.line_model == "unloaded":
        return ledger
    from linewalk.core.line.loaded.section import LoadedSection

    if wire is None:
        wire = presets.load("wire", config.wire, base_dir)
    try:
        return LoadedSection.build(ledger, robot.mass_kg, robot.wheelbase_m, wire)
    except ValueError as error:
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - line_model = 'loaded': {error}"
        ) from error


def load_mission(path: str | Path) -> Mission:
    """Load a mission TOML file; relative paths inside it are relative to the file."""
    path = Path(path)
    return mission_from_dict(presets.read_toml(path), path.parent, str(path))


def generated_mission(
    spans: Sequence[SpanDraw],
    robot: RobotParams,
    ambient_c: float,
    strategy: str = "paper",
    name: str = "generated",
    line_model: str = "loaded",
    weather: Mapping[str, float] | None = None,
) -> Mission:
    """A :class:`Mission` over the generated line (:mod:`linewalk.core.line.generate`) with the default robot's
    motors and gearhead (the same presets the default robot names), the robot riding the wire
    as ``line_model`` says (:data:`linewalk.core.mission.LINE_MODELS`), in the constant ``[weather]``
    table ``weather`` if given (:func:`random_weather`)."""
    data: dict[str, Any] = {
        "name": name,
        "ledger": "<generated>",
        "robot": "<generated>",
        "ambient_temperature_c": ambient_c,
        "strategy": strategy,
        "line_model": line_model,
    }
    if weather is not None:
        data["weather"] = dict(weather)
    data, air = load_mission_weather(data, Path("."), name)
    config = build(MissionConfig, data, name)
    check_robot_in_mission(config, robot, name)
    return Mission(
        config,
        ridden_line(line_from_spans(spans), config, robot, source=name),
        robot,
        presets.load("motor", robot.front_motor),
        presets.load("motor", robot.rear_motor),
        presets.load("gearhead", robot.gearhead),
        name,
        air,
        None if air is None else presets.load("housing", robot.housing),
    )
