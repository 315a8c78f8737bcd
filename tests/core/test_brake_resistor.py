"""The brake resistor's lumped thermal node (core/models/brake_resistor.py) and its figures in the
robot file (issue 24 item 5): hand values, the exact step against an ODE solver, step sizes,
the preset and bad input."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from linewalk.core.models import brake_resistor as br
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError, build
from linewalk.core.params.records import RobotParams
from linewalk.core.params.safety import SupervisorParams

NODE = br.ResistorNode(0.5, 1.0e-4, 8.75, 40.0)
NEW_FIELDS = (
    "resistor_thermal_resistance_k_per_w",
    "resistor_heat_capacity_j_per_k",
    "resistor_temperature_coefficient_per_k",
    "resistor_max_temperature_c",
    "resistance_follows_temperature",
)


def robot_data() -> dict[str, Any]:
    return copy.deepcopy(presets.load("robot", "default").model_dump())


def robot_error(data: dict[str, Any]) -> str:
    with pytest.raises(ParameterError) as info:
        build(RobotParams, data, "test robot")
    return str(info.value)


# --- hand values --------------------------------------------------------------------------------


def test_steady_state_of_a_held_power_is_power_times_resistance_plus_ambient() -> None:
    # 2 W into 8.75 K/W from 38 °C air: 38 + 17.5 = 55.5 °C
    assert br.steady_state_for_power_c(NODE, 2.0, 38.0) == pytest.approx(55.5, abs=1e-12)
    # the exact step reaches it after many time constants (350 s here) and starts where it is
    assert br.step_power_c(NODE, 38.0, 2.0, 38.0, 50 * NODE.time_constant_s) == pytest.approx(
        55.5, abs=1e-9
    )
    assert br.step_power_c(NODE, 38.0, 2.0, 38.0, 0.0) == 38.0


def test_one_time_constant_covers_1_minus_1_over_e_of_the_rise() -> None:
    tau = NODE.time_constant_s
    assert tau == pytest.approx(350.0)
    got = br.step_power_c(NODE, 20.0, 4.0, 20.0, tau)
    assert got == pytest.approx(20.0 + 35.0 * (1.0 - math.exp(-1.0)), rel=1e-12)


def test_resistance_follows_its_temperature_coefficient() -> None:
    assert br.resistance_ohm(NODE, 25.0) == 0.5
    # 100 ppm/K over 100 K: +1 %
    assert br.resistance_ohm(NODE, 125.0) == pytest.approx(0.505, rel=1e-12)


def test_steady_state_with_r_of_t_is_the_fixed_point() -> None:
    i2 = 9.0
    t = br.steady_state_c(NODE, i2, 30.0)
    assert t == pytest.approx(30.0 + 8.75 * br.resistance_ohm(NODE, t) * i2, abs=1e-9)
    runaway = br.ResistorNode(0.5, 1.0e-3, 100.0, 40.0)  # α·R·R_th·I² = 0.05·I² ≥ 1 at I² = 20
    assert br.steady_state_c(runaway, 25.0, 30.0) == math.inf


# --- the exact step ------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, 1.0e-4, 1.0e-3])
def test_the_exact_step_matches_an_ode_solver(alpha: float) -> None:
    node = br.ResistorNode(0.5, alpha, 8.75, 40.0)
    i2, ambient, t0, h = 16.0, 35.0, 60.0, 900.0

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        heat = br.resistance_ohm(node, float(y[0])) * i2
        return [(heat - (y[0] - ambient) / node.thermal_resistance_k_per_w) / 40.0]

    ode = solve_ivp(rhs, (0.0, h), [t0], rtol=1e-12, atol=1e-12, method="LSODA")
    assert br.step(node, t0, i2, ambient, h) == pytest.approx(float(ode.y[0, -1]), abs=1e-8)


def test_without_a_temperature_coefficient_the_two_steps_agree() -> None:
    node = br.ResistorNode(0.5, 0.0, 8.75, 40.0)
    i2 = 12.0
    assert br.step(node, 50.0, i2, 30.0, 123.0) == pytest.approx(
        br.step_power_c(node, 50.0, 0.5 * i2, 30.0, 123.0), abs=1e-12
    )


def test_a_held_power_does_not_depend_on_the_step_size() -> None:
    one = br.step_power_c(NODE, 40.0, 3.0, 38.0, 600.0)
    many = 40.0
    for _ in range(1200):
        many = br.step_power_c(NODE, many, 3.0, 38.0, 0.5)
    assert many == pytest.approx(one, abs=1e-10)


def test_a_varying_power_held_per_step_converges_with_the_step() -> None:
    """P(t) = 3·(1 + sin(t/100)) held over each step: the error against the ODE falls about in
    proportion to the step (first order), and is below 0.05 K at the twin's 0.5 s."""
    ambient, horizon = 38.0, 1200.0

    def power(t: float) -> float:
        return 3.0 * (1.0 + math.sin(t / 100.0))

    def rhs(t: float, y: np.ndarray) -> list[float]:
        return [(power(t) - (y[0] - ambient) / 8.75) / 40.0]

    exact = float(solve_ivp(rhs, (0.0, horizon), [ambient], rtol=1e-12, atol=1e-12).y[0, -1])
    errors = []
    for h in (8.0, 4.0, 2.0, 0.5):
        t, temp = 0.0, ambient
        for _ in range(round(horizon / h)):
            temp = br.step_power_c(NODE, temp, power(t), ambient, h)
            t += h
        errors.append(abs(temp - exact))
    assert errors[0] > errors[1] > errors[2] > errors[3]
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.2)
    assert errors[3] < 0.05


