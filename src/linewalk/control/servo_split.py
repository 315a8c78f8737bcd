"""Servo-split physics: the quasi-static servo load on a climb or flat as a function of the
front wheel's share of the wheel force, its window within adhesion and the amplifiers, and the
share that balances the two windings (:func:`balancing_share`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.models.gearhead import motor_shaft_torque_n_m
from linewalk.core.models.robot import adhesion_limit_n, normal_loads_n, resistive_force_n


class ServoCurrents(NamedTuple):
    """Armature currents of the two motors (signed, > 0 driving) [A]."""

    front_a: float
    rear_a: float


@dataclass(frozen=True, slots=True)
class ServoSplit:
    """Quasi-static servo load on a segment as a function of the front wheel's share s of the
    total wheel force: I_front = front_a0 + front_a1·s, I_rear = rear_a0 + rear_a1·s [A] (signed,
    > 0 driving), and the window of s within adhesion μ·N and the amplifier's current limit
    (empty window: lower > upper, the plant's default split applies). The derated rated
    current is a continuous rating: climbs exceed it with the default split too, and the
    temperatures it protects are what the split balances and the supervisor limits."""

    nominal: float
    lower: float
    upper: float
    front_a0: float
    front_a1: float
    rear_a0: float
    rear_a1: float

    def currents_a(self, share: float) -> ServoCurrents:
        return ServoCurrents(
            self.front_a0 + self.front_a1 * share, self.rear_a0 + self.rear_a1 * share
        )


def _share_window(a0: float, a1: float, limit: float) -> tuple[float, float]:
    """The s with |a0 + a1·s| ≤ limit (a1 ≠ 0), as an interval."""
    lo, hi = (-limit - a0) / a1, (limit - a0) / a1
    return (lo, hi) if a1 > 0.0 else (hi, lo)


def servo_split(
    dt: Drivetrain, slope: float, speed: float, adhesion_coefficient: float
) -> ServoSplit:
    """The servo load at constant ``speed`` on ``slope`` split by the front share s (see
    :class:`ServoSplit`); the nominal share is the plant's default, in proportion to the
    normal loads (``running/plant/simulated.py``)."""
    robot = dt.robot
    force = resistive_force_n(
        robot.mass_kg,
        slope,
        speed,
        robot.rolling_resistance_coefficient,
        robot.drag_area_m2,
        robot.air_density_kg_per_m3,
    )
    # the wire's tangential force on the robot: the wheels' force less rolling resistance
    tangential = resistive_force_n(
        robot.mass_kg, slope, speed, 0.0, robot.drag_area_m2, robot.air_density_kg_per_m3
    )
    nf, nr = normal_loads_n(
        robot.mass_kg, slope, tangential, robot.wheelbase_m, robot.centre_of_mass_below_wire_m
    )
    g = dt.gearhead
    # the shaft torque of the whole wheel force: through the gear forward when driving,
    # backward when braking
    torque = motor_shaft_torque_n_m(
        robot.wheel_radius_m * force, g.ratio, g.efficiency, g.back_driving_efficiency
    )
    k1, k2 = dt.front.torque_constant_n_m_per_a, dt.rear.torque_constant_n_m_per_a
    a0, a1 = dt.front.friction_torque_n_m / k1, torque / k1
    b0, b1 = (torque + dt.rear.friction_torque_n_m) / k2, -torque / k2
    amp = robot.servo_amplifier.max_current_a
    lo, hi = 0.0, 1.0
    if abs(force) > 1e-9:
        lo = max(lo, 1.0 - adhesion_limit_n(adhesion_coefficient, nr) / abs(force))
        hi = min(hi, adhesion_limit_n(adhesion_coefficient, nf) / abs(force))
        for c0, c1, limit in ((a0, a1, amp), (b0, b1, amp)):
            w_lo, w_hi = _share_window(c0, c1, limit)
            lo, hi = max(lo, w_lo), min(hi, w_hi)
    return ServoSplit(nf / (nf + nr), lo, hi, a0, a1, b0, b1)


def servo_currents_a(dt: Drivetrain, slope: float, speed: float) -> ServoCurrents:
    """Quasi-static servo currents (front, rear) [A] at constant speed with the plant's default
    split of the wheel force, in proportion to the normal loads, clipped to the amplifier."""
    split = servo_split(dt, slope, speed, 1.0)
    amp = dt.robot.servo_amplifier.max_current_a
    i1, i2 = split.currents_a(split.nominal)
    return ServoCurrents(min(max(i1, -amp), amp), min(max(i2, -amp), amp))


def balancing_share(
    d_free: float,
    gf: float,
    gr: float,
    r1: float,
    r2: float,
    p0f: float,
    p0r: float,
    goal: float,
    split_lo: float,
    split_hi: float,
    a0: float,
    a1: float,
    b0: float,
    b1: float,
    nominal: float,
) -> float:
    """The front share s in [split_lo, split_hi] whose segment ends with T_w1 − T_w2 nearest
    ``goal``: the difference is d_free + gf·(r1·I_f(s)² + p0f) − gr·(r2·I_r(s)² + p0r), a
    quadratic in s (I linear in s); roots in the window, else the better end. Of two roots the
    one nearer the nominal share."""
    qa = gf * r1 * a1 * a1 - gr * r2 * b1 * b1
    qb = 2.0 * (gf * r1 * a0 * a1 - gr * r2 * b0 * b1)
    qc = d_free + gf * (r1 * a0 * a0 + p0f) - gr * (r2 * b0 * b0 + p0r) - goal
    roots: list[float] = []
    if abs(qa) > 1e-15:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = math.sqrt(disc)
            roots = [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)]
    elif abs(qb) > 1e-15:
        roots = [-qc / qb]
    inside = [x for x in roots if split_lo <= x <= split_hi]
    if inside:
        return min(inside, key=lambda x: abs(x - nominal))
    candidates = [split_lo, split_hi]
    if abs(qa) > 1e-15 and split_lo < -qb / (2.0 * qa) < split_hi:
        candidates.append(-qb / (2.0 * qa))
    return min(candidates, key=lambda x: abs((qa * x + qb) * x + qc))
