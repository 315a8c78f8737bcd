"""The plant's robot apart from the controller's (issue 22 item 1): ``[plant]`` in a mission file
and :meth:`Mission.with_plant_robot`; scaled motors (:mod:`linewalk.core.params.mismatch`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError
from linewalk.core.params.mismatch import scaled_motor
from tests.conftest import make_mission

ROWS = [("1", 120.0, 100.0), ("2", 100.0, 80.0), ("3", None, 90.0)]


def _motor_file(folder: Path, factors: dict[str, float], name: str = "hot.toml") -> Path:
    robot = presets.load("robot", "default")
    motor = scaled_motor(presets.load("motor", robot.front_motor), factors)
    data = motor.model_dump()
    data["estimates"] = list(data["estimates"])
    path = folder / name
    path.write_text(presets.dump_toml(data), encoding="utf-8")
    return path


def test_scaled_motor_scales_the_named_values_and_their_time_constants() -> None:
    m = presets.load("motor", presets.load("robot", "default").front_motor)
    s = scaled_motor(m, {"R_th1": 1.1, "R_th2": 0.8, "C_w": 1.2, "C_s": 1.25, "I_0": 0.9})
    assert s.thermal_resistance_winding_housing_k_per_w == pytest.approx(
        1.1 * m.thermal_resistance_winding_housing_k_per_w
    )
    assert s.thermal_resistance_housing_ambient_k_per_w == pytest.approx(
        0.8 * m.thermal_resistance_housing_ambient_k_per_w
    )
    assert s.winding_heat_capacity_j_per_k == pytest.approx(1.2 * m.winding_heat_capacity_j_per_k)
    assert s.housing_heat_capacity_j_per_k == pytest.approx(1.25 * m.housing_heat_capacity_j_per_k)
    assert s.no_load_current_a == pytest.approx(0.9 * m.no_load_current_a)
    assert s.terminal_resistance_ohm == m.terminal_resistance_ohm
    assert "R_th2×0.8" in s.name
    with pytest.raises(ParameterError, match="R_th3"):
        scaled_motor(m, {"R_th3": 1.1})
    with pytest.raises(ParameterError, match="R_th2 = -1"):
        scaled_motor(m, {"R_th2": -1.0})


def test_a_mission_without_plant_is_its_own_plant(tmp_path: Path) -> None:
    mission = make_mission(tmp_path, ROWS)
    assert mission.plant is None
    assert mission.plant_drivetrain() == mission.drivetrain()
    own, plant = mission.robot_names()
    assert own == plant == mission.robot.name


def test_plant_table_loads_the_plant_motors_apart(tmp_path: Path) -> None:
    hot = _motor_file(tmp_path, {"R_th2": 1.2})
    mission = make_mission(tmp_path, ROWS, plant={"front_motor": hot.name})
    assert mission.plant is not None
    assert mission.front_motor.name == mission.rear_motor.name  # the controller's: datasheet
    plant_dt, own_dt = mission.plant_drivetrain(), mission.drivetrain()
    ratio = (
        plant_dt.front.thermal.housing_ambient_resistance_k_per_w
        / own_dt.front.thermal.housing_ambient_resistance_k_per_w
    )
    assert ratio == pytest.approx(1.2)
    assert plant_dt.rear == own_dt.rear
    assert "R_th2×1.2" in mission.robot_names()[1]


def test_plant_table_refuses_unknown_keys_and_nothing(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"plant\.front_motr"):
        make_mission(tmp_path, ROWS, plant={"front_motr": "x.toml"})
    with pytest.raises(ParameterError, match="robot"):
        make_mission(tmp_path, ROWS, plant={})
    with pytest.raises(ParameterError, match=r"\[plant\].*file not found|not found|No such"):
        make_mission(tmp_path, ROWS, plant={"robot": "missing.toml"})


def test_with_plant_robot_keeps_the_controller_robot(tmp_path: Path) -> None:
    mission = make_mission(tmp_path, ROWS)
    hot = _motor_file(tmp_path, {"R_th1": 0.9}, "cold.toml")
    robot = presets.load("robot", "default").model_dump()
    robot["name"] = "the real one"
    robot["front_motor"] = robot["rear_motor"] = str(hot)
    (tmp_path / "real.toml").write_text(presets.dump_toml(_lists(robot)), encoding="utf-8")
    other = mission.with_plant_robot("real.toml", base_dir=tmp_path)
    assert other.robot == mission.robot and other.drivetrain() == mission.drivetrain()
    assert other.plant is not None and other.plant.robot.name == "the real one"
    assert other.plant_drivetrain().rear.thermal != mission.drivetrain().rear.thermal


def _lists(data: dict) -> dict:
    return {
        k: (list(v) if isinstance(v, tuple) else _lists(v) if isinstance(v, dict) else v)
        for k, v in data.items()
        if v is not None
    }
