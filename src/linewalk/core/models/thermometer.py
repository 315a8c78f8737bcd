"""Winding thermometer: the copper's own resistance read with a test current while the rotor is
clamped (resistance thermometry).

With the robot clamped the rotor does not turn, so there is no back-EMF, and the motor's
terminal voltage is the brush drop plus R(T_w)·I. The brush drop of graphite brushes is a
few tenths of a volt and not repeatable, far more than the R(T_w)·I change of a few mV/K, so
the reading uses two test currents, I_1 and I_2 = 2·I_1, and the difference of the two
voltages, in which a constant brush drop cancels:

    R̂ = (V_2 − V_1) / (I_2 − I_1),   T̂_w = (R̂ − r_0) / r_1,

with R(T) = r_0 + r_1·T the copper resistance of :func:`linewalk.core.models.motor.
winding_resistance_coefficients` (eq. 1, the one R(T)). Each voltage carries noise σ_V and is
quantised to the resolution q, so σ(T̂_w) = √2·√(σ_V² + q²/12) / (I_1·α·R_ref)
(:func:`reading_std_k`). For the RE 40 148877 (R_ref = 1.13 Ω, α = 0.0039 /K: 4.4 mV/K at
1 A), a 1 mV resolution and 0.5 mV noise at I_1 = 1 A give σ ≈ 0.19 K; a 0.5 K reading needs
σ_V ≲ 1.5 mV at 1 A (resolution ≲ 5 mV with no other noise). The test currents' heat,
R·I² ≈ 1-5 W for some tens of milliseconds every few seconds, is left out (≈ 0.02 W on
average). A gain error of the current measurement scales R̂: 0.1 % reads as 0.26 K.
"""

from __future__ import annotations

import math

from linewalk.core.models.motor import winding_resistance_coefficients, winding_resistance_ohm
from linewalk.core.models.sensors import quantise


def temperature_from_resistance_c(
    resistance_ohm: float,
    resistance_ref_ohm: float,
    reference_temperature_c: float,
    temperature_coefficient_per_k: float,
) -> float:
    """The winding temperature whose R(T) is ``resistance_ohm`` [°C] (eq. 1 solved for T)."""
    r_0, r_per_k = winding_resistance_coefficients(
        resistance_ref_ohm, reference_temperature_c, temperature_coefficient_per_k
    )
    return (resistance_ohm - r_0) / r_per_k


def two_current_resistance_ohm(
    voltage_low_v: float, voltage_high_v: float, current_low_a: float, current_high_a: float
) -> float:
    """R from two terminal voltages at two test currents [Ω]; a constant brush drop cancels."""
    return (voltage_high_v - voltage_low_v) / (current_high_a - current_low_a)


def reading_c(
    winding_temperature_c: float,
    test_current_a: float,
    brush_voltage_drop_v: float,
    voltage_resolution_v: float,
    noise_low_v: float,
    noise_high_v: float,
    resistance_ref_ohm: float,
    reference_temperature_c: float,
    temperature_coefficient_per_k: float,
) -> float:
    """One reading [°C] of a winding at ``winding_temperature_c`` with test currents I and 2·I,
    the two voltages' noise draws ``noise_low_v``, ``noise_high_v`` [V] and their quantisation."""
    r = winding_resistance_ohm(
        winding_temperature_c,
        resistance_ref_ohm,
        reference_temperature_c,
        temperature_coefficient_per_k,
    )
    low, high = test_current_a, 2.0 * test_current_a
    v_low = quantise(brush_voltage_drop_v + r * low + noise_low_v, voltage_resolution_v)
    v_high = quantise(brush_voltage_drop_v + r * high + noise_high_v, voltage_resolution_v)
    return temperature_from_resistance_c(
        two_current_resistance_ohm(v_low, v_high, low, high),
        resistance_ref_ohm,
        reference_temperature_c,
        temperature_coefficient_per_k,
    )


def reading_std_k(
    test_current_a: float,
    voltage_noise_std_v: float,
    voltage_resolution_v: float,
    resistance_ref_ohm: float,
    temperature_coefficient_per_k: float,
) -> float:
    """Standard deviation of one reading [K]: √2·√(σ_V² + q²/12) / (I·α·R_ref)."""
    sigma_v = math.sqrt(voltage_noise_std_v**2 + voltage_resolution_v**2 / 12.0)
    return (
        math.sqrt(2.0)
        * sigma_v
        / (test_current_a * temperature_coefficient_per_k * resistance_ref_ohm)
    )
