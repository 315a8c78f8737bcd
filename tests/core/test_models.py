"""Tests for linewalk.core.models (motor, derating, gearhead, robot, battery, sensors), in layers:
hand-computed values (shown in the comments, datasheet values from docs/parameters.md),
physics invariants, and consistency with the thermal network's steady state."""

from __future__ import annotations

import itertools
import math

import pytest

from linewalk.core.drivetrain import motor_unit
from linewalk.core.models import battery, derating, gearhead, motor, robot, sensors
from linewalk.core.models.thermal import steady_state
from linewalk.core.params import presets
from linewalk.core.units import GRAVITY_M_PER_S2


@pytest.fixture(scope="module")
def re40():
    return presets.load("motor", "re40-148877")


# --- motor ---------------------------------------------------------------------------------------


def test_winding_resistance_hand_values() -> None:
    # R(155 °C) = 1.13·(1 + 0.0039·130) = 1.13·1.507 = 1.70291 Ω (the brief's "1.70293" is a
    # rounding slip in the last digit); R(−30 °C) = 1.13·(1 − 0.0039·55) = 0.887615 Ω.
    assert motor.winding_resistance_ohm(155.0, 1.13) == pytest.approx(1.70291, rel=1e-12)
    assert motor.winding_resistance_ohm(-30.0, 1.13) == pytest.approx(0.887615, rel=1e-12)
    assert motor.winding_resistance_ohm(25.0, 1.13) == 1.13
    # other reference temperature and coefficient: 2·(1 + 0.004·(70 − 20)) = 2.4 Ω
    assert motor.winding_resistance_ohm(70.0, 2.0, 20.0, 0.004) == pytest.approx(2.4, rel=1e-12)


def test_back_emf_torque_and_no_load_loss_hand_values(re40) -> None:
    # parameters.md: 1 m/s through 12:1 on a 0.05 m wheel → ω_m = 240 rad/s, E ≈ 14.5 V:
    # E = 0.0603·240 = 14.472 V.
    assert motor.back_emf_v(re40.back_emf_constant_v_s_per_rad, 12.0 * 1.0 / 0.05) == (
        pytest.approx(14.472, rel=1e-12)
    )
    # k_t·I_N = 0.0603·3.17 = 0.191151 N·m
    assert motor.electromagnetic_torque_n_m(0.0603, 3.17) == pytest.approx(0.191151, rel=1e-12)
    # P_0 = k_t·I_0·|ω| = 0.0603·0.0686·733.04 = 3.03228 W, same in either turning direction
    p0 = motor.no_load_loss_w(re40.friction_torque_n_m, 733.04)
    assert p0 == pytest.approx(3.03228, rel=1e-5)
    assert motor.no_load_loss_w(re40.friction_torque_n_m, -733.04) == (
        motor.no_load_loss_w(re40.friction_torque_n_m, 733.04)
    )


def test_speed_constant_is_consistent_with_torque_constant(re40) -> None:
    # 158 rpm/V = 16.5457 rad/s/V → 1/k_n = 0.060438 V·s/rad vs k_t = 0.0603: 0.23 % rounding.
    assert 1.0 / re40.speed_constant_rad_per_s_per_v == pytest.approx(
        re40.torque_constant_n_m_per_a, rel=5e-3
    )


# --- derating (eq. 5-10) -------------------------------------------------------------------------


def no_load_loss_at_nominal(m) -> float:  # type: ignore[no-untyped-def]
    return m.friction_torque_n_m * m.nominal_speed_rad_per_s


