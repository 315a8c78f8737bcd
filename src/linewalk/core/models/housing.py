"""Heat exchange of a motor housing with the air and the sun: CIGRE TB 601 on a short cylinder.

The housing is the lateral surface of a horizontal cylinder (diameter D, length L) whose axis is
perpendicular to the line: the wheel motors' axes are the wheel axles. Per metre of cylinder,
CIGRE TB 601 gives (each through linerate's function for that equation):

    convection  P_c = π·λ_f·(T_s − T_a)·Nu,   Nu = max(Nu_δ, Nu_nat)              eq. 17, p. 28
    forced      Nu_δ = B·Re^n·(sin²δ + 0.0169·cos²δ)^0.225, smooth (Rs = 0)       eq. 21, Table 4
    natural     Nu_nat = A·(Gr·Pr)^m, horizontal cylinder                          eq. 23, Table 5
    radiation   P_r = π·D·σ_B·ε_s·((T_s + 273.15)⁴ − (T_a + 273.15)⁴)              eq. 27
    solar       P_s = α_s·I_T·D                                                    eq. 8

with the air's conductivity, viscosity and density at the film temperature (T_s + T_a)/2 and
the site's altitude (eq. 18-20) and Pr = c_f·μ_f/λ_f with c_f = 1005 J/(kg·K), as linerate's own
TB 601 model uses. Re is formed with the air's speed relative to the housing (wind minus the
robot's own velocity, :func:`air_flow`) and δ is that flow's angle to the axis. Unlike
linerate's model class, Re is not capped at 4000: Table 4's smooth-cylinder rows reach 200 000
and the robot's cross flow is well inside them (δ's correction is then extrapolated).

The housing loses k·L·(P_c + P_r), where k (:func:`still_air_area_factor`) is the one
calibration: the effective lateral area, in multiples of π·D·L, that makes still air reproduce
the datasheet's R_th2 at the datasheet's nominal point. The bare cylinder cannot (its R_th2 is
≈ 6.8 K/W for the RE 40, and ε ≤ 1 cannot close the gap): the flange, the end cap and the
mounting plate of maxon's test carry the rest, and they see the wind and radiate like the tube,
so k multiplies convection and radiation alike. The sun is absorbed on the projected area D·L
only (no k).

For the two-node network (:mod:`linewalk.core.models.thermal`), :func:`housing_exchange` returns
the secant resistance R_th2 = (T_s − T_a)/(loss) at the present housing temperature, to use as
``housing_ambient_resistance_k_per_w`` over a step, and the absorbed solar power, a heat source
*in the housing node*: C_s·dT_s/dt = (T_w − T_s)/R_th1 − (T_s − T_a)/R_th2 + P_sun. The same
step follows with the ambient replaced by :func:`sol_air_temperature_c`, T_a + R_th2·P_sun.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from linewalk.core.models.air_flow import (  # re-exported: they lived here
    AirFlow,
    air_flow,
    non_negative,
    positive,
)
from linewalk.core.models.housing_cigre import (
    AIR_SPECIFIC_HEAT_J_PER_KG_K,
    SMOOTH_ROUGHNESS,
    AirProperties,
    Convection,
    air_properties,
    convection_w_per_m,
    radiation_w_per_m,
    solar_gain_w_per_m,
)
from linewalk.core.params.records import HousingParams, MotorParams

#: AirFlow and air_flow live in air_flow.py, TB 601's terms (air properties, convection,
#: radiation, sun) in housing_cigre.py
__all__ = [
    "AIR_SPECIFIC_HEAT_J_PER_KG_K",
    "DATASHEET_AMBIENT_C",
    "MIN_RISE_K",
    "SMOOTH_ROUGHNESS",
    "AirFlow",
    "AirProperties",
    "Convection",
    "HousingExchange",
    "HousingSurface",
    "air_flow",
    "air_properties",
    "bare_still_air_loss_w",
    "convection_w_per_m",
    "datasheet_housing_rise_k",
    "heat_loss_w",
    "housing_exchange",
    "radiation_w_per_m",
    "resistance_factor_to_still_air",
    "sol_air_temperature_c",
    "solar_gain_w_per_m",
    "steady_housing_rise_k",
    "still_air_area_factor",
]

MIN_RISE_K = 0.1
"""Smallest |T_s − T_a| [K] at which the secant resistance is evaluated: at smaller rises it is
taken there (the heat flow through it is then below ≈ 0.02 W either way)."""

DATASHEET_AMBIENT_C = 25.0
"""Ambient of the datasheet's thermal data (maxon: 25 °C, still air, motor on a plastic plate)."""


# ------------------------------------------------------------------- the calibration


