"""Tests for linewalk.core.params (records, build, presets) and mission-level input errors.

Layers: every bundled preset loads, cites a source and matches the datasheet facts it claims
(docs/parameters.md, converted by hand here); derived values are computed, not stored;
and every kind of bad input gives a ParameterError whose message names the field (dotted path
when nested), the value with its unit, and what was expected.
"""

from __future__ import annotations

import copy
import math
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
from pydantic import ValidationError

from linewalk.core.mission import load_mission, mission_from_dict
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError, build
from linewalk.core.params.records import BatteryParams, GearheadParams, MotorParams, RobotParams

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


def dump(kind: str, name: str) -> dict[str, Any]:
    return copy.deepcopy(presets.load(kind, name).model_dump())


def error_of(cls: type, data: dict[str, Any]) -> str:
    with pytest.raises(ParameterError) as info:
        build(cls, data, "test input")
    return str(info.value)


def reference_mission_data() -> dict[str, Any]:
    return presets.read_toml(EXAMPLES / "reference-114-119.toml")


def mission_error(data: dict[str, Any]) -> str:
    with pytest.raises(ParameterError) as info:
        mission_from_dict(data, EXAMPLES, "test mission")
    return str(info.value)


# --- presets -------------------------------------------------------------------------------------


def test_available_lists_the_bundled_presets() -> None:
    assert presets.available("motor") == ["re40-148867", "re40-148877"]
    assert presets.available("gearhead") == ["gp42c-203115"]
    assert presets.available("robot") == ["default"]


@pytest.mark.parametrize(
    ("kind", "name"),
    [(kind, name) for kind in presets.KINDS for name in presets.available(kind)],
)
def test_every_bundled_preset_loads_cites_a_source_and_names_real_estimates(
    kind: str, name: str
) -> None:
    record = presets.load(kind, name)
    assert isinstance(record, presets.KINDS[kind])
    assert len(record.source.strip()) > 20  # a citation, not a placeholder
    fields = set(type(record).model_fields)
    assert set(record.estimates) <= fields, "estimates must name real fields"


def test_robot_preset_references_loadable_presets() -> None:
    robot = presets.load("robot", "default")
    for motor in (robot.front_motor, robot.rear_motor):
        assert motor in presets.available("motor")
    assert robot.gearhead in presets.available("gearhead")
    assert robot.estimates  # no published robot figures: must be marked as estimates


def test_re40_148877_matches_the_current_datasheet_converted_to_si() -> None:
    # parameters.md, current sheet, converted by hand (rpm × 2π/60, mNm → N·m, g·cm² → kg·m²).
    m = presets.load("motor", "re40-148877")
    assert m.nominal_voltage_v == 48.0
    assert m.terminal_resistance_ohm == 1.13
    assert m.terminal_inductance_h == pytest.approx(0.33e-3, rel=1e-12)
    assert m.torque_constant_n_m_per_a == pytest.approx(60.3e-3, rel=1e-12)
    assert m.speed_constant_rad_per_s_per_v == pytest.approx(158 * RPM, rel=1e-5)  # 16.5457
    assert m.no_load_speed_rad_per_s == pytest.approx(7590 * RPM, rel=1e-5)  # 794.82
    assert m.nominal_speed_rad_per_s == pytest.approx(7000 * RPM, rel=1e-5)  # 733.04
    assert m.max_speed_rad_per_s == pytest.approx(12000 * RPM, rel=1e-5)  # 1256.64
    assert m.no_load_current_a == pytest.approx(68.6e-3, rel=1e-12)
    assert (m.nominal_torque_n_m, m.nominal_current_a) == (0.187, 3.17)
    assert m.rotor_inertia_kg_m2 == pytest.approx(137e-7, rel=1e-12)
    assert m.thermal_resistance_winding_housing_k_per_w == 1.93
    assert m.thermal_resistance_housing_ambient_k_per_w == 4.65
    assert (m.thermal_time_constant_winding_s, m.thermal_time_constant_motor_s) == (41.5, 809.0)
    assert m.max_winding_temperature_c == 155.0
    assert m.estimates == ()


