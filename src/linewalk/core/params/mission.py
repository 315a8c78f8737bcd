"""A mission's settings as validated data (the mission file's own fields and tables): the
record, the names its fields may take and the checks of a run's overrides. Loading a mission
(the ledger, the robot, the line it rides) is :mod:`linewalk.core.mission`."""

from __future__ import annotations

from pydantic import Field, model_validator

from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.params.base import Record, check, validate_field
from linewalk.core.params.paper import PaperStrategyParams
from linewalk.core.params.safety import SafetyLimits, SupervisorParams
from linewalk.core.params.weather import WeatherParams

#: the strategies linewalk has (:data:`linewalk.control.assemble.STRATEGIES` builds them)
STRATEGIES = ("servo", "baseline", "paper", "optimal", "offline-optimum")
#: the names a mission may give its ``strategy``: linewalk's own, and those a program registered
#: (:func:`linewalk.control.assemble.register_strategy`) before it loads the mission
_strategy_names: dict[str, None] = dict.fromkeys(STRATEGIES)


def strategy_names() -> tuple[str, ...]:
    """Every strategy a mission may name now (:data:`STRATEGIES` and the registered ones)."""
    return tuple(_strategy_names)


def add_strategy_name(name: str) -> None:
    """Let missions name a registered strategy (called by the assembly's registry)."""
    _strategy_names[name] = None


#: the wire the robot rides: bending under its weight (`line.loaded.LoadedSection`, issue 15) or
#: the ledger's catenary under the wire's own weight only (`LineSection`, the paper's model)
LINE_MODELS = ("loaded", "unloaded")


#: winding-temperature estimators: the paper's steady-state mapping, the Kalman observer (which
#: learns each motor's thermal values, issue 22), the same observer on the robot file's fixed
#: values, or "auto" (each strategy's own: :func:`linewalk.control.assemble.estimator_name`)
ESTIMATORS = ("auto", "paper-mapping", "observer", "observer-fixed")


#: the shortest integration step [s]: the plant averages the chopper's PWM (kHz) and the
#: motors' electrical transients (L/R well under 1 ms) over a step and integrates the thermal
#: nodes exactly, so no step below 10 ms adds accuracy (the convergence test's 0.25 s already
#: agrees with 0.5 s); a shorter one only multiplies the steps (1e-300 s never ends)
MIN_STEP_S = 0.01


#: the longest integration step [s] (the supervisor's and the controllers' sample period)
MAX_STEP_S = 5.0


class SimulationSettings(Record):
    """Integration settings. The default step is the one the convergence test shows accurate."""

    step_s: float = Field(default=0.5, ge=MIN_STEP_S, le=MAX_STEP_S, allow_inf_nan=False)
    """integration and control step [s], :data:`MIN_STEP_S` to :data:`MAX_STEP_S`"""
    max_time_s: float = Field(default=86_400.0, gt=0.0, allow_inf_nan=False)
    seed: int = 0
    final_hold_s: float = Field(default=0.0, ge=0.0, le=86_400.0, allow_inf_nan=False)
    """after the mission completes, stay clamped at the last tower this long [s] (a cool-down
    hold: with a winding thermometer, the excitation that shows the winding's own node)"""


class PlantSettings(Record):
    """``[plant]``: the robot the twin's plant is, apart from the robot the controller believes
    (the mission's ``robot``). ``robot`` is a preset name or a TOML path relative to the mission
    file (default: the mission's robot); ``front_motor`` and ``rear_motor`` replace the motors
    that robot names (a preset name or a TOML path relative to the mission file)."""

    robot: str | None = Field(default=None, min_length=1)
    front_motor: str | None = Field(default=None, min_length=1)
    rear_motor: str | None = Field(default=None, min_length=1)

    @model_validator(mode="after")
    def _names_something(self) -> PlantSettings:
        check(
            not (self.robot is None and self.front_motor is None and self.rear_motor is None),
            "robot",
            self.robot,
            "a robot preset or TOML path, or front_motor or rear_motor ([plant] names nothing; "
            "leave the table out for a plant that is the mission's robot)",
        )
        return self


class MissionConfig(Record):
    name: str
    ledger: str = Field(min_length=1, description="tower ledger CSV, relative to the mission file")
    robot: str = "default"
    ambient_temperature_c: float = Field(ge=-40.0, le=60.0, allow_inf_nan=False)
    """the air's temperature; with a ``[weather]`` table its value at the start (may be left
    out there)"""
    initial_temperature_c: float | None = Field(default=None, ge=-40.0, le=150.0)
    strategy: str = "paper"
    estimator: str = "auto"
    line_model: str = "loaded"
    wire: str = Field(default="gs-7x3.15", min_length=1, description="wire preset or TOML path")
    simulation: SimulationSettings = SimulationSettings()
    safety: SafetyLimits = SafetyLimits()
    supervisor: SupervisorParams = SupervisorParams()
    paper: PaperStrategyParams = PaperStrategyParams()
    optimal: AllocatorParams = AllocatorParams()
    weather: WeatherParams | None = None
    """air, wind and sun on the motors over time (:mod:`linewalk.core.weather`); without it one
    constant ambient in still air"""
    plant: PlantSettings | None = None
    """the plant's robot apart from the controller's (the twin only; None: the mission's robot)"""
    robot_speed_cooling: bool = True
    """with ``[weather]``: the robot's own speed along the wire cools the housings like a head
    wind (false: the wind alone; calm air is then the datasheet's still air)"""


def run_ambient_c(
    config: MissionConfig, ambient_c: float | None, source: str = "ambient_c"
) -> float:
    """The air temperature [°C] a run starts in: the mission's ``ambient_temperature_c``, or
    ``ambient_c`` checked as that field is in a mission file (finite, −40…60 °C): an override
    from a command line, a keyword or a sweep is input like the file (ParameterError)."""
    if ambient_c is None:
        return config.ambient_temperature_c
    return float(validate_field(MissionConfig, "ambient_temperature_c", ambient_c, source))


def run_step_s(config: MissionConfig, step_s: float | None, source: str = "step_s") -> float:
    """The run's step [s]: the mission's ``[simulation] step_s``, or ``step_s`` checked as that
    field is (0.01 s ≤ step ≤ 5 s; ParameterError)."""
    if step_s is None:
        return config.simulation.step_s
    return float(validate_field(SimulationSettings, "step_s", step_s, source))