# --- the robot file ------------------------------------------------------------------------------


def test_the_default_robot_has_the_cited_resistor() -> None:
    chop = presets.load("robot", "default").brake_chopper
    node = br.node_of(chop)
    # the HSA50 in free air: 20 W derating to zero at 200 °C from 25 °C
    assert chop.resistor_thermal_resistance_k_per_w == pytest.approx((200.0 - 25.0) / 20.0)
    assert chop.resistor_max_temperature_c == 200.0
    assert node.temperature_coefficient_per_k == 1.0e-4
    assert node.resistance_ref_ohm == chop.resistance_ohm
    assert not chop.resistance_follows_temperature


def test_an_old_robot_file_without_the_resistor_fields_loads_with_the_defaults() -> None:
    data = robot_data()
    for name in NEW_FIELDS:
        del data["brake_chopper"][name]
    chop = build(RobotParams, data, "old robot").brake_chopper
    assert chop.resistor_thermal_resistance_k_per_w == 8.75
    assert chop.resistor_heat_capacity_j_per_k == 40.0
    assert chop.resistor_max_temperature_c == 200.0
    assert chop.resistance_follows_temperature is False


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("resistor_max_temperature_c", 20.0, "above 25 °C"),
        ("resistor_max_temperature_c", 500.0, "at most 350 °C"),
        ("resistor_thermal_resistance_k_per_w", -1.0, "greater than 0"),
        ("resistor_heat_capacity_j_per_k", 0.0, "greater than 0"),
        ("resistor_temperature_coefficient_per_k", 0.01, "less than or equal to 0.001"),
    ],
)
def test_bad_resistor_values_are_rejected_naming_the_field(
    field: str, value: float, expected: str
) -> None:
    data = robot_data()
    data["brake_chopper"][field] = value
    msg = robot_error(data)
    assert f"brake_chopper.{field}" in msg
    assert repr(value) in msg
    assert expected in msg


def test_the_guards_margins_must_be_ordered() -> None:
    with pytest.raises(ParameterError) as info:
        build(
            SupervisorParams,
            {"brake_resistor_front_margin_k": 10.0, "brake_resistor_powered_margin_k": 15.0},
            "test supervisor",
        )
    msg = str(info.value)
    assert "brake_resistor_front_margin_k = 10.0 K" in msg
    assert "above brake_resistor_powered_margin_k = 15 K" in msg