def test_rated_current_with_no_load_loss_reproduces_datasheet(re40) -> None:
    # By hand: P_0 = 0.0603·0.0686·733.04 = 3.03228 W; R(155 °C) = 1.70291 Ω;
    # I_N = sqrt((130/6.58 − 3.03228)/1.70291) = sqrt((19.75684 − 3.03228)/1.70291)
    #     = sqrt(9.82117) = 3.13387 A. Datasheet 3.17 A: residual −1.14 % (within ~2 %).
    p0 = no_load_loss_at_nominal(re40)
    assert p0 == pytest.approx(3.03228, rel=1e-5)
    r = derating.datasheet_residual(
        re40.nominal_current_a,
        re40.max_winding_temperature_c,
        re40.terminal_resistance_ohm,
        re40.thermal_resistance_winding_housing_k_per_w,
        re40.thermal_resistance_housing_ambient_k_per_w,
        p0,
    )
    assert r.modelled_nominal_current_a == pytest.approx(3.13387, rel=1e-5)
    assert r.datasheet_nominal_current_a == 3.17
    assert r.relative_residual == pytest.approx((3.13387 - 3.17) / 3.17, abs=1e-5)  # −1.140 %
    assert abs(r.relative_residual) < 0.02


def test_eq5_as_printed_does_not_close(re40) -> None:
    # Eq. 5 (copper only): left T_max − 25 = 130 K; right ΣR·R(T_max)·I_N² =
    # 6.58·1.70291·3.17² = 6.58·1.70291·10.0489 = 112.599 K. The 17.4 K gap is ΣR times the
    # ≈ 2.64 W no-load loss the datasheet's nominal current includes.
    r = derating.datasheet_residual(3.17, 155.0, 1.13, 1.93, 4.65, no_load_loss_w=0.0)
    assert r.eq5_left_k == pytest.approx(130.0, rel=1e-12)
    assert r.eq5_right_k == pytest.approx(112.599, rel=1e-5)
    assert r.eq5_left_k - r.eq5_right_k == pytest.approx(17.40, abs=0.01)
    # without P_0 the modelled current is the copper-only sqrt(19.75684/1.70291) = 3.40614 A
    assert r.modelled_nominal_current_a == pytest.approx(3.40614, rel=1e-5)


def test_rated_current_decreases_with_ambient_and_is_zero_at_t_max(re40) -> None:
    args = (155.0, 1.13, 1.93, 4.65, no_load_loss_at_nominal(re40))
    values = [derating.rated_current_a(t, *args) for t in (-30.0, 0.0, 25.0, 40.0, 80.0, 150.0)]
    assert all(a > b for a, b in itertools.pairwise(values))
    # at 40 °C by hand: sqrt((115/6.58 − 3.03228)/1.70291) = sqrt(14.44492/1.70291) = 2.91247 A
    assert values[3] == pytest.approx(2.91247, rel=1e-4)
    assert derating.rated_current_a(155.0, *args) == 0.0
    assert derating.rated_current_a(170.0, *args) == 0.0
    # P_0 alone heats the winding to T_max at T_A = 155 − 6.58·3.03 = 135.05 °C
    assert derating.rated_current_a(136.0, *args) == 0.0
    assert derating.rated_current_a(134.0, *args) > 0.0


def test_rated_current_is_where_the_network_steady_state_reaches_t_max(re40) -> None:
    # Consistency with the thermal network (independent code path), 1e-9 relative.
    p0 = no_load_loss_at_nominal(re40)
    net = motor_unit(re40).thermal
    for ambient in (-10.0, 25.0, 40.0):
        i_n = derating.rated_current_a(ambient, 155.0, 1.13, 1.93, 4.65, p0)
        tw, _ = steady_state(net, i_n, ambient, p0)  # type: ignore[misc]
        assert tw == pytest.approx(155.0, rel=1e-9)


def test_better_mounting_raises_rated_current(re40) -> None:
    # Mounting factor 0.5: R_th2,mod = 2.325 K/W. At 25 °C, P_0 = 0:
    # sqrt(130/(1.93 + 2.325)/1.70291) = sqrt(30.55229/1.70291) = sqrt(17.94126) = 4.23571 A,
    # vs 3.40614 A unmounted.
    base = derating.rated_current_a(25.0, 155.0, 1.13, 1.93, 4.65)
    mounted = derating.rated_current_a(25.0, 155.0, 1.13, 1.93, 0.5 * 4.65)
    assert mounted == pytest.approx(4.23571, rel=1e-5)
    assert mounted > base
    worse = derating.rated_current_a(25.0, 155.0, 1.13, 1.93, 1.5 * 4.65)
    assert worse < base


