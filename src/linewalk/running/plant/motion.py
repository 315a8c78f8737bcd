"""The plant's motion pieces: the braked robot's exact step (dv/dt = a0 − β·v) and a servo
drive's current for a wheel force."""

from __future__ import annotations

import math

from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models.channels import servo_drive_current_limit_a
from linewalk.core.models.gearhead import motor_shaft_torque_n_m, wheel_torque_n_m
from linewalk.core.params.records import GearheadParams


def exp_motion(v0: float, a0: float, beta: float, h: float) -> tuple[float, float, float, float]:
    """Integrate dv/dt = a0 − β·v from v0 over h, stopping where v reaches 0.

    Returns (time integrated, distance, v at the end, ∫v² dt)."""
    if beta < 1e-12:
        v1 = v0 + a0 * h
        tt = h
        if v1 < 0.0:
            tt = v0 / -a0
            v1 = 0.0
        distance = v0 * tt + 0.5 * a0 * tt * tt
        int_v2 = v0**2 * tt + v0 * a0 * tt**2 + a0**2 * tt**3 / 3.0
        return tt, distance, v1, int_v2
    v_inf = a0 / beta
    dv = v0 - v_inf
    tt = h
    decay = math.exp(-beta * h)
    v1 = v_inf + dv * decay
    if v1 < 0.0 <= v0:  # v_inf < 0: zero crossing at e^{−βt} = −v_inf/dv
        tt = -math.log(-v_inf / dv) / beta
        decay = -v_inf / dv
        v1 = 0.0
    e1 = (1.0 - decay) / beta
    e2 = (1.0 - decay * decay) / (2.0 * beta)
    distance = v_inf * tt + dv * e1
    int_v2 = v_inf * v_inf * tt + 2.0 * v_inf * dv * e1 + dv * dv * e2
    return tt, distance, v1, int_v2


def servo_current(
    unit: MotorUnit,
    g: GearheadParams,
    max_current_a: float,
    wheel_radius_m: float,
    motor_speed_per_speed: float,
    r_w: float,
    wheel_force: float,
    v: float,
    v_bus: float,
    moving: bool,
) -> tuple[float, float]:
    """Armature current [A] of a servo drive for a wheel force [N], saturated by the amplifier
    (its rating and supply voltage); (current, wheel force achieved)."""
    tf = unit.friction_torque_n_m if moving else 0.0
    k = unit.torque_constant_n_m_per_a
    shaft = motor_shaft_torque_n_m(
        wheel_force * wheel_radius_m, g.ratio, g.efficiency, g.back_driving_efficiency
    )
    current = (shaft + tf) / k
    emf = k * motor_speed_per_speed * v
    i_max = servo_drive_current_limit_a(v_bus, emf, r_w, max_current_a)
    i_min = -max_current_a
    if current > i_max or current < i_min:
        current = min(max(current, i_min), i_max)
        shaft = k * current - tf
        wheel_torque = wheel_torque_n_m(shaft, g.ratio, g.efficiency, g.back_driving_efficiency)
        return current, wheel_torque / wheel_radius_m
    return current, wheel_force
