"""Unit grammar and the few conversions linewalk needs, defined once.

Grammar (used for every parameter, signal, CSV column, JSON key and CLI flag):
``<quantity>_<unit>`` with the unit spelled in ASCII, e.g. ``resistance_ohm``,
``speed_m_per_s``, ``thermal_resistance_k_per_w``, ``torque_n_m``.

Inside the code everything is SI (m, s, kg, N, N·m, V, A, Ω, W, J, rad/s) with one documented
exception: absolute temperatures are carried in degrees Celsius (suffix ``_c``) because every
thermal equation in the model uses temperature differences only, except copper resistance whose
reference temperature is itself given in °C. Temperature differences carry the suffix ``_k``.
"""

from __future__ import annotations

import math

GRAVITY_M_PER_S2 = 9.80665
SECONDS_PER_HOUR = 3600.0
JOULES_PER_WATT_HOUR = 3600.0
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)

#: Unit suffix -> human readable unit, used in error messages, plots and docs.
UNIT_SUFFIXES: dict[str, str] = {
    "_ohm": "Ω",
    "_h": "H",
    "_v": "V",
    "_a": "A",
    "_w": "W",
    "_wh": "Wh",
    "_j": "J",
    "_ah": "Ah",
    "_c": "°C",
    "_k": "K",
    "_k_per_w": "K/W",
    "_j_per_k": "J/K",
    "_per_k": "1/K",
    "_s": "s",
    "_hz": "Hz",
    "_m": "m",
    "_m2": "m²",
    "_kg": "kg",
    "_kg_m2": "kg·m²",
    "_kg_per_m": "kg/m",
    "_kg_per_m3": "kg/m³",
    "_n": "N",
    "_n_m": "N·m",
    "_n_per_m": "N/m",
    "_n_m_per_a": "N·m/A",
    "_v_s_per_rad": "V·s/rad",
    "_rad": "rad",
    "_rad_per_s": "rad/s",
    "_rad_per_s_per_v": "rad/s/V",
    "_per_s": "1/s",
    "_m_per_s": "m/s",
    "_m_per_s2": "m/s²",
    "_rpm": "rpm",
    "_deg": "°",
    "_w_per_m2": "W/m²",
    "_percent": "%",
}


def unit_of(name: str) -> str:
    """Human readable unit of a field named with the unit grammar ('' if dimensionless)."""
    best = ""
    for suffix in UNIT_SUFFIXES:
        if name.endswith(suffix) and len(suffix) > len(best):
            best = suffix
    return UNIT_SUFFIXES.get(best, "")


def rpm_to_rad_per_s(speed_rpm: float) -> float:
    """Convert [rpm] to [rad/s]."""
    return speed_rpm / RPM_PER_RAD_S


def joules_to_wh(energy_j: float) -> float:
    """Convert [J] to [Wh]."""
    return energy_j / JOULES_PER_WATT_HOUR