def test_paper_rated_current_equals_eq9_by_hand() -> None:
    # Eq. 9 at T_A = 40 °C, I_N(25) = 3.17 A, R_th2,mod = 2.325 K/W:
    # 3.17·sqrt((115/130)·(6.58/4.255)) = 3.17·sqrt(0.884615·1.546416) = 3.17·1.169608 = 3.70766 A
    got = derating.paper_rated_current_a(40.0, 3.17, 155.0, 1.93, 4.65, 2.325)
    assert got == pytest.approx(3.70766, rel=1e-5)
    assert got == pytest.approx(
        3.17 * math.sqrt((155.0 - 40.0) / (155.0 - 25.0) * (1.93 + 4.65) / (1.93 + 2.325)),
        rel=1e-14,
    )
    # eq. 7 is eq. 9 with R_th2,mod = R_th2, and zero at/above T_max
    assert derating.paper_rated_current_a(40.0, 3.17, 155.0, 1.93, 4.65, 4.65) == pytest.approx(
        3.17 * math.sqrt(115.0 / 130.0), rel=1e-14
    )
    assert derating.paper_rated_current_a(155.0, 3.17, 155.0, 1.93, 4.65, 4.65) == 0.0


def test_rated_torque_reproduces_datasheet() -> None:
    # M_N = k_t·(I_N − I_0) = 0.0603·(3.17 − 0.0686) = 0.187014 N·m (sheet: 187 mNm)
    assert derating.rated_torque_n_m(3.17, 0.0603, 0.0686) == pytest.approx(0.187014, rel=1e-5)
    assert derating.rated_torque_n_m(0.0, 0.0603, 0.0686) == 0.0


@pytest.mark.parametrize(
    ("ambient_c", "current_a", "extra_w"),
    [(25.0, 3.0, 0.0), (40.0, 3.0, 0.0), (-20.0, 2.0, 0.0), (38.0, 2.5, 1.5)],
)
def test_eq8_round_trips_through_network_steady_state(
    re40, ambient_c: float, current_a: float, extra_w: float
) -> None:
    # Choose R_th2,mod = 3.1 K/W, compute the network's steady housing rise ΔT_s, identify
    # R_th2,mod back with eq. 8; exact algebra, tolerance 1e-9 relative.
    # Eq. 2 references α to T_A: R(T) = R_TA·(1 + α_A·(T − T_A)). The network uses
    # R(T) = R_ref·(1 + α·(T − 25 °C)); the same straight line has α_A = α/(1 + α·(T_A − 25)).
    # So eq. 8 is consistent with the network when it is given α_A (which is what the function
    # documents: "α is taken relative to T_A as in eq. 2").
    r2_mod = 3.1
    net = motor_unit(re40, housing_ambient_factor=r2_mod / 4.65).thermal
    _, ts = steady_state(net, current_a, ambient_c, extra_w)  # type: ignore[misc]
    alpha_a = 0.0039 / (1.0 + 0.0039 * (ambient_c - 25.0))
    r_ta = motor.winding_resistance_ohm(ambient_c, 1.13)
    identified = derating.housing_ambient_resistance_from_rise(
        ts - ambient_c, current_a, r_ta, 1.93, alpha_a, extra_w
    )
    assert identified == pytest.approx(r2_mod, rel=1e-9)
    # the wrapper that takes the package's 25 °C reference converts α itself
    wrapped = derating.housing_ambient_resistance_from_measurement(
        ts - ambient_c, current_a, ambient_c, 1.13, 1.93, no_load_loss_w=extra_w
    )
    assert wrapped == pytest.approx(r2_mod, rel=1e-9)