def datasheet_housing_rise_k(
    winding_housing_resistance_k_per_w: float,
    housing_ambient_resistance_k_per_w: float,
    max_winding_temperature_c: float,
    ambient_c: float = DATASHEET_AMBIENT_C,
) -> float:
    """Housing rise at the datasheet's nominal point [K]: the winding at T_max, the two
    resistances in series, R_th2/(R_th1 + R_th2)·(T_max − T_a) (≈ 91.9 K for the RE 40)."""
    total = winding_housing_resistance_k_per_w + housing_ambient_resistance_k_per_w
    return housing_ambient_resistance_k_per_w / total * (max_winding_temperature_c - ambient_c)


def bare_still_air_loss_w(
    diameter_m: float,
    length_m: float,
    emissivity: float,
    housing_rise_k: float,
    ambient_c: float = DATASHEET_AMBIENT_C,
    altitude_m: float = 0.0,
) -> float:
    """Natural convection + radiation of the bare lateral surface π·D·L in still air [W]."""
    positive("length_m", length_m)
    housing_c = ambient_c + housing_rise_k
    convection = convection_w_per_m(
        diameter_m, housing_c, ambient_c, 0.0, 0.5 * math.pi, altitude_m
    )
    radiation = radiation_w_per_m(diameter_m, emissivity, housing_c, ambient_c)
    return length_m * (convection.loss_w_per_m + radiation)


def still_air_area_factor(
    diameter_m: float,
    length_m: float,
    emissivity: float,
    housing_ambient_resistance_k_per_w: float,
    housing_rise_k: float,
    ambient_c: float = DATASHEET_AMBIENT_C,
) -> float:
    """k such that k·(bare still-air loss) = ΔT/R_th2 at the given rise [-] (sea level).

    The calibration is made at sea level, as the datasheet's laboratory; at altitude the thinner
    air then cools less through the same k."""
    positive("housing_ambient_resistance_k_per_w", housing_ambient_resistance_k_per_w)
    positive("housing_rise_k", housing_rise_k)
    bare = bare_still_air_loss_w(diameter_m, length_m, emissivity, housing_rise_k, ambient_c)
    return housing_rise_k / (housing_ambient_resistance_k_per_w * bare)


# ---------------------------------------------------------------------- the housing


@dataclass(frozen=True, slots=True)
class HousingSurface:
    """A housing bound to its motor's datasheet: geometry, surface and the area factor k."""

    diameter_m: float
    length_m: float
    emissivity: float
    solar_absorptivity: float
    area_factor: float
    """k: effective area for convection and radiation in multiples of π·D·L [-]"""
    altitude_m: float = 0.0
    """site altitude for the air density [m]"""

    @classmethod
    def calibrated(
        cls, housing: HousingParams, motor: MotorParams, altitude_m: float = 0.0
    ) -> HousingSurface:
        """The housing with k from the motor's R_th2 at its nominal point, 25 °C, still air."""
        rise = datasheet_housing_rise_k(
            motor.thermal_resistance_winding_housing_k_per_w,
            motor.thermal_resistance_housing_ambient_k_per_w,
            motor.max_winding_temperature_c,
        )
        factor = still_air_area_factor(
            housing.diameter_m,
            housing.length_m,
            housing.emissivity,
            motor.thermal_resistance_housing_ambient_k_per_w,
            rise,
        )
        return cls(
            housing.diameter_m,
            housing.length_m,
            housing.emissivity,
            housing.solar_absorptivity,
            factor,
            altitude_m,
        )


@dataclass(frozen=True, slots=True)
class HousingExchange:
    """The housing's exchange with air and sun at one operating point."""

    resistance_k_per_w: float
    """effective R_th2 = (T_s − T_a)/(convection + radiation) [K/W], the secant at T_s"""
    solar_gain_w: float
    """absorbed sunshine [W]: a heat source in the housing node"""
    convection_w: float
    """convective loss at T_s [W] (negative when the housing is colder than the air)"""
    radiation_w: float
    """radiative loss at T_s [W]"""
    natural_convection_w: float
    forced_convection_w: float
    flow: AirFlow

    @property
    def forced(self) -> bool:
        """True where the wind (or the robot's speed) cools more than natural convection."""
        return abs(self.forced_convection_w) > abs(self.natural_convection_w)

    @property
    def loss_w(self) -> float:
        """convection + radiation at T_s [W]"""
        return self.convection_w + self.radiation_w


def _terms(
    surface: HousingSurface, housing_c: float, ambient_c: float, flow: AirFlow
) -> tuple[Convection, float]:
    """The convection terms [W/m] and the radiative loss [W/m] of the bare cylinder."""
    convection = convection_w_per_m(
        surface.diameter_m,
        housing_c,
        ambient_c,
        flow.speed_m_per_s,
        flow.angle_of_attack_rad,
        surface.altitude_m,
    )
    radiation = radiation_w_per_m(surface.diameter_m, surface.emissivity, housing_c, ambient_c)
    return convection, radiation


