"""``linewalk check --plant-robot`` says when a mission is feasible on the datasheet but not on
the given robot (issue 22 item 4)."""

from __future__ import annotations

from pathlib import Path

from conftest import with_plant_motors

from linewalk.core.mission import load_mission
from linewalk.running.planning.check import EXIT_FEASIBLE, EXIT_NEEDS_HELP, check_mission

ROOT = Path(__file__).resolve().parents[2]
HOUSINGS_4X = {"R_th2": 4.0, "R_th1": 1.1}


def test_a_plant_robot_that_needs_stops_where_the_datasheet_does_not_is_said():
    """The reference mission at 38 °C is feasible on the datasheet; on a robot whose housings
    cool four times worse the twin must stop to cool: exit 3, and the check says that the
    datasheet robot would not need it."""
    mission = load_mission(ROOT / "examples" / "reference-114-119.toml")
    check = check_mission(with_plant_motors(mission, HOUSINGS_4X, HOUSINGS_4X))
    assert check.datasheet_exit_code == EXIT_FEASIBLE
    assert check.exit_code == EXIT_NEEDS_HELP
    assert check.worse_than_the_datasheet
    assert "R_th2×4" in str(check.plant_robot)
    assert "feasible on the datasheet but not on this robot" in check.lines()[-1]
    data = check.to_dict()
    assert data["datasheet_exit_code"] == EXIT_FEASIBLE and data["exit_code"] == EXIT_NEEDS_HELP


def test_without_a_plant_robot_the_check_runs_once_and_says_nothing_of_it():
    mission = load_mission(ROOT / "examples" / "reference-114-119.toml")
    check = check_mission(mission)
    assert check.datasheet_exit_code is None and not check.worse_than_the_datasheet
    assert "datasheet_exit_code" not in check.to_dict()
    assert not any("plant robot" in line for line in check.lines())
