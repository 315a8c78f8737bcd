"""Forces on the robot along the wire (paper eq. 11-12) and the wheels' normal loads.

Slope angle θ is positive where the wire rises in the direction of travel; v > 0 forward.
The paper's G·tanθ/√(1+tan²θ) is G·sinθ and G/√(1+tan²θ) is G·cosθ (eq. 12).
Along the wire:  m_eff·dv/dt = −G·sinθ − f·G·cosθ·sgn(v) − ½ρC_D·A·v|v| + F_wheels
"""

from __future__ import annotations

import math

from linewalk.core.units import GRAVITY_M_PER_S2


def effective_mass_kg(
    mass_kg: float,
    wheel_radius_m: float,
    wheel_inertia_kg_m2: float,
    rotor_inertias_kg_m2: tuple[float, ...],
    ratio: float,
) -> float:
    """Body mass plus each driven wheel's (J_wheel + i²·J_rotor)/r² [kg] (gear inertia neglected)."""
    r2 = wheel_radius_m * wheel_radius_m
    return mass_kg + sum(
        (wheel_inertia_kg_m2 + ratio * ratio * j) / r2 for j in rotor_inertias_kg_m2
    )


def rolling_resistance_n(
    rolling_resistance_coefficient: float, weight_n: float, slope_angle_rad: float
) -> float:
    """Rolling resistance on the wire [N]: f·W·cos θ (the wheels' load normal to the wire)."""
    return rolling_resistance_coefficient * weight_n * math.cos(slope_angle_rad)


def resistive_force_n(
    mass_kg: float,
    slope_angle_rad: float,
    speed_m_per_s: float,
    rolling_resistance_coefficient: float,
    drag_area_m2: float,
    air_density_kg_per_m3: float,
) -> float:
    """Gravity + rolling + drag force opposing forward motion [N] (negative = pushes forward)."""
    weight = mass_kg * GRAVITY_M_PER_S2
    rolling = rolling_resistance_n(rolling_resistance_coefficient, weight, slope_angle_rad)
    if speed_m_per_s < 0.0:
        rolling = -rolling
    drag = 0.5 * air_density_kg_per_m3 * drag_area_m2 * speed_m_per_s * abs(speed_m_per_s)
    return weight * math.sin(slope_angle_rad) + rolling + drag


#: Total wheel force for constant speed [N]: > 0 the robot must be driven, < 0 braked. At
#: constant speed the wheels balance the resistive force exactly; eq. 12 gives the braking
#: torque −r·(this) for a descent.
required_wheel_force_n = resistive_force_n


def normal_loads_n(
    mass_kg: float,
    slope_angle_rad: float,
    wheel_tangential_force_n: float,
    wheelbase_m: float,
    centre_of_mass_below_wire_m: float,
    rear_slope_angle_rad: float | None = None,
) -> tuple[float, float]:
    """(front, rear) wheel normal loads from the pitch moment balance [N].

    The body hangs a height h below the wire. The wire's total tangential force on the robot F
    (wheel forces less rolling resistance, > 0 forward) acts at the wire; gravity's and inertia's
    along-wire parts act at the centre of mass and sum to −F. Moments about the wire between the
    wheels give N_front − N_rear = 2·h·F/a_wb: braking (F < 0) loads the rear wheel, driving
    loads the front.

    Each wheel carries half the weight. With ``rear_slope_angle_rad`` [rad] each wheel rests
    on its own slope (the wire kinks under each wheel of a loaded span, `line.loaded`):
    ``slope_angle_rad`` is then the front wheel's contact slope and each half of the weight
    splits along its own wheel's tangent; without it both wheels rest on ``slope_angle_rad``.
    """
    weight = mass_kg * GRAVITY_M_PER_S2
    normal_front = weight * math.cos(slope_angle_rad)
    normal_rear = (
        normal_front if rear_slope_angle_rad is None else weight * math.cos(rear_slope_angle_rad)
    )
    shift = centre_of_mass_below_wire_m * wheel_tangential_force_n / wheelbase_m
    return 0.5 * normal_front + shift, 0.5 * normal_rear - shift


def adhesion_limit_n(adhesion_coefficient: float, normal_load_n: float) -> float:
    """The most tangential force a wheel passes to the wire, μ·max(N, 0) [N]."""
    return adhesion_coefficient * max(normal_load_n, 0.0)
