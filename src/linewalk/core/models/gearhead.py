"""Gearhead: ratio and efficiency applied in the direction of power flow.

The printed eq. 13/14 multiply the braking torque by η_T·η_m; when the wheel back-drives the
motor the gear loss adds to the braking torque instead: T_wheel = i·τ_m / η_back.
"""

from __future__ import annotations

from typing import Any


def wheel_torque_n_m(
    motor_shaft_torque_n_m: float, ratio: float, efficiency: float, back_driving_efficiency: float
) -> float:
    """Wheel torque for a motor shaft torque (both positive in the direction of motion) [N·m].

    Driving (τ_m ≥ 0, power motor → wheel): T = i·η·τ_m. Braking (τ_m < 0, power wheel →
    motor): T = i·τ_m/η_back, larger in magnitude than i·τ_m.
    """
    if motor_shaft_torque_n_m >= 0.0:
        return ratio * efficiency * motor_shaft_torque_n_m
    return ratio * motor_shaft_torque_n_m / back_driving_efficiency


def motor_shaft_torque_n_m(
    wheel_torque: float, ratio: float, efficiency: float, back_driving_efficiency: float
) -> float:
    """Inverse of :func:`wheel_torque_n_m`: the shaft torque a wheel torque requires [N·m]."""
    if wheel_torque >= 0.0:
        return wheel_torque / (ratio * efficiency)
    return wheel_torque * back_driving_efficiency / ratio


def braking_force_per_shaft_torque_per_m(
    ratio: float, back_driving_efficiency: float, wheel_radius_m: float
) -> float:
    """Wheel braking force per unit of motor shaft braking torque, i/(η_back·r) [N per N·m]
    (:func:`wheel_torque_n_m` for τ_m < 0, divided by the wheel radius)."""
    return ratio / (back_driving_efficiency * wheel_radius_m)


def braking_force_n(
    current_a: Any,
    force_per_shaft_torque: float,
    friction_torque_n_m: float,
    torque_constant_n_m_per_a: float,
) -> Any:
    """Wheel braking force [N] of a motor braking with ``current_a``: its electromagnetic and
    friction torques, k·I + T_f, through the back-driven gear."""
    return (torque_constant_n_m_per_a * current_a + friction_torque_n_m) * force_per_shaft_torque


def braking_current_a(
    force_n: Any,
    force_per_shaft_torque: float,
    friction_torque_n_m: Any,
    torque_constant_n_m_per_a: float,
) -> Any:
    """Inverse of :func:`braking_force_n`: the current for a wheel braking force [A]
    (negative where friction alone brakes more)."""
    return (force_n / force_per_shaft_torque - friction_torque_n_m) / torque_constant_n_m_per_a