def test_re40_148867_matches_its_datasheet_and_marks_the_estimate() -> None:
    m = presets.load("motor", "re40-148867")
    assert m.terminal_resistance_ohm == 0.299
    assert m.terminal_inductance_h == pytest.approx(0.08e-3, rel=1e-12)
    assert m.torque_constant_n_m_per_a == pytest.approx(30.2e-3, rel=1e-12)
    assert m.speed_constant_rad_per_s_per_v == pytest.approx(317 * RPM, rel=1e-5)  # 33.1963
    assert m.no_load_speed_rad_per_s == pytest.approx(7580 * RPM, rel=1e-5)
    assert (m.no_load_current_a, m.nominal_current_a) == (0.137, 6.0)
    assert m.rotor_inertia_kg_m2 == pytest.approx(142e-7, rel=1e-12)
    assert (m.thermal_time_constant_winding_s, m.thermal_time_constant_motor_s) == (42.8, 809.0)
    # the nominal speed is not in the sheet's facts: it must be listed as an estimate
    assert "nominal_speed_rad_per_s" in m.estimates


def test_gearhead_preset_matches_datasheet() -> None:
    g = presets.load("gearhead", "gp42c-203115")
    assert (g.ratio, g.efficiency, g.max_continuous_torque_n_m) == (12.0, 0.81, 7.5)
    assert g.mass_kg == 0.36
    assert g.max_input_speed_rad_per_s == pytest.approx(8000 * RPM, rel=1e-5)
    assert "back_driving_efficiency" in g.estimates  # not published


def test_derived_properties_are_computed_not_stored() -> None:
    m = presets.load("motor", "re40-148877")
    # C_w = τ_w/R_th1 = 41.5/1.93 = 21.50259 J/K; C_s = τ_s/R_th2 = 809/4.65 = 173.97849 J/K
    assert m.winding_heat_capacity_j_per_k == pytest.approx(21.50259, rel=1e-6)
    assert m.housing_heat_capacity_j_per_k == pytest.approx(173.97849, rel=1e-6)
    # k_e = k_t in SI; friction torque k_t·I_0 = 0.0603·0.0686 = 4.13658e-3 N·m
    assert m.back_emf_constant_v_s_per_rad == m.torque_constant_n_m_per_a
    assert m.friction_torque_n_m == pytest.approx(4.13658e-3, rel=1e-6)
    # change an input and the derived value follows (it is not a stored copy)
    older = m.model_copy(
        update={"thermal_time_constant_winding_s": 41.6, "thermal_time_constant_motor_s": 1120.0}
    )
    assert older.winding_heat_capacity_j_per_k == pytest.approx(41.6 / 1.93, rel=1e-12)
    assert older.housing_heat_capacity_j_per_k == pytest.approx(1120.0 / 4.65, rel=1e-12)
    stored = m.model_dump()
    for derived in (
        "winding_heat_capacity_j_per_k",
        "housing_heat_capacity_j_per_k",
        "back_emf_constant_v_s_per_rad",
        "friction_torque_n_m",
    ):
        assert derived not in stored


def test_records_are_frozen() -> None:
    m = presets.load("motor", "re40-148877")
    with pytest.raises(ValidationError):
        m.terminal_resistance_ohm = 2.0  # type: ignore[misc]


def test_preset_loads_by_relative_path_with_base_dir(tmp_path: Path) -> None:
    text = (
        resources.files("linewalk.core.params") / "presets" / "motor-re40-148877.toml"
    ).read_text(encoding="utf-8")
    (tmp_path / "my-motor.toml").write_text(text.replace("1.13 ", "1.16 "), encoding="utf-8")
    m = presets.load("motor", "my-motor.toml", tmp_path)
    assert m.terminal_resistance_ohm == 1.16


# --- bad input: records --------------------------------------------------------------------------