def test_eq8_with_25c_coefficient_is_biased_away_from_25c(re40) -> None:
    # Documents the trap behind the default α = 0.0039 (a 25 °C-referenced value): at
    # T_A = 40 °C it misidentifies R_th2,mod by −1.25 % (α_A = 0.0039/1.0585 = 0.003684).
    net = motor_unit(re40, housing_ambient_factor=3.1 / 4.65).thermal
    _, ts = steady_state(net, 3.0, 40.0)  # type: ignore[misc]
    r_ta = motor.winding_resistance_ohm(40.0, 1.13)
    biased = derating.housing_ambient_resistance_from_rise(ts - 40.0, 3.0, r_ta, 1.93)
    assert biased / 3.1 - 1.0 == pytest.approx(-0.01254, abs=1e-4)
    # at 25 °C the two references coincide and the default is exact
    _, ts25 = steady_state(net, 3.0, 25.0)  # type: ignore[misc]
    exact = derating.housing_ambient_resistance_from_rise(ts25 - 25.0, 3.0, 1.13, 1.93)
    assert exact == pytest.approx(3.1, rel=1e-12)


def test_eq8_rejects_non_physical_input() -> None:
    with pytest.raises(ValueError, match="housing_rise_k"):
        derating.housing_ambient_resistance_from_rise(0.0, 3.0, 1.13, 1.93)
    with pytest.raises(ValueError, match="runaway"):
        # α·R_th1·R·I² = 0.0039·1.93·1.13·100 = 0.85; at 12 A: 1.22 > 1
        derating.housing_ambient_resistance_from_rise(10.0, 12.0, 1.13, 1.93)


# --- gearhead ------------------------------------------------------------------------------------


def test_gear_efficiency_in_direction_of_power_flow() -> None:
    # Driving: T = i·η·τ = 12·0.81·0.2 = 1.944 N·m. Braking: T = i·τ/η = 12·(−0.2)/0.81 =
    # −2.962963 N·m, i.e. 1/0.81 = 1.2346× the lossless i·τ (23.5 % more).
    assert gearhead.wheel_torque_n_m(0.2, 12.0, 0.81, 0.81) == pytest.approx(1.944, rel=1e-12)
    braking = gearhead.wheel_torque_n_m(-0.2, 12.0, 0.81, 0.81)
    assert braking == pytest.approx(-2.962963, rel=1e-6)
    assert abs(braking) > 12.0 * 0.2
    assert abs(braking) / (12.0 * 0.2) == pytest.approx(1.0 / 0.81, rel=1e-12)
    # a different back-driving efficiency is the one used when braking
    assert gearhead.wheel_torque_n_m(-0.2, 12.0, 0.81, 0.7) == pytest.approx(-12 * 0.2 / 0.7)


def test_braking_current_dividing_vs_multiplying_efficiency() -> None:
    # For a wheel braking torque T the motor torque is T·η/i (losses brake too) but
    # T/(i·η) if η is multiplied as in the printed eq. 13/14. Ratio 1/η² = 1.5242 at η = 0.81
    # (52 %); each differs from the lossless T/i by a factor 1/η = 1.2346 (the "≈ 23 %").
    # parameters.md says "≈ 23 %" for dividing-vs-multiplying: that is the η-vs-lossless figure.
    wheel = -2.0
    correct = gearhead.motor_shaft_torque_n_m(wheel, 12.0, 0.81, 0.81)
    printed = wheel / (12.0 * 0.81)
    assert correct == pytest.approx(wheel * 0.81 / 12.0, rel=1e-12)
    assert printed / correct == pytest.approx(1.0 / 0.81**2, rel=1e-12)
    assert (wheel / 12.0) / correct == pytest.approx(1.0 / 0.81, rel=1e-12)


