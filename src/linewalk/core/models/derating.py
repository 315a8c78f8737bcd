"""Derating of rated current and torque with ambient temperature and mounting (paper eq. 5-10).

The paper's eq. 5-7 and 9-10 neglect the no-load (friction + iron) loss. Here the steady state
of the two-node network is solved with it, so that the model reproduces the datasheet's nominal
current at 25 °C (the residual is reported by :func:`datasheet_residual`). The paper's printed
form is kept as :func:`paper_rated_current_a` for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from linewalk.core.models.motor import winding_resistance_ohm


def rated_current_a(
    ambient_c: float,
    max_winding_temperature_c: float,
    resistance_ref_ohm: float,
    winding_housing_resistance_k_per_w: float,
    housing_ambient_resistance_k_per_w: float,
    no_load_loss_w: float = 0.0,
    reference_temperature_c: float = 25.0,
    temperature_coefficient_per_k: float = 0.0039,
) -> float:
    """Continuous current that brings the winding exactly to T_max in steady state [A].

    From T_max − T_A = (R_th1 + R_th2,mod)·(R(T_max)·I² + P_0) (eq. 6 with P_0 added). Returns 0
    when the ambient alone (plus P_0) already reaches T_max.
    """
    r_max = winding_resistance_ohm(
        max_winding_temperature_c,
        resistance_ref_ohm,
        reference_temperature_c,
        temperature_coefficient_per_k,
    )
    total = winding_housing_resistance_k_per_w + housing_ambient_resistance_k_per_w
    copper_w = (max_winding_temperature_c - ambient_c) / total - no_load_loss_w
    return math.sqrt(copper_w / r_max) if copper_w > 0.0 else 0.0


def rated_torque_n_m(
    rated_current: float, torque_constant_n_m_per_a: float, no_load_current_a: float
) -> float:
    """Rated output torque M_N = k_t·(I_N − I_0) [N·m] (the datasheet's own relation)."""
    return max(torque_constant_n_m_per_a * (rated_current - no_load_current_a), 0.0)


def paper_rated_current_a(
    ambient_c: float,
    nominal_current_25c_a: float,
    max_winding_temperature_c: float,
    winding_housing_resistance_k_per_w: float,
    housing_ambient_resistance_k_per_w: float,
    housing_ambient_resistance_mod_k_per_w: float,
) -> float:
    """The paper's eq. 9 as printed: I_N(25 °C)·√((T_max−T_A)/(T_max−25)·(R1+R2)/(R1+R2,mod))."""
    ratio = (max_winding_temperature_c - ambient_c) / (max_winding_temperature_c - 25.0)
    if ratio <= 0.0:
        return 0.0
    r1 = winding_housing_resistance_k_per_w
    mounting = (r1 + housing_ambient_resistance_k_per_w) / (
        r1 + housing_ambient_resistance_mod_k_per_w
    )
    return nominal_current_25c_a * math.sqrt(ratio * mounting)


def housing_ambient_resistance_from_rise(
    housing_rise_k: float,
    current_a: float,
    resistance_at_ambient_ohm: float,
    winding_housing_resistance_k_per_w: float,
    temperature_coefficient_per_k: float = 0.0039,
    no_load_loss_w: float = 0.0,
) -> float:
    """Identify R_th2,mod from a measured steady housing rise ΔT_s at current I (eq. 8) [K/W].

    R_th2,mod = ΔT_s·(1 − α·R_th1·R_TA·I²) / (R_TA·I²·(1 + α·ΔT_s) + P_0·(...)); with P_0 = 0 it
    is the printed eq. 8 exactly. α is taken relative to T_A as in eq. 2.
    """
    if housing_rise_k <= 0.0 or current_a <= 0.0:
        raise ValueError(
            f"housing_rise_k = {housing_rise_k} K and current_a = {current_a} A must be positive"
        )
    r1 = winding_housing_resistance_k_per_w
    alpha = temperature_coefficient_per_k
    copper = resistance_at_ambient_ohm * current_a**2
    denominator = 1.0 - alpha * r1 * copper
    if denominator <= 0.0:
        raise ValueError(f"current_a = {current_a} A: no steady state (thermal runaway)")
    power_w = (copper * (1.0 + alpha * housing_rise_k) + no_load_loss_w) / denominator
    return housing_rise_k / power_w


def housing_ambient_resistance_from_measurement(
    housing_rise_k: float,
    current_a: float,
    ambient_c: float,
    resistance_ref_ohm: float,
    winding_housing_resistance_k_per_w: float,
    reference_temperature_c: float = 25.0,
    temperature_coefficient_per_k: float = 0.0039,
    no_load_loss_w: float = 0.0,
) -> float:
    """Eq. 8 with the package's own reference: R and α given at T_ref (25 °C) [K/W].

    Eq. 2 writes the same straight line from T_A, with α_A = α/(1 + α·(T_A − T_ref)); this
    converts once so a caller cannot pass the 25 °C coefficient where eq. 8 needs α_A."""
    shift = winding_resistance_ohm(
        ambient_c, 1.0, reference_temperature_c, temperature_coefficient_per_k
    )
    return housing_ambient_resistance_from_rise(
        housing_rise_k,
        current_a,
        resistance_ref_ohm * shift,
        winding_housing_resistance_k_per_w,
        temperature_coefficient_per_k / shift,
        no_load_loss_w,
    )


@dataclass(frozen=True)
class DatasheetResidual:
    """How well the steady-state model reproduces a datasheet's nominal current at 25 °C."""

    modelled_nominal_current_a: float
    datasheet_nominal_current_a: float
    relative_residual: float  # (modelled − datasheet) / datasheet
    eq5_left_k: float  # T_max − 25 °C
    eq5_right_k: float  # (R_th1 + R_th2)·R(T_max)·I_N² — copper only, as printed


def datasheet_residual(
    nominal_current_a: float,
    max_winding_temperature_c: float,
    resistance_ref_ohm: float,
    winding_housing_resistance_k_per_w: float,
    housing_ambient_resistance_k_per_w: float,
    no_load_loss_w: float,
    reference_temperature_c: float = 25.0,
    temperature_coefficient_per_k: float = 0.0039,
) -> DatasheetResidual:
    """Check eq. 5 against the datasheet and report both sides rather than hiding the gap."""
    modelled = rated_current_a(
        25.0,
        max_winding_temperature_c,
        resistance_ref_ohm,
        winding_housing_resistance_k_per_w,
        housing_ambient_resistance_k_per_w,
        no_load_loss_w,
        reference_temperature_c,
        temperature_coefficient_per_k,
    )
    r_max = winding_resistance_ohm(
        max_winding_temperature_c,
        resistance_ref_ohm,
        reference_temperature_c,
        temperature_coefficient_per_k,
    )
    total = winding_housing_resistance_k_per_w + housing_ambient_resistance_k_per_w
    return DatasheetResidual(
        modelled,
        nominal_current_a,
        (modelled - nominal_current_a) / nominal_current_a,
        max_winding_temperature_c - 25.0,
        total * r_max * nominal_current_a**2,
    )