def test_unknown_key_suggests_the_right_name() -> None:
    data = dump("motor", "re40-148877")
    data["terminal_resistence_ohm"] = data.pop("terminal_resistance_ohm")
    msg = error_of(MotorParams, data)
    assert "unknown key 'terminal_resistence_ohm'" in msg
    assert "did you mean 'terminal_resistance_ohm'?" in msg
    assert "test input" in msg  # where the problem is


def test_unknown_nested_key_uses_dotted_path_and_suggests() -> None:
    data = dump("robot", "default")
    data["battery"]["capacity_a"] = data["battery"].pop("capacity_ah")
    msg = error_of(RobotParams, data)
    assert "unknown key 'battery.capacity_a'" in msg
    assert "did you mean 'capacity_ah'?" in msg


def test_missing_key_names_field_and_unit() -> None:
    data = dump("motor", "re40-148877")
    del data["torque_constant_n_m_per_a"]
    msg = error_of(MotorParams, data)
    assert "missing required key 'torque_constant_n_m_per_a'" in msg
    assert "N·m/A" in msg


def test_negative_resistance() -> None:
    data = dump("motor", "re40-148877")
    data["terminal_resistance_ohm"] = -1.13
    msg = error_of(MotorParams, data)
    assert "terminal_resistance_ohm = -1.13 Ω" in msg
    assert "greater than 0" in msg


def test_efficiency_above_one() -> None:
    data = dump("gearhead", "gp42c-203115")
    data["efficiency"] = 1.2
    msg = error_of(GearheadParams, data)
    assert "efficiency = 1.2" in msg
    assert "less than or equal to 1" in msg


def test_nan_value_is_rejected() -> None:
    data = dump("motor", "re40-148877")
    data["thermal_resistance_winding_housing_k_per_w"] = float("nan")
    msg = error_of(MotorParams, data)
    assert "thermal_resistance_winding_housing_k_per_w = nan K/W" in msg
    assert "finite" in msg


def test_nan_from_a_toml_file_is_rejected(tmp_path: Path) -> None:
    text = (
        resources.files("linewalk.core.params") / "presets" / "motor-re40-148877.toml"
    ).read_text(encoding="utf-8")
    path = tmp_path / "nan.toml"
    path.write_text(text.replace("mass_kg = 0.48", "mass_kg = nan"), encoding="utf-8")
    with pytest.raises(ParameterError) as info:
        presets.load("motor", path)
    msg = str(info.value)
    assert "mass_kg = nan kg" in msg
    assert str(path) in msg


def test_torque_constant_inconsistent_with_speed_constant() -> None:
    # k_t = 0.0603 N·m/A needs k_n ≈ 1/0.0603 = 16.58 rad/s/V; 20 rad/s/V is 21 % off.
    data = dump("motor", "re40-148877")
    data["speed_constant_rad_per_s_per_v"] = 20.0
    msg = error_of(MotorParams, data)
    assert "speed_constant_rad_per_s_per_v = 20.0 rad/s/V" in msg  # value with its unit
    assert "about 1/torque_constant = 16.58 rad/s/V" in msg


def test_initial_soc_outside_limits_direct() -> None:
    data = dump("robot", "default")["battery"]
    data["initial_state_of_charge"] = 0.01
    msg = error_of(BatteryParams, data)
    assert "initial_state_of_charge = 0.01" in msg
    assert "within [0.05, 0.98]" in msg


def test_initial_soc_outside_limits_nested_names_dotted_path() -> None:
    data = dump("robot", "default")
    data["battery"]["initial_state_of_charge"] = 0.99
    msg = error_of(RobotParams, data)
    assert "battery.initial_state_of_charge = 0.99" in msg
    assert "within [0.05, 0.98]" in msg


@pytest.mark.parametrize("engage", [0.3, 0.5])  # descent speed is 0.3 m/s: equal is also wrong
def test_clamp_engage_speed_not_below_descent_speed(engage: float) -> None:
    data = dump("robot", "default")
    data["clamp"]["max_engage_speed_m_per_s"] = engage
    msg = error_of(RobotParams, data)
    assert f"clamp.max_engage_speed_m_per_s = {engage!r} m/s" in msg
    assert "below descent_speed_m_per_s = 0.3 m/s" in msg