@pytest.mark.parametrize("torque", [-3.0, -0.01, 0.0, 0.05, 2.5])
def test_gear_inverse_round_trips(torque: float) -> None:
    shaft = gearhead.motor_shaft_torque_n_m(torque, 12.0, 0.81, 0.75)
    assert gearhead.wheel_torque_n_m(shaft, 12.0, 0.81, 0.75) == pytest.approx(torque, rel=1e-14)
    assert math.copysign(1.0, shaft) == math.copysign(1.0, torque) or torque == 0.0


# --- robot (eq. 11-12) ---------------------------------------------------------------------------


def test_effective_mass_hand_value() -> None:
    # 40 + 2·(4e-4 + 12²·137e-7)/0.05² = 40 + 2·(4e-4 + 1.9728e-3)/0.0025 = 41.89824 kg
    m = robot.effective_mass_kg(40.0, 0.05, 4.0e-4, (137e-7, 137e-7), 12.0)
    assert m == pytest.approx(41.89824, rel=1e-12)


def test_resistive_force_signs() -> None:
    up = robot.resistive_force_n(40.0, math.radians(10.0), 0.5, 0.02, 0.15, 1.2)
    down = robot.resistive_force_n(40.0, math.radians(-10.0), 0.5, 0.02, 0.15, 1.2)
    assert up > 0.0 > down
    # level and moving forward: rolling + drag oppose motion; moving backward: they flip
    fwd = robot.resistive_force_n(40.0, 0.0, 1.0, 0.02, 0.15, 1.2)
    back = robot.resistive_force_n(40.0, 0.0, -1.0, 0.02, 0.15, 1.2)
    # 0.02·392.266 + 0.5·1.2·0.15·1 = 7.84532 + 0.09 = 7.93532 N
    assert fwd == pytest.approx(7.93532, rel=1e-6)
    assert back == pytest.approx(-fwd, rel=1e-12)


def test_eq12_constant_speed_braking_torque_15deg_descent() -> None:
    # G = 40·9.80665 = 392.266 N; G·sin15° = 101.5259 N; f·G·cos15° = 0.02·392.266·0.965926 =
    # 7.5780 N; drag at 1 m/s = ½·1.2·0.15·1² = 0.09 N. T_1 + T_2 = r·(101.5259 − 7.5780 − 0.09)
    # = 0.05·93.8579 = 4.69290 N·m (eq. 12 with G·tanθ/√(1+tan²θ) = G·sinθ).
    force = robot.required_wheel_force_n(40.0, math.radians(-15.0), 1.0, 0.02, 0.15, 1.2)
    assert force < 0.0  # must be braked
    assert -0.05 * force == pytest.approx(4.69290, rel=1e-5)
    # eq. 12 printed form, with tanθ
    tan = math.tan(math.radians(15.0))
    g = 40.0 * GRAVITY_M_PER_S2
    eq12 = 0.05 * (g * tan / math.sqrt(1 + tan**2) - 0.02 * g / math.sqrt(1 + tan**2) - 0.09)
    assert -0.05 * force == pytest.approx(eq12, rel=1e-12)


def test_braking_current_per_motor_at_15deg_matches_parameters_md(re40) -> None:
    # parameters.md: "At 15°, 1 m/s, 40 kg, split equally: ≈ 2.56 A per motor".
    # Per wheel 4.69290/2 = 2.34645 N·m → shaft 2.34645·0.81/12 = 0.158385 N·m, of which the
    # no-load friction k_t·I_0 = 0.0041366 N·m brakes for free → I = 0.154248/0.0603 = 2.5580 A.
    force = robot.required_wheel_force_n(40.0, math.radians(-15.0), 1.0, 0.02, 0.15, 1.2)
    shaft = -gearhead.motor_shaft_torque_n_m(0.5 * 0.05 * force, 12.0, 0.81, 0.81)
    current = (shaft - re40.friction_torque_n_m) / re40.torque_constant_n_m_per_a
    assert current == pytest.approx(2.5580, abs=1e-4)


