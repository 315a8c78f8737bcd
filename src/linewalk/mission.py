"""A mission as declarative data: tower ledger, robot, ambient, strategy settings (TOML).

Units are converted once, here; everything downstream receives validated records.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import Field

from linewalk.control.safety import SafetyLimits
from linewalk.control.strategies import PaperStrategyParams
from linewalk.control.supervisor import SupervisorParams
from linewalk.drivetrain import Drivetrain
from linewalk.line.ledger import load_ledger
from linewalk.line.section import LineSection
from linewalk.params import presets
from linewalk.params.allocator import AllocatorParams
from linewalk.params.base import ParameterError, Record, build, unknown_name
from linewalk.params.records import GearheadParams, MotorParams, RobotParams

STRATEGIES = ("servo", "baseline", "paper", "optimal", "offline-optimum")
#: winding-temperature estimators: the paper's steady-state mapping, the Kalman observer, or
#: "auto" (each strategy's own, STRATEGY_ESTIMATORS)
ESTIMATORS = ("auto", "paper-mapping", "observer")
#: the estimator each strategy runs with under "auto": the paper's strategy (and the two simple
#: ones it is compared with) with the paper's steady-state mapping, as published; the
#: look-ahead strategies with the observer that belongs to them (issue 4: it follows the
#: winding through transients, where the mapping jumps to the steady state at once, and leads
#: the lagging flange sensor)
STRATEGY_ESTIMATORS = {
    "servo": "paper-mapping",
    "baseline": "paper-mapping",
    "paper": "paper-mapping",
    "optimal": "observer",
    "offline-optimum": "observer",
}


def estimator_name(strategy: str, estimator: str) -> str:
    """The estimator a strategy runs with: ``estimator`` unless it is "auto"."""
    return STRATEGY_ESTIMATORS.get(strategy, "paper-mapping") if estimator == "auto" else estimator


class SimulationSettings(Record):
    """Integration settings. The default step is the one the convergence test shows accurate."""

    step_s: float = Field(default=0.5, gt=0.0, le=5.0, allow_inf_nan=False)
    max_time_s: float = Field(default=86_400.0, gt=0.0, allow_inf_nan=False)
    seed: int = 0
    final_hold_s: float = Field(default=0.0, ge=0.0, le=86_400.0, allow_inf_nan=False)
    """after the mission completes, stay clamped at the last tower this long [s] (a cool-down
    hold: with a winding thermometer, the excitation that shows the winding's own node)"""


class MissionConfig(Record):
    name: str
    ledger: str = Field(min_length=1, description="tower ledger CSV, relative to the mission file")
    robot: str = "default"
    ambient_temperature_c: float = Field(ge=-40.0, le=60.0, allow_inf_nan=False)
    initial_temperature_c: float | None = Field(default=None, ge=-40.0, le=150.0)
    strategy: str = "paper"
    estimator: str = "auto"
    simulation: SimulationSettings = SimulationSettings()
    safety: SafetyLimits = SafetyLimits()
    supervisor: SupervisorParams = SupervisorParams()
    paper: PaperStrategyParams = PaperStrategyParams()
    optimal: AllocatorParams = AllocatorParams()


@dataclass(frozen=True)
class Mission:
    """A loaded, validated mission: the config plus everything it names."""

    config: MissionConfig
    line: LineSection
    robot: RobotParams
    front_motor: MotorParams
    rear_motor: MotorParams
    gearhead: GearheadParams
    source: str

    def drivetrain(self, thermal_scale: float = 1.0) -> Drivetrain:
        return Drivetrain.build(
            self.robot, self.front_motor, self.rear_motor, self.gearhead, thermal_scale
        )


def mission_from_dict(data: dict[str, Any], base_dir: Path, source: str = "<mission>") -> Mission:
    config = build(MissionConfig, data, source)
    for field, value, valid in (
        ("strategy", config.strategy, STRATEGIES),
        ("estimator", config.estimator, ESTIMATORS),
    ):
        if value not in valid:
            raise ParameterError(
                f"invalid MissionConfig in {source}:\n  - " + unknown_name(field, value, valid)
            )
    ledger_path = Path(config.ledger)
    if not ledger_path.is_absolute():
        ledger_path = base_dir / ledger_path
    if not ledger_path.is_file():
        raise ParameterError(
            f"invalid MissionConfig in {source}:\n  - ledger = {config.ledger!r}: file not found:"
            f" {ledger_path} (expected a tower ledger CSV, relative to the mission file)"
        )
    line = load_ledger(ledger_path)
    robot: RobotParams = presets.load("robot", config.robot, base_dir)
    # a robot file names its motors and gearhead relative to itself
    robot_dir = (base_dir / config.robot).parent if config.robot.endswith(".toml") else base_dir
    front = presets.load("motor", robot.front_motor, robot_dir)
    rear = presets.load("motor", robot.rear_motor, robot_dir)
    gear = presets.load("gearhead", robot.gearhead, robot_dir)
    return Mission(config, line, robot, front, rear, gear, source)


def load_mission(path: str | Path) -> Mission:
    """Load a mission TOML file; relative paths inside it are relative to the file."""
    path = Path(path)
    return mission_from_dict(presets.read_toml(path), path.parent, str(path))