def test_every_problem_is_listed() -> None:
    data = dump("motor", "re40-148877")
    data["terminal_resistance_ohm"] = -1.0
    data["efficiency_typo"] = 0.9
    del data["mass_kg"]
    msg = error_of(MotorParams, data)
    assert "terminal_resistance_ohm = -1.0 Ω" in msg
    assert "unknown key 'efficiency_typo'" in msg
    assert "missing required key 'mass_kg'" in msg


def test_unknown_preset_name_suggests() -> None:
    with pytest.raises(ParameterError) as info:
        presets.load("motor", "re40-14887")
    msg = str(info.value)
    assert "unknown motor preset 're40-14887'" in msg
    assert "did you mean 're40-148877'?" in msg
    assert "re40-148867" in msg  # lists what is available


def test_invalid_toml_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nterminal_resistance_ohm = = 1.13\n', encoding="utf-8")
    with pytest.raises(ParameterError) as info:
        presets.load("motor", path)
    msg = str(info.value)
    assert str(path) in msg
    assert "not valid TOML" in msg
    assert "line 2" in msg


def test_missing_preset_file(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="file not found"):
        presets.load("motor", "nowhere.toml", tmp_path)


# --- bad input: missions -------------------------------------------------------------------------


def test_reference_mission_loads() -> None:
    mission = load_mission(EXAMPLES / "reference-114-119.toml")
    assert mission.config.ambient_temperature_c == 38.0
    assert mission.config.strategy == "paper"
    assert mission.front_motor.name == presets.load("motor", "re40-148877").name


def test_mission_misspelt_top_level_key() -> None:
    data = reference_mission_data()
    data["ambient_temprature_c"] = data.pop("ambient_temperature_c")
    msg = mission_error(data)
    assert "unknown key 'ambient_temprature_c'" in msg
    assert "did you mean 'ambient_temperature_c'?" in msg


@pytest.mark.parametrize(
    ("value", "bound"),
    [(75.0, "less than or equal to 60"), (-55.0, "greater than or equal to -40")],
    ids=["hot", "cold"],
)
def test_mission_ambient_out_of_range(value: float, bound: str) -> None:
    data = reference_mission_data()
    data["ambient_temperature_c"] = value
    msg = mission_error(data)
    assert f"ambient_temperature_c = {value!r} °C" in msg
    assert bound in msg


def test_mission_unknown_strategy_suggests() -> None:
    data = reference_mission_data()
    data["strategy"] = "papr"
    msg = mission_error(data)
    assert "strategy = 'papr'" in msg
    assert "did you mean 'paper'?" in msg
    assert "servo, baseline, paper" in msg


def test_mission_missing_ledger_file() -> None:
    # Expected like every other input error: a ParameterError naming the field, the value and
    # the resolved path, not a bare OSError.
    data = reference_mission_data()
    data["ledger"] = "no-such-ledger.csv"
    msg = mission_error(data)
    assert "ledger" in msg
    assert "no-such-ledger.csv" in msg
    assert str(EXAMPLES / "no-such-ledger.csv") in msg


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("flange_resume_c", 85.0, "below flange_stop_c = 80.0 °C"),
        ("flange_resume_c", 80.0, "below flange_stop_c = 80.0 °C"),  # equal is not a hysteresis
        ("winding_resume_c", 150.0, "below winding_stop_c = 150.0 °C"),
    ],
    ids=["flange-above", "flange-equal", "winding-equal"],
)
def test_mission_safety_resume_not_below_stop(key: str, value: float, expected: str) -> None:
    data = reference_mission_data()
    data["safety"][key] = value
    msg = mission_error(data)
    assert f"safety.{key} = {value!r} °C" in msg
    assert expected in msg