def test_normal_loads_sum_and_braking_loads_rear() -> None:
    theta = math.radians(-15.0)
    g_cos = 40.0 * GRAVITY_M_PER_S2 * math.cos(theta)  # 378.899 N
    front, rear = robot.normal_loads_n(40.0, theta, -93.8579, 0.6, 0.015)
    assert front + rear == pytest.approx(g_cos, rel=1e-12)
    # shift = 0.015·93.8579/0.6 = 2.34645 N off the front onto the rear
    assert rear - front == pytest.approx(2 * 2.34645, rel=1e-5)
    assert rear > front
    f_drive, r_drive = robot.normal_loads_n(40.0, theta, +50.0, 0.6, 0.015)
    assert f_drive > r_drive
    assert f_drive + r_drive == pytest.approx(g_cos, rel=1e-12)


# --- battery -------------------------------------------------------------------------------------


def test_open_circuit_voltage_linear_in_soc() -> None:
    # 13·(3.3 + 0.8·(4.15 − 3.3)) = 13·3.98 = 51.74 V; ends 42.9 V and 53.95 V
    assert battery.open_circuit_voltage_v(0.8, 13, 3.3, 4.15) == pytest.approx(51.74, rel=1e-12)
    assert battery.open_circuit_voltage_v(0.0, 13, 3.3, 4.15) == pytest.approx(42.9, rel=1e-12)
    assert battery.open_circuit_voltage_v(1.0, 13, 3.3, 4.15) == pytest.approx(53.95, rel=1e-12)
    # linear: midpoint of the ends
    mid = battery.open_circuit_voltage_v(0.5, 13, 3.3, 4.15)
    assert mid == pytest.approx(0.5 * (42.9 + 53.95), rel=1e-12)
    # clamped outside [0, 1]
    assert battery.open_circuit_voltage_v(1.2, 13, 3.3, 4.15) == pytest.approx(53.95, rel=1e-12)
    assert battery.open_circuit_voltage_v(-0.1, 13, 3.3, 4.15) == pytest.approx(42.9, rel=1e-12)


def test_soc_coulomb_counting() -> None:
    # 5 A into 10 Ah for 720 s = 1 Ah = +10 %; discharge symmetrical
    assert battery.state_of_charge_after(0.5, 5.0, 720.0, 10.0) == pytest.approx(0.6, rel=1e-12)
    assert battery.state_of_charge_after(0.5, -5.0, 720.0, 10.0) == pytest.approx(0.4, rel=1e-12)
    soc = 0.5
    for _ in range(720):
        soc = battery.state_of_charge_after(soc, 5.0, 1.0, 10.0)
    assert soc == pytest.approx(0.6, rel=1e-12)


# --- sensors -------------------------------------------------------------------------------------


def test_lag_is_exact_first_order_response() -> None:
    # closed form: 80 + (20 − 80)·e^{−10/10} = 80 − 60/e = 57.92723 °C
    assert sensors.lag_update(20.0, 80.0, 10.0, 10.0) == pytest.approx(57.92723, rel=1e-6)
    # exact discretisation: 1000 steps of 0.01 s equal one of 10 s (1e-10 K)
    y = 20.0
    for _ in range(1000):
        y = sensors.lag_update(y, 80.0, 0.01, 10.0)
    assert y == pytest.approx(80.0 - 60.0 / math.e, abs=1e-10)
    # no lag when the time constant is zero
    assert sensors.lag_update(20.0, 80.0, 0.1, 0.0) == 80.0


def test_quantise_to_ds18b20_resolution() -> None:
    # 25.03/0.0625 = 400.48 → 400 → 25.0; 25.04/0.0625 = 400.64 → 401 → 25.0625
    assert sensors.quantise(25.03, 0.0625) == 25.0
    assert sensors.quantise(25.04, 0.0625) == 25.0625
    assert sensors.quantise(-3.2, 0.0625) == -3.1875  # −51.2 → −51
    assert sensors.quantise(25.03, 0.0) == 25.03