def heat_loss_w(
    surface: HousingSurface, housing_temperature_c: float, ambient_c: float, flow: AirFlow
) -> float:
    """Convection + radiation of the housing, area factor applied [W] (signed like ΔT)."""
    convection, radiation = _terms(surface, housing_temperature_c, ambient_c, flow)
    return (convection.loss_w_per_m + radiation) * surface.length_m * surface.area_factor


def housing_exchange(
    surface: HousingSurface,
    housing_temperature_c: float,
    ambient_c: float,
    wind_speed_m_per_s: float,
    wind_direction_deg: float,
    irradiance_w_per_m2: float,
    line_azimuth_deg: float,
    robot_speed_m_per_s: float,
    slope_angle_rad: float = 0.0,
) -> HousingExchange:
    """Effective R_th2 [K/W] and absorbed sun [W] of the housing at T_s, for the network's step.

    Use ``resistance_k_per_w`` as ``housing_ambient_resistance_k_per_w`` and add
    ``solar_gain_w`` to the *housing* node (or step with :func:`sol_air_temperature_c` as the
    ambient). The resistance is the secant at the present T_s: convection and radiation are
    not linear in ΔT, so it is to be re-evaluated as T_s moves (every step is exact enough: it
    changes by a few % over 10 K). For |T_s − T_a| below ``MIN_RISE_K`` it is evaluated there.
    """
    flow = air_flow(
        wind_speed_m_per_s,
        wind_direction_deg,
        line_azimuth_deg,
        robot_speed_m_per_s,
        slope_angle_rad,
    )
    convection, radiation = _terms(surface, housing_temperature_c, ambient_c, flow)
    scale = surface.length_m * surface.area_factor
    rise = housing_temperature_c - ambient_c
    if abs(rise) >= MIN_RISE_K:
        resistance = rise / ((convection.loss_w_per_m + radiation) * scale)
    else:
        at = math.copysign(MIN_RISE_K, rise)
        resistance = at / heat_loss_w(surface, ambient_c + at, ambient_c, flow)
    gain = (
        solar_gain_w_per_m(surface.diameter_m, surface.solar_absorptivity, irradiance_w_per_m2)
        * surface.length_m
    )
    return HousingExchange(
        resistance_k_per_w=resistance,
        solar_gain_w=gain,
        convection_w=convection.loss_w_per_m * scale,
        radiation_w=radiation * scale,
        natural_convection_w=convection.natural_w_per_m * scale,
        forced_convection_w=convection.forced_w_per_m * scale,
        flow=flow,
    )


def resistance_factor_to_still_air(
    surface: HousingSurface, housing_temperature_c: float, ambient_c: float, flow: AirFlow
) -> float:
    """R_th2 in ``flow`` over R_th2 in still air at the same T_s and T_a [-] (≤ 1 in any wind).

    The twin keeps the datasheet's constant R_th2 as the still-air value and multiplies it by
    this ratio: the wind's and the robot's own speed's effect at the present housing temperature,
    without the still-air nonlinearity (the area factor k cancels). Evaluated at a rise of
    ``MIN_RISE_K`` where |T_s − T_a| is smaller, like :func:`housing_exchange`."""
    rise = housing_temperature_c - ambient_c
    if abs(rise) < MIN_RISE_K:
        housing_temperature_c = ambient_c + math.copysign(MIN_RISE_K, rise)
    still = air_flow(0.0, 0.0, 0.0, 0.0)
    return heat_loss_w(surface, housing_temperature_c, ambient_c, still) / heat_loss_w(
        surface, housing_temperature_c, ambient_c, flow
    )


def sol_air_temperature_c(
    ambient_c: float, resistance_k_per_w: float, solar_gain_w: float
) -> float:
    """T_a + R_th2·P_sun [°C]: the ambient that, through R_th2, puts P_sun into the housing
    node; stepping the network with it equals adding P_sun to that node. The heat to ambient
    such a step reports then includes −P_sun·dt (the sun is a source in the energy audit)."""
    return ambient_c + resistance_k_per_w * solar_gain_w


def steady_housing_rise_k(
    surface: HousingSurface,
    heat_w: float,
    ambient_c: float,
    flow: AirFlow,
    max_rise_k: float = 250.0,
) -> float:
    """Steady T_s − T_a [K] when ``heat_w`` enters the housing (sun, or heat from the winding)
    and leaves by convection and radiation: the root of loss(ΔT) = heat_w (nonlinear)."""
    non_negative("heat_w", heat_w)
    if heat_w == 0.0:
        return 0.0
    from scipy.optimize import brentq

    def residual(rise: float) -> float:
        return heat_loss_w(surface, ambient_c + rise, ambient_c, flow) - heat_w

    if residual(max_rise_k) < 0.0:
        raise ValueError(f"heat_w = {heat_w!r} W: the housing would rise above {max_rise_k} K")
    return float(brentq(residual, 0.0, max_rise_k, xtol=1e-9, rtol=1e-12))