def test_mission_nested_rate_shows_its_unit() -> None:
    # A field error inside [paper]: dotted path, value and unit (1/s, like copper's 1/K).
    data = reference_mission_data()
    data["paper"]["front_share_rate_per_s"] = -0.1
    msg = mission_error(data)
    assert "paper.front_share_rate_per_s = -0.1 1/s" in msg
    assert "greater than 0" in msg


def test_mission_file_invalid_toml(tmp_path: Path) -> None:
    path = tmp_path / "mission.toml"
    path.write_text('name = "x"\nambient_temperature_c = 38.0\n[safety\n', encoding="utf-8")
    with pytest.raises(ParameterError) as info:
        load_mission(path)
    msg = str(info.value)
    assert str(path) in msg
    assert "not valid TOML" in msg


# ------------------------------------------------------------------ a run's own overrides


def _overridden_runs():
    from linewalk.control.optimal.offline import offline_optimum
    from linewalk.edge.runtime.hardware import SimHardware
    from linewalk.running.batch import Scenario, run_batch
    from linewalk.running.planning.check import check_mission
    from linewalk.running.sim.simulator import simulate

    def batch(mission, **kw):
        (result,) = run_batch([Scenario(mission, "paper", **kw)])
        if result.error:  # a failed scenario is a result: its error is the message
            raise ParameterError(result.error)

    return {
        "simulate": lambda m, **kw: simulate(m, "paper", **kw),
        "check_mission": lambda m, ambient_c: check_mission(m, ambient_c=ambient_c),
        "offline_optimum": lambda m, ambient_c: offline_optimum(m, ambient_c),
        "SimHardware": lambda m, ambient_c: SimHardware(m, ambient_c=ambient_c),
        "run_batch": batch,
    }


@pytest.mark.parametrize(
    "entry", ["simulate", "check_mission", "offline_optimum", "SimHardware", "run_batch"]
)
@pytest.mark.parametrize(
    ("ambient_c", "named"),
    [
        (1e6, "ambient_temperature_c = 1000000.0 °C: Input should be less than or equal to 60"),
        (-41.0, "ambient_temperature_c = -41.0 °C: Input should be greater than or equal to -40"),
        (math.nan, "ambient_temperature_c = nan °C: Input should be a finite number"),
    ],
)
def test_an_ambient_given_to_a_run_is_checked_as_the_mission_files_is(entry, ambient_c, named):
    """An ambient passed to a run (a keyword, --ambient-c, a sweep's scenario) is input like the
    mission file's: the file's own bounds, before any work, with the field, value and unit."""
    mission = load_mission(EXAMPLES / "reference-114-119.toml")
    with pytest.raises(ParameterError) as error:
        _overridden_runs()[entry](mission, ambient_c=ambient_c)
    assert named in str(error.value)


@pytest.mark.parametrize("entry", ["simulate", "run_batch"])
@pytest.mark.parametrize(
    ("step_s", "named"),
    [
        (100.0, "step_s = 100.0 s"),
        (0.0, "step_s = 0.0 s"),
        (1e-300, "step_s = 1e-300 s: Input should be greater than or equal to 0.01"),
    ],
)
def test_a_step_given_to_a_run_is_checked_as_the_mission_files_is(entry, step_s, named):
    mission = load_mission(EXAMPLES / "reference-114-119.toml")
    with pytest.raises(ParameterError) as error:
        _overridden_runs()[entry](mission, step_s=step_s)
    assert named in str(error.value)


# ------------------------------------------------------------- the robot's encoder limit


def _robot_with_encoder(folder: Path, encoder_c: float) -> str:
    """A copy of the default robot, its encoder limit ``encoder_c``, as a file in ``folder``."""
    import re

    text = (resources.files("linewalk.core.params") / "presets" / "robot-default.toml").read_text()
    text, n = re.subn(
        r"(?m)^encoder_max_temperature_c = .*$", f"encoder_max_temperature_c = {encoder_c}", text
    )
    assert n == 1
    path = folder / "robot.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize(("encoder_c", "stop_c"), [(75.0, 80.0), (80.0, 80.0), (84.0, 80.0)])
