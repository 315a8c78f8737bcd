"""Tests for linewalk.core.models.housing, in layers: hand-computed CIGRE TB 601 values for the
housing (air properties, natural and forced convection, radiation, sun), linerate's own TB 601
model class as an independent composition, limits, monotonicity, the still-air calibration to
the datasheet's R_th2 (target: within 2 %), and the recipe for the two-node network (sol-air
temperature) against an independent ODE solver.

Hand values: D = 0.040 m, T_s = 75 °C, T_a = 25 °C, sea level, so T_f = 50 °C and
    λ_f = 2.368e-2 + 7.23e-5·50 − 2.763e-8·50²          = 0.027226 W/(m·K)       (eq. 18)
    μ_f = 17.239e-6 + 4.635e-8·50 − 2.03e-11·50²        = 19.5058e-6 kg/(m·s)    (eq. 19)
    γ   = 1.293 / (1 + 0.00367·50)                       = 1.09252 kg/m³          (eq. 20)
    ν_f = μ_f/γ                                          = 17.8539e-6 m²/s
    Pr  = 1005·μ_f/λ_f                                   = 0.72002
    Gr  = D³·ΔT·g/((T_f + 273.15)·ν_f²)
        = 6.4e-5·50·9.807/(323.15·3.18760e-10)           = 3.0466e5
Tolerances: 0.05 % against the hand values (they are carried to 5-6 digits).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from linewalk.core.drivetrain import motor_unit
from linewalk.core.models import housing as h
from linewalk.core.models.thermal import ThermalNetwork, step
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError
from linewalk.core.params.records import HousingParams

D = 0.040
L = 0.071
HAND = 5e-4  # relative tolerance against hand arithmetic


@pytest.fixture(scope="module")
def housing() -> HousingParams:
    return presets.load("housing", "re40")


@pytest.fixture(scope="module")
def surface(housing: HousingParams) -> h.HousingSurface:
    return h.HousingSurface.calibrated(housing, presets.load("motor", "re40-148877"))


def still(
    surface: h.HousingSurface, housing_c: float, ambient_c: float = 25.0, irradiance: float = 0.0
) -> h.HousingExchange:
    return h.housing_exchange(surface, housing_c, ambient_c, 0.0, 0.0, irradiance, 0.0, 0.0)


def cross_wind(
    surface: h.HousingSurface, speed: float, housing_c: float, ambient_c: float = 25.0
) -> h.HousingExchange:
    """Wind along the line (a head wind), i.e. across the motor axis: δ = 90°."""
    return h.housing_exchange(surface, housing_c, ambient_c, speed, 0.0, 0.0, 0.0, 0.0)


# --- hand-computed TB 601 values ----------------------------------------------------------------


def test_air_properties_at_a_50_c_film() -> None:
    air = h.air_properties(75.0, 25.0)
    assert air.film_temperature_c == 50.0
    assert air.thermal_conductivity_w_per_m_k == pytest.approx(0.027226, rel=HAND)
    assert air.dynamic_viscosity_kg_per_m_s == pytest.approx(19.5058e-6, rel=HAND)
    assert air.density_kg_per_m3 == pytest.approx(1.09252, rel=HAND)
    assert air.kinematic_viscosity_m2_per_s == pytest.approx(17.8539e-6, rel=HAND)
    assert air.prandtl_number == pytest.approx(0.72002, rel=HAND)


def test_natural_convection_hand_value() -> None:
    # Gr·Pr = 3.0466e5·0.72002 = 2.1936e5, in Table 5's row 1e4…1e7: A = 0.480, m = 0.250
    # Nu_nat = 0.480·(2.1936e5)^0.25 = 0.480·21.642 = 10.388
    # P_c = π·λ_f·ΔT·Nu = π·0.027226·50·10.388 = 44.43 W/m
    c = h.convection_w_per_m(D, 75.0, 25.0, 0.0, math.pi / 2)
    assert c.grashof_prandtl == pytest.approx(2.1936e5, rel=HAND)
    assert c.natural_w_per_m == pytest.approx(44.43, rel=HAND)
    assert c.forced_w_per_m == 0.0  # Re = 0: no row of Table 4
    assert c.loss_w_per_m == c.natural_w_per_m and not c.forced


@pytest.mark.parametrize(
    ("speed", "reynolds", "expected_w_per_m"),
    [
        # Re = 2·0.04/17.8539e-6 = 4480.8 (row 35…5000: B = 0.583, n = 0.471)
        # Nu_90 = 0.583·4480.8^0.471 = 0.583·52.455 = 30.581; P_c = π·0.027226·50·30.581
        (2.0, 4480.8, 130.79),
        # Re = 5·0.04/17.8539e-6 = 11202 (row 5000…50 000: B = 0.148, n = 0.633)
        # Nu_90 = 0.148·11202^0.633 = 0.148·365.77 = 54.134; P_c = π·0.027226·50·54.134
        (5.0, 11202.0, 231.51),
    ],
)
def test_forced_convection_in_cross_flow_hand_values(
    speed: float, reynolds: float, expected_w_per_m: float
) -> None:
    c = h.convection_w_per_m(D, 75.0, 25.0, speed, math.pi / 2)
    assert c.reynolds_number == pytest.approx(reynolds, rel=HAND)
    assert c.forced_w_per_m == pytest.approx(expected_w_per_m, rel=HAND)
    assert c.forced and c.loss_w_per_m == c.forced_w_per_m


def test_forced_convection_at_30_degrees_to_the_axis_hand_value() -> None:
    # smooth direction correction (sin²δ + 0.0169·cos²δ)^0.225 at δ = 30°:
    # (0.25 + 0.0169·0.75)^0.225 = 0.262675^0.225 = 0.74023; 130.79·0.74023 = 96.81 W/m
    c = h.convection_w_per_m(D, 75.0, 25.0, 2.0, math.radians(30.0))
    assert c.forced_w_per_m == pytest.approx(96.81, rel=HAND)


def test_radiation_hand_value() -> None:
    # π·D·σ_B·ε·(T_s⁴ − T_a⁴) = π·0.04·5.67037e-8·0.9·(348.15⁴ − 298.15⁴)
    # = 6.41304e-9·(1.469148e10 − 7.902041e9) = 6.41304e-9·6.789441e9 = 43.54 W/m
    assert h.radiation_w_per_m(D, 0.9, 75.0, 25.0) == pytest.approx(43.54, rel=HAND)


def test_solar_gain_hand_value(surface: h.HousingSurface) -> None:
    # α_s·I_T·D = 0.9·1000·0.04 = 36 W/m; on L = 0.071 m: 2.556 W (no area factor for the sun)
    assert h.solar_gain_w_per_m(D, 0.9, 1000.0) == pytest.approx(36.0, rel=1e-12)
    assert still(surface, 60.0, irradiance=1000.0).solar_gain_w == pytest.approx(2.556, rel=1e-12)


def test_bare_cylinder_in_still_air_at_the_datasheet_point() -> None:
    # nominal point: ΔT_s = 4.65/(1.93 + 4.65)·(155 − 25) = 91.869 K, T_s = 116.87 °C, T_f = 70.93
    # λ_f = 0.028670, ν_f = 19.9086e-6, Gr·Pr = 4.2280e5·0.71598 = 3.0272e5
    # Nu_nat = 0.48·(3.0272e5)^0.25 = 11.259; P_c = π·0.028670·91.869·11.259 = 93.16 W/m
    # P_r = π·0.04·5.67037e-8·0.9·(390.02⁴ − 298.15⁴) = 97.72 W/m
    # bare loss (93.16 + 97.72)·0.071 = 13.552 W: R = 91.869/13.552 = 6.779 K/W
    # area factor k = 6.779/4.65 = 1.4578
    rise = h.datasheet_housing_rise_k(1.93, 4.65, 155.0)
    assert rise == pytest.approx(91.869, rel=HAND)
    bare = h.bare_still_air_loss_w(D, L, 0.9, rise)
    assert bare == pytest.approx(13.552, rel=HAND)
    assert rise / bare == pytest.approx(6.779, rel=HAND)
    assert h.still_air_area_factor(D, L, 0.9, 4.65, rise) == pytest.approx(1.4578, rel=HAND)


# --- linerate's own TB 601 model as an independent composition ----------------------------------


@pytest.mark.parametrize(
    ("wind_speed", "wind_from_deg"),
    [(0.0, 0.0), (0.3, 0.0), (2.0, 0.0), (5.0, 0.0), (3.0, 60.0), (3.0, 90.0)],
)
def test_convection_and_radiation_match_lineraters_cigre601_model(
    wind_speed: float, wind_from_deg: float
) -> None:
    """linerate's Cigre601 on a smooth 'conductor' lying along the housing's axis (east-west
    when the line runs north; a span on the equator, so its bearing is exactly 90°) at the same
    air; Re uncapped to match (see the module doc)."""
    import linerate

    conductor = linerate.Conductor(
        core_diameter=0.0,
        conductor_diameter=D,
        outer_layer_strand_diameter=0.0,
        emissivity=0.9,
        solar_absorptivity=0.9,
        temperature1=20.0,
        temperature2=80.0,
        resistance_at_temperature1=1e-4,
        resistance_at_temperature2=1.2e-4,
        aluminium_cross_section_area=float("nan"),
        constant_magnetic_effect=1.0,
        current_density_proportional_magnetic_effect=0.0,
        max_magnetic_core_relative_resistance_increase=1.0,
    )
    span = linerate.Span(
        conductor=conductor,
        start_tower=linerate.Tower(latitude=0.0, longitude=10.0, altitude=0.0),
        end_tower=linerate.Tower(latitude=0.0, longitude=10.01, altitude=0.0),
        num_conductors=1,
    )
    weather = linerate.Weather(
        air_temperature=25.0,
        wind_direction=math.radians(wind_from_deg),
        wind_speed=wind_speed,
        ground_albedo=0.2,
    )
    model = linerate.Cigre601(
        span, weather, np.datetime64("2024-06-21T12:00"), max_reynolds_number=1e9
    )
    # our housing: the line runs north (azimuth 0), its axis east-west like the span above
    flow = h.air_flow(wind_speed, wind_from_deg, 0.0, 0.0)
    ours = h.convection_w_per_m(D, 75.0, 25.0, flow.speed_m_per_s, flow.angle_of_attack_rad)
    assert ours.loss_w_per_m == pytest.approx(
        float(model.compute_convective_cooling(75.0)), rel=1e-9
    )
    assert h.radiation_w_per_m(D, 0.9, 75.0, 25.0) == pytest.approx(
        float(model.compute_radiative_cooling(75.0)), rel=1e-12
    )


# --- limits -------------------------------------------------------------------------------------


def test_wind_going_to_zero_gives_natural_convection(surface: h.HousingSurface) -> None:
    reference = still(surface, 90.0)
    for speed in (1e-6, 1e-3, 0.01):  # Re < 35 up to ≈ 0.015 m/s: Table 4 has no forced row
        weak = cross_wind(surface, speed, 90.0)
        assert not weak.forced
        assert weak.convection_w == reference.natural_convection_w
        assert weak.resistance_k_per_w == reference.resistance_k_per_w


def test_weak_wind_blends_into_natural_convection_without_a_jump(
    surface: h.HousingSurface,
) -> None:
    """Nu = max(Nu_δ, Nu_nat): the loss is continuous where the wind takes over."""
    speeds = np.linspace(0.0, 1.0, 2001)
    losses = np.array([cross_wind(surface, v, 90.0).loss_w for v in speeds])
    assert np.all(np.diff(losses) >= -1e-12)
    assert np.max(np.diff(losses)) < 0.01  # W per 0.5 mm/s: no step


def test_no_sun_gives_zero_gain(surface: h.HousingSurface) -> None:
    assert still(surface, 60.0).solar_gain_w == 0.0
    assert h.solar_gain_w_per_m(D, 0.9, 0.0) == 0.0


def test_robot_speed_in_still_air_equals_the_same_head_wind(surface: h.HousingSurface) -> None:
    moving = h.housing_exchange(surface, 80.0, 25.0, 0.0, 0.0, 0.0, 30.0, 1.2)
    head_wind = h.housing_exchange(surface, 80.0, 25.0, 1.2, 30.0, 0.0, 30.0, 0.0)
    assert moving.flow.speed_m_per_s == pytest.approx(1.2, rel=1e-12)
    assert moving.resistance_k_per_w == pytest.approx(head_wind.resistance_k_per_w, rel=1e-12)


def test_a_tail_wind_at_the_robots_speed_is_still_air(surface: h.HousingSurface) -> None:
    # line toward 30°, wind from 210° blows toward 30°, at the robot's 0.8 m/s
    riding = h.housing_exchange(surface, 80.0, 25.0, 0.8, 210.0, 0.0, 30.0, 0.8)
    assert riding.flow.speed_m_per_s == pytest.approx(0.0, abs=1e-12)
    assert riding.resistance_k_per_w == pytest.approx(
        still(surface, 80.0).resistance_k_per_w, rel=1e-12
    )


def test_wind_across_the_line_flows_along_the_motor_axis() -> None:
    flow = h.air_flow(3.0, 120.0, 30.0, 0.0)  # wind from 120° on a line toward 30°
    assert flow.angle_of_attack_rad == pytest.approx(0.0, abs=1e-12)
    assert flow.cross_speed_m_per_s == pytest.approx(0.0, abs=1e-12)
    head = h.air_flow(3.0, 30.0, 30.0, 0.0)
    assert head.angle_of_attack_rad == pytest.approx(math.pi / 2, rel=1e-12)


def test_on_a_slope_the_robots_speed_stays_across_the_axis() -> None:
    flow = h.air_flow(0.0, 0.0, 0.0, 1.0, math.radians(20.0))
    assert flow.speed_m_per_s == pytest.approx(1.0, rel=1e-12)
    assert flow.angle_of_attack_rad == pytest.approx(math.pi / 2, rel=1e-12)


def test_a_housing_colder_than_the_air_gains_heat_through_a_positive_resistance(
    surface: h.HousingSurface,
) -> None:
    cold = still(surface, 15.0, ambient_c=30.0)
    assert cold.loss_w < 0.0
    assert 0.0 < cold.resistance_k_per_w < 20.0
    assert cold.resistance_k_per_w == pytest.approx(-15.0 / cold.loss_w, rel=1e-12)


def test_at_zero_rise_the_resistance_is_the_one_at_min_rise(surface: h.HousingSurface) -> None:
    at_zero = still(surface, 25.0)
    assert at_zero.loss_w == 0.0
    assert at_zero.resistance_k_per_w == pytest.approx(
        still(surface, 25.0 + h.MIN_RISE_K).resistance_k_per_w, rel=1e-12
    )
    assert math.isfinite(at_zero.resistance_k_per_w)


# --- monotonicity -------------------------------------------------------------------------------


def test_resistance_falls_with_cross_wind(surface: h.HousingSurface) -> None:
    values = [cross_wind(surface, v, 80.0).resistance_k_per_w for v in np.linspace(0, 20, 81)]
    assert all(b <= a for a, b in itertools.pairwise(values))
    assert values[-1] < 0.25 * values[0]


def test_resistance_falls_as_the_flow_turns_across_the_axis(surface: h.HousingSurface) -> None:
    # wind from 90° (along the axis of a north-running line) turning to 0° (across the axis)
    values = [
        h.housing_exchange(surface, 80.0, 25.0, 3.0, a, 0.0, 0.0, 0.0).resistance_k_per_w
        for a in np.linspace(90.0, 0.0, 46)
    ]
    assert all(b < a for a, b in itertools.pairwise(values))


def test_still_air_resistance_falls_as_the_housing_heats(surface: h.HousingSurface) -> None:
    values = [still(surface, 25.0 + rise).resistance_k_per_w for rise in np.linspace(1, 150, 150)]
    assert all(b < a for a, b in itertools.pairwise(values))


def test_solar_gain_grows_with_irradiance_and_absorptivity() -> None:
    irradiances = np.linspace(0.0, 1200.0, 25)
    gains = [h.solar_gain_w_per_m(D, 0.9, i) for i in irradiances]
    assert all(b > a for a, b in itertools.pairwise(gains))
    assert h.solar_gain_w_per_m(D, 0.9, 800.0) == pytest.approx(
        2.0 * h.solar_gain_w_per_m(D, 0.9, 400.0), rel=1e-12
    )
    assert h.solar_gain_w_per_m(D, 0.6, 800.0) < h.solar_gain_w_per_m(D, 0.9, 800.0)


# --- the still-air calibration ------------------------------------------------------------------


@pytest.mark.parametrize("motor_name", ["re40-148877", "re40-148867"])
def test_still_air_reproduces_the_datasheet_r_th2_within_2_percent(
    housing: HousingParams, motor_name: str
) -> None:
    motor = presets.load("motor", motor_name)
    surface = h.HousingSurface.calibrated(housing, motor)
    rise = h.datasheet_housing_rise_k(
        motor.thermal_resistance_winding_housing_k_per_w,
        motor.thermal_resistance_housing_ambient_k_per_w,
        motor.max_winding_temperature_c,
    )
    r_th2 = motor.thermal_resistance_housing_ambient_k_per_w
    exchange = still(surface, 25.0 + rise)
    assert abs(exchange.resistance_k_per_w / r_th2 - 1.0) < 0.02
    # the bare cylinder alone (k = 1) is far from it: the calibration is what closes the gap
    bare = h.HousingSurface(
        surface.diameter_m, surface.length_m, surface.emissivity, surface.solar_absorptivity, 1.0
    )
    assert still(bare, 25.0 + rise).resistance_k_per_w / r_th2 > 1.4


def test_no_emissivity_can_close_the_gap_alone(housing: HousingParams) -> None:
    """Why the calibration is an area and not an emissivity: even ε = 1 leaves R_th2 ≈ 6.4 K/W."""
    rise = h.datasheet_housing_rise_k(1.93, 4.65, 155.0)
    assert rise / h.bare_still_air_loss_w(D, L, 1.0, rise) > 1.3 * 4.65


def test_still_air_resistance_against_the_housing_rise(surface: h.HousingSurface) -> None:
    """The nonlinearity the two-node network sees through a constant R_th2: R(ΔT) / R(91.9 K).
    Hand check at ΔT = 20 K (T_f = 35 °C): λ_f = 0.026177, ν_f = 16.439e-6, Gr·Pr = 1.0901e5,
    Nu = 0.48·(1.0901e5)^0.25 = 8.7219, P_c = π·0.026177·20·8.7219 = 14.345 W/m,
    P_r = 6.41304e-9·(318.15⁴ − 298.15⁴) = 6.41304e-9·2.34333e9 = 15.028 W/m,
    R = 20/((14.345 + 15.028)·0.071·1.45782) = 6.578 K/W, 41 % above the 4.65 K/W at 91.9 K."""
    assert still(surface, 45.0).resistance_k_per_w == pytest.approx(6.578, rel=HAND)


@pytest.mark.parametrize(
    ("speed", "expected_k_per_w"),
    [
        # at the nominal point (T_s = 116.87 °C, ν_f = 19.9086e-6, λ_f = 0.028670, P_r = 97.715):
        # 2 m/s: Re = 0.08/19.9086e-6 = 4018.4, Nu = 0.583·4018.4^0.471 = 0.583·49.832 = 29.052,
        #        P_c = π·0.028670·91.869·29.052 = 240.39 W/m,
        #        R = 91.869/((240.39 + 97.715)·0.071·1.45782) = 2.625 K/W
        (2.0, 2.625),
        # 5 m/s: Re = 0.2/19.9086e-6 = 10046, Nu = 0.148·10046^0.633 = 0.148·341.40 = 50.527,
        #        P_c = π·0.028670·91.869·50.527 = 418.08 W/m,
        #        R = 91.869/((418.08 + 97.715)·0.071·1.45782) = 1.7208 K/W
        (5.0, 1.7208),
    ],
)
def test_resistance_in_cross_wind_at_the_nominal_point_hand_values(
    surface: h.HousingSurface, speed: float, expected_k_per_w: float
) -> None:
    rise = h.datasheet_housing_rise_k(1.93, 4.65, 155.0)
    exchange = cross_wind(surface, speed, 25.0 + rise)
    assert exchange.forced
    assert exchange.resistance_k_per_w == pytest.approx(expected_k_per_w, rel=HAND)


# --- steady rise and the recipe for the network -------------------------------------------------


def test_steady_rise_for_3_w_of_sunshine_balances_the_loss(surface: h.HousingSurface) -> None:
    flow = h.air_flow(0.0, 0.0, 0.0, 0.0)
    rise = h.steady_housing_rise_k(surface, 3.0, 25.0, flow)
    assert h.heat_loss_w(surface, 25.0 + rise, 25.0, flow) == pytest.approx(3.0, rel=1e-9)
    # a small rise sees a larger R than the 91.9 K of the datasheet point: more than 3·4.65
    assert rise > 3.0 * 4.65
    windy = h.steady_housing_rise_k(surface, 3.0, 25.0, h.air_flow(2.0, 0.0, 0.0, 0.0))
    assert windy < 0.5 * rise


def test_the_sol_air_fixed_point_reaches_the_nonlinear_steady_rise(
    surface: h.HousingSurface,
) -> None:
    """Recipe for the lead: each step, R_th2 from housing_exchange at the present T_s and the
    ambient replaced by the sol-air temperature; with the sun alone the network's steady state
    T_s = T_sa(T_s) is the root of loss(ΔT) = P_sun."""
    ambient, irradiance = 25.0, 1000.0 * 3.0 / 2.556  # 3 W absorbed
    housing_c = ambient
    for _ in range(60):
        ex = still(surface, housing_c, ambient, irradiance)
        housing_c = h.sol_air_temperature_c(ambient, ex.resistance_k_per_w, ex.solar_gain_w)
    expected = h.steady_housing_rise_k(surface, 3.0, ambient, h.air_flow(0.0, 0.0, 0.0, 0.0))
    assert housing_c - ambient == pytest.approx(expected, abs=1e-6)


def test_a_network_step_at_the_sol_air_temperature_heats_the_housing_node() -> None:
    """Stepping thermal.step with T_sa = T_a + R·P equals adding P to the housing node
    (independent solve_ivp); the step's heat to ambient then lacks P·dt."""
    base = motor_unit(presets.load("motor", "re40-148877")).thermal
    r2, sun, ambient, dt = 3.2, 2.5, 20.0, 600.0
    net = ThermalNetwork(
        base.resistance_ref_ohm,
        base.reference_temperature_c,
        base.temperature_coefficient_per_k,
        base.winding_housing_resistance_k_per_w,
        r2,
        base.winding_capacity_j_per_k,
        base.housing_capacity_j_per_k,
    )
    stepped = step(net, 40.0, 35.0, 1.5, h.sol_air_temperature_c(ambient, r2, sun), dt)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        tw, ts = y[0], y[1]
        p_cu = (
            net.resistance_ref_ohm
            * (1 + net.temperature_coefficient_per_k * (tw - net.reference_temperature_c))
            * 1.5**2
        )
        q_ws = (tw - ts) / net.winding_housing_resistance_k_per_w
        q_sa = (ts - ambient) / r2
        return [
            (p_cu - q_ws) / net.winding_capacity_j_per_k,
            (q_ws - q_sa + sun) / net.housing_capacity_j_per_k,
            q_sa,
        ]

    ref = solve_ivp(rhs, (0.0, dt), [40.0, 35.0, 0.0], rtol=1e-11, atol=1e-11).y[:, -1]
    assert stepped.winding_temperature_c == pytest.approx(ref[0], abs=1e-6)
    assert stepped.housing_temperature_c == pytest.approx(ref[1], abs=1e-6)
    assert stepped.heat_to_ambient_j == pytest.approx(ref[2] - sun * dt, rel=1e-6)


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"wind_speed_m_per_s": -1.0},
            "wind_speed_m_per_s = -1.0 m/s: expected a finite number ≥ 0",
        ),
        ({"irradiance_w_per_m2": -5.0}, "irradiance_w_per_m2 = -5.0 W/m²: expected"),
        ({"irradiance_w_per_m2": math.nan}, "irradiance_w_per_m2 = nan W/m²"),
        ({"robot_speed_m_per_s": math.inf}, "robot_speed_m_per_s = inf m/s"),
        ({"housing_temperature_c": math.nan}, "housing_temperature_c = nan °C"),
    ],
)
def test_bad_operating_point_names_the_argument(
    surface: h.HousingSurface, kwargs: dict[str, float], message: str
) -> None:
    args = {
        "housing_temperature_c": 60.0,
        "ambient_c": 25.0,
        "wind_speed_m_per_s": 1.0,
        "wind_direction_deg": 0.0,
        "irradiance_w_per_m2": 0.0,
        "line_azimuth_deg": 0.0,
        "robot_speed_m_per_s": 0.3,
    } | kwargs
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        h.housing_exchange(surface, **args)


def test_housing_preset_rejects_an_emissivity_above_one(housing: HousingParams) -> None:
    data = housing.model_dump() | {"emissivity": 1.2}
    from linewalk.core.params.base import build

    with pytest.raises(ParameterError, match=r"emissivity = 1.2: Input should be less than"):
        build(HousingParams, data, "housing.toml")
