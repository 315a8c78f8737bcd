"""Brushed DC motor electrics (paper eq. 1-2) and no-load loss.

Pure functions of floats. Sign convention: current and torque positive when the motor drives
(converts electrical power into mechanical), so a braking motor has negative electromagnetic
power; the helpers below are written for magnitudes where that is clearer.
"""

from __future__ import annotations


def winding_resistance_ohm(
    winding_temperature_c: float,
    resistance_ref_ohm: float,
    reference_temperature_c: float = 25.0,
    temperature_coefficient_per_k: float = 0.0039,
) -> float:
    """Copper resistance R(T_w) = R_ref·(1 + α·(T_w − T_ref)) [Ω] (eq. 1; eq. 2 is the same line
    re-referenced to the ambient temperature)."""
    return resistance_ref_ohm * (
        1.0 + temperature_coefficient_per_k * (winding_temperature_c - reference_temperature_c)
    )


def winding_resistance_coefficients(
    resistance_ref_ohm: float, reference_temperature_c: float, temperature_coefficient_per_k: float
) -> tuple[float, float]:
    """R(T_w) of :func:`winding_resistance_ohm` as r_0 + r_1·T_w: (r_0 [Ω], r_1 [Ω/K]), the form
    the thermal network's linear step and its steady states need."""
    return (
        resistance_ref_ohm * (1.0 - temperature_coefficient_per_k * reference_temperature_c),
        temperature_coefficient_per_k * resistance_ref_ohm,
    )


def back_emf_v(back_emf_constant_v_s_per_rad: float, motor_speed_rad_per_s: float) -> float:
    """Back-EMF E = k_e·ω_m [V]; the paper's k_e·n with n in rad/s."""
    return back_emf_constant_v_s_per_rad * motor_speed_rad_per_s


def electromagnetic_torque_n_m(torque_constant_n_m_per_a: float, current_a: float) -> float:
    """Air-gap torque k_t·I [N·m]."""
    return torque_constant_n_m_per_a * current_a


def no_load_loss_w(friction_torque_n_m: float, motor_speed_rad_per_s: float) -> float:
    """Friction + iron loss k_t·I_0·|ω| [W], heat released in the motor (modelled in the winding
    node, as the datasheet's nominal current accounts for it)."""
    return friction_torque_n_m * abs(motor_speed_rad_per_s)
