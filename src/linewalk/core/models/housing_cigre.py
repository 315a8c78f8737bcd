"""CIGRE TB 601's terms for the housing's cylinder: air properties, convection, radiation and sun
per metre (:mod:`linewalk.core.models.housing`, whose docstring states the equations)."""

from __future__ import annotations

from dataclasses import dataclass

try:
    from linerate.equations import convective_cooling as _convection
    from linerate.equations import dimensionless as _dimensionless
    from linerate.equations import radiative_cooling as _radiation
    from linerate.equations import solar_heating as _solar
    from linerate.equations.cigre601 import convective_cooling as _cigre601
except ImportError as error:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        "linewalk.core.models.housing needs linerate (CIGRE TB 601 equations): "
        "pip install 'linewalk[weather]'"
    ) from error

from linewalk.core.models.air_flow import finite, fraction, non_negative, positive, temperature

AIR_SPECIFIC_HEAT_J_PER_KG_K = 1005.0
"""c_f in Pr = c_f·μ_f/λ_f, the value linerate's CIGRE TB 601 model uses."""

SMOOTH_ROUGHNESS = 0.0
"""TB 601's roughness number Rs of the housing: a drawn, coated tube is smooth (Rs = 0 selects
the smooth rows of Table 4 and the smooth direction correction)."""


# ------------------------------------------------------------------------ TB 601 terms


@dataclass(frozen=True, slots=True)
class AirProperties:
    """Air at the film temperature (TB 601 eq. 18-20)."""

    film_temperature_c: float
    thermal_conductivity_w_per_m_k: float
    dynamic_viscosity_kg_per_m_s: float
    density_kg_per_m3: float
    kinematic_viscosity_m2_per_s: float
    prandtl_number: float


def air_properties(
    housing_temperature_c: float, ambient_c: float, altitude_m: float = 0.0
) -> AirProperties:
    """λ_f, μ_f, γ, ν_f and Pr at T_f = (T_s + T_a)/2 and the altitude [SI]."""
    film = 0.5 * (housing_temperature_c + ambient_c)
    conductivity = float(_cigre601.compute_thermal_conductivity_of_air(film))
    viscosity = float(_cigre601.compute_dynamic_viscosity_of_air(film))
    density = float(_cigre601.compute_air_density(film, altitude_m))
    kinematic = float(_cigre601.compute_kinematic_viscosity_of_air(viscosity, density))
    prandtl = float(
        _dimensionless.compute_prandtl_number(conductivity, viscosity, AIR_SPECIFIC_HEAT_J_PER_KG_K)
    )
    return AirProperties(film, conductivity, viscosity, density, kinematic, prandtl)


@dataclass(frozen=True, slots=True)
class Convection:
    """Convective loss per metre of cylinder [W/m], both regimes and the one TB 601 takes."""

    natural_w_per_m: float
    forced_w_per_m: float
    reynolds_number: float
    grashof_prandtl: float

    @property
    def loss_w_per_m(self) -> float:
        """P_c with Nu = max(Nu_δ, Nu_nat) [W/m] (TB 601 p. 28), signed like T_s − T_a."""
        if abs(self.forced_w_per_m) > abs(self.natural_w_per_m):
            return self.forced_w_per_m
        return self.natural_w_per_m

    @property
    def forced(self) -> bool:
        """True where the wind's Nusselt number exceeds natural convection's."""
        return abs(self.forced_w_per_m) > abs(self.natural_w_per_m)


def convection_w_per_m(
    diameter_m: float,
    housing_temperature_c: float,
    ambient_c: float,
    air_speed_m_per_s: float,
    angle_of_attack_rad: float,
    altitude_m: float = 0.0,
) -> Convection:
    """Forced and natural convection of a smooth horizontal cylinder [W/m] (TB 601 eq. 17-23).

    Below Re = 35 Table 4 has no row and the forced term is 0 (natural convection governs)."""
    positive("diameter_m", diameter_m)
    temperature("housing_temperature_c", housing_temperature_c)
    temperature("ambient_c", ambient_c)
    non_negative("air_speed_m_per_s", air_speed_m_per_s)
    finite("altitude_m", altitude_m)
    air = air_properties(housing_temperature_c, ambient_c, altitude_m)
    reynolds = float(
        _dimensionless.compute_reynolds_number(
            air_speed_m_per_s, diameter_m, air.kinematic_viscosity_m2_per_s
        )
    )
    nu_90 = _cigre601.compute_perpendicular_flow_nusseltnumber(reynolds, SMOOTH_ROUGHNESS)
    nu_delta = float(
        _cigre601.correct_wind_direction_effect_on_nusselt_number(
            nu_90, angle_of_attack_rad, SMOOTH_ROUGHNESS
        )
    )
    grashof = float(
        _dimensionless.compute_grashof_number(
            diameter_m, housing_temperature_c, ambient_c, air.kinematic_viscosity_m2_per_s
        )
    )
    nu_natural = float(
        _cigre601.compute_horizontal_natural_nusselt_number(grashof, air.prandtl_number)
    )

    def loss(nusselt: float) -> float:
        return float(
            _convection.compute_convective_cooling(
                housing_temperature_c, ambient_c, nusselt, air.thermal_conductivity_w_per_m_k
            )
        )

    return Convection(loss(nu_natural), loss(nu_delta), reynolds, grashof * air.prandtl_number)


def radiation_w_per_m(
    diameter_m: float, emissivity: float, housing_temperature_c: float, ambient_c: float
) -> float:
    """Long-wave exchange with surroundings at the ambient temperature [W/m] (TB 601 eq. 27).

    TB 601 takes sky and ground at T_a; a clear sky is colder, so this errs on the warm side."""
    positive("diameter_m", diameter_m)
    fraction("emissivity", emissivity)
    temperature("housing_temperature_c", housing_temperature_c)
    temperature("ambient_c", ambient_c)
    return float(
        _radiation.compute_radiative_cooling(
            housing_temperature_c, ambient_c, diameter_m, emissivity
        )
    )


def solar_gain_w_per_m(
    diameter_m: float, solar_absorptivity: float, irradiance_w_per_m2: float
) -> float:
    """Absorbed sunshine α_s·I_T·D [W/m] (TB 601 eq. 8).

    ``irradiance_w_per_m2`` is TB 601's I_T: the global radiation the cylinder receives per
    unit of projected area (direct, diffuse and ground-reflected, eq. 9); for a cylinder
    across the sun's rays under a clear sky it is about the direct normal plus the diffuse
    irradiance (:func:`linewalk.core.weather.clear_sky_irradiance_on_housing_w_per_m2`)."""
    positive("diameter_m", diameter_m)
    fraction("solar_absorptivity", solar_absorptivity)
    non_negative("irradiance_w_per_m2", irradiance_w_per_m2)
    return float(_solar.compute_solar_heating(solar_absorptivity, irradiance_w_per_m2, diameter_m))