def test_a_flange_stop_not_below_the_encoder_limit_is_refused(tmp_path, encoder_c, stop_c):
    """The supervisor stops on flange_stop_c alone: a stop level at or above the robot's
    encoder limit (or inside the margin for the sensor's lag) is refused, naming both."""
    data = reference_mission_data()
    data["robot"] = _robot_with_encoder(tmp_path, encoder_c)
    data["safety"]["flange_stop_c"] = stop_c
    msg = mission_error(data)
    assert f"safety.flange_stop_c = {stop_c!r} °C" in msg
    assert f"encoder_max_temperature_c = {encoder_c!r} °C" in msg
    assert f"at most {encoder_c - 5:g} °C, 5 K below" in msg


def test_a_flange_stop_within_the_encoder_margin_loads(tmp_path):
    data = reference_mission_data()
    data["robot"] = _robot_with_encoder(tmp_path, 85.0)  # the paper's 80 against 85 °C
    data["safety"]["flange_stop_c"] = 80.0
    mission = mission_from_dict(data, EXAMPLES, "test mission")
    assert mission.robot.encoder_max_temperature_c == 85.0


def test_a_mission_files_step_below_the_models_resolution_is_refused() -> None:
    """1e-300 s once hung `check` in the thermal step's expm: a step below 10 ms (the models
    average the PWM and the electrical transients) is refused, naming the field."""
    data = reference_mission_data()
    data.setdefault("simulation", {})["step_s"] = 1e-300
    msg = mission_error(data)
    assert "simulation.step_s = 1e-300 s: Input should be greater than or equal to 0.01" in msg
    data["simulation"]["step_s"] = 0.01
    assert mission_from_dict(data, EXAMPLES, "m").config.simulation.step_s == 0.01


def _robot_with_speeds(folder: Path, **speeds: float) -> str:
    """A copy of the default robot with these speed lines changed, as a file in ``folder``."""
    import re

    text = (resources.files("linewalk.core.params") / "presets" / "robot-default.toml").read_text()
    for key, value in speeds.items():
        text, n = re.subn(rf"(?m)^{key} = \S+", f"{key} = {value}", text)
        assert n == 1
    path = folder / "robot.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("max_speed", [0.31, 0.35, 0.367])
def test_a_max_speed_inside_the_working_speeds_tolerance_band_is_refused(tmp_path, max_speed):
    """The supervisor brakes powered above 0.95 × max speed, and a working speed may run
    (1 + speed_tolerance) × itself + 0.02 m/s before braking counts as short: a max speed of
    0.31 against 0.30 m/s switched powered braking on and off every 5 s (453 events)."""
    data = reference_mission_data()
    data["robot"] = _robot_with_speeds(
        tmp_path,
        descent_speed_m_per_s=0.3,
        servo_speed_m_per_s=0.3,
        max_speed_m_per_s=max_speed,
    )
    msg = mission_error(data)
    assert f"max_speed_m_per_s = {max_speed!r} m/s" in msg
    assert "expected at least 0.368 m/s for descent_speed_m_per_s = 0.3 m/s" in msg
    assert "0.95 × the maximum speed" in msg and "supervisor.speed_tolerance = 0.1" in msg


def test_the_speed_band_follows_the_tolerance_and_the_look_aheads_descent(tmp_path):
    data = reference_mission_data()
    data["robot"] = _robot_with_speeds(tmp_path, max_speed_m_per_s=0.6)  # servo 0.5 m/s
    assert "servo_speed_m_per_s = 0.5 m/s" in mission_error(data)
    data["supervisor"] = {"speed_tolerance": 0.05}  # 0.545 / 0.95 = 0.574 m/s
    assert mission_from_dict(data, EXAMPLES, "m").robot.max_speed_m_per_s == 0.6
    data["optimal"] = {"max_descent_speed_m_per_s": 0.55}
    assert "optimal.max_descent_speed_m_per_s = 0.55 m/s" in mission_error(data)
