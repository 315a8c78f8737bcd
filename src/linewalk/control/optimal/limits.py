"""The temperature-independent limits of a braking segment the predictor precomputes."""

from __future__ import annotations

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.models.gearhead import braking_current_a
from linewalk.core.models.robot import adhesion_limit_n, normal_loads_n, rolling_resistance_n


def adhesion_currents_a(
    dt: Drivetrain,
    mu: float,
    weight_n: float,
    force_per_shaft_torque: float,
    demand: float,
    slope: float,
) -> tuple[float, float]:
    """The most current each motor brakes with within adhesion (0 where friction alone
    exceeds it) for a braking demand [N] on ``slope`` [rad], with the normal loads of the
    wheels braking the whole demand (braking loads the rear) [A]."""
    robot = dt.robot
    # the wire's tangential force on the robot: the wheels' (−demand) less rolling resistance
    rolling = rolling_resistance_n(robot.rolling_resistance_coefficient, weight_n, slope)
    tangential = -demand - rolling
    n_front, n_rear = normal_loads_n(
        robot.mass_kg, slope, tangential, robot.wheelbase_m, robot.centre_of_mass_below_wire_m
    )
    front, rear = dt.front, dt.rear
    return (
        max(
            braking_current_a(
                adhesion_limit_n(mu, n_front),
                force_per_shaft_torque,
                front.friction_torque_n_m,
                front.torque_constant_n_m_per_a,
            ),
            0.0,
        ),
        max(
            braking_current_a(
                adhesion_limit_n(mu, n_rear),
                force_per_shaft_torque,
                rear.friction_torque_n_m,
                rear.torque_constant_n_m_per_a,
            ),
            0.0,
        ),
    )
