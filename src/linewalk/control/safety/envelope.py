"""The speed envelope: which means of braking or driving each stretch of the route needs.

The robot must never run away and must hold its inspection speed. On every segment of the
route (at most ``segment_m`` long, ending at every tower) the map compares the force the
segment needs at its reference speed with what each means can give, and records the mildest
means that holds it:

0. ``NOMINAL``: the strategy's own unpowered braking (front regeneration, rear chopper) within
   the motors' continuous (derated) ratings, or servo drive within the amplifiers' current;
1. ``ABOVE_RATING``: unpowered braking beyond the continuous rating, up to the channels' own
   limits (converter current, eq. 13, full chopper duty). The continuous rating is a
   steady-state figure; the limits that matter are the winding and encoder temperatures, which
   the stop-and-cool supervisor guards;
2. ``POWERED_BRAKING``: the servo amplifiers brake in speed control (four-quadrant: they brake
   at any speed, at low speed by driving current against the back-EMF, paid from the battery);
3. ``BEYOND``: nothing the robot has holds this stretch — a descent steeper than the
   amplifiers' current (or the wheels' adhesion) can hold, or a climb beyond them. The robot
   must stop before it.

Capacities are evaluated where they are smallest, so that the map holds whatever the robot's
state: unpowered braking beyond the rating at ``1 + speed_tolerance`` times the reference
speed (the robot is declared short of braking only above that; this capacity grows with
speed, so the robot settles below it); within the rating, where capacity is not monotone,
the smallest margin over the speed band and winding temperatures from ambient to the
maximum; the servo means with the windings at their maximum and a margin ``servo_margin`` of
their force kept in reserve for model error; a driving segment's load where the drives have
the least margin, with both wheels' contact slopes (:func:`_load_positions`).

Unpowered braking beyond the rating is temperature-scheduled: the means recorded are those at
the windings' maximum (R(T) highest, the EMF-limited currents lowest), and each segment records
the winding temperature from which unpowered braking no longer holds it (``powered_from_c``);
the supervisor picks the means for its bound on the windings
(:meth:`~linewalk.control.safety.envelope_map.EnvelopeMap.means_at`), and its run's map
(:meth:`~linewalk.control.safety.envelope_map.EnvelopeMap.scheduled`) is what the check before
departure (:mod:`linewalk.running.planning.check`) lists: one map, so the two agree by
construction. docs/safety.md has the figures.
"""

from __future__ import annotations

import itertools
import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from linewalk.control.braking import BrakingModel, brake_threshold_n
from linewalk.control.safety.envelope_map import MEANS_NAMES as MEANS_NAMES
from linewalk.control.safety.envelope_map import EnvelopeMap, Means
from linewalk.control.safety.envelope_map import Stretch as Stretch
from linewalk.control.servo_split import servo_currents_a
from linewalk.core.drivetrain import Drivetrain, MotorUnit
from linewalk.core.line.section import LineSection
from linewalk.core.models.battery import open_circuit_voltage_v
from linewalk.core.models.channels import servo_drive_current_limit_a
from linewalk.core.models.gearhead import wheel_torque_n_m
from linewalk.core.models.robot import adhesion_limit_n, normal_loads_n

#: segment length of the supervisor's envelope [m] (the allocator's route uses the same by default)
ENVELOPE_SEGMENT_M = 10.0
#: the stop before a stretch the robot cannot pass plans with this share of the deceleration
#: the model says servo braking gives there (the rest is margin for model error)
STOP_DECELERATION_SHARE = 0.5
#: a driving segment's load is evaluated at this many points evenly over it, and at
#: STRADDLE_SAMPLES over each stretch of it where the wheelbase straddles a tower
#: (:func:`_load_positions`)
LOAD_SAMPLES = 5
STRADDLE_SAMPLES = 9
#: bisection steps for the winding temperature from which unpowered braking no longer holds a
#: segment (ambient to the limit: 2⁻¹⁴ of that range, < 0.01 K)
SCHEDULE_BISECTIONS = 14


def servo_force_n(unit: MotorUnit, dt: Drivetrain, current_a: float, braking: bool) -> float:
    """Wheel force [N] of one servo drive at ``current_a``: braking (the motor's friction
    helps, the gear loss adds, eq. 13/14 note) or driving (both subtract)."""
    g = dt.gearhead
    if braking:
        shaft = -(unit.torque_constant_n_m_per_a * current_a + unit.friction_torque_n_m)
    else:
        shaft = max(unit.torque_constant_n_m_per_a * current_a - unit.friction_torque_n_m, 0.0)
    return (
        abs(wheel_torque_n_m(shaft, g.ratio, g.efficiency, g.back_driving_efficiency))
        / dt.robot.wheel_radius_m
    )


def adhesion_limits_n(
    dt: Drivetrain,
    slope: float,
    wheel_force_n: float,
    mu: float,
    wheel_slopes: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """The most tangential force each wheel can pass to the wire, μ·N (front, rear) [N], with
    the normal loads shifted by the total wheel force ``wheel_force_n`` (> 0 driving);
    ``wheel_slopes``: each wheel's contact slope (front, rear) [rad] (None: both on ``slope``)."""
    nf, nr = _normal_loads(dt, slope, wheel_force_n, wheel_slopes)
    return adhesion_limit_n(mu, nf), adhesion_limit_n(mu, nr)


def _normal_loads(
    dt: Drivetrain, slope: float, force_n: float, wheel_slopes: tuple[float, float] | None
) -> tuple[float, float]:
    """The wheels' normal loads [N] as the plant computes them (each wheel on its own contact
    slope where ``wheel_slopes`` is given)."""
    robot = dt.robot
    front, rear = (slope, None) if wheel_slopes is None else wheel_slopes
    return normal_loads_n(
        robot.mass_kg,
        front,
        force_n,
        robot.wheelbase_m,
        robot.centre_of_mass_below_wire_m,
        rear,
    )


def _servo_capacity_n(
    dt: Drivetrain,
    slope: float,
    need_n: float,
    braking: bool,
    mu: float,
    speed: float,
    winding_c: float,
    bus_v: float,
    wheel_slopes: tuple[float, float] | None = None,
) -> float:
    """Both servo drives' force [N] with the amplifiers' default split (in proportion to the
    normal loads, each wheel on its contact slope ``wheel_slopes`` where given, as the plant
    splits) until the first reaches its current (and, driving, the bus voltage less the
    back-EMF) or its wheel's adhesion."""
    amp = dt.robot.servo_amplifier.max_current_a
    force = -need_n if braking else need_n
    grips = adhesion_limits_n(dt, slope, force, mu, wheel_slopes)
    nf, nr = _normal_loads(dt, slope, force, wheel_slopes)
    shares = (nf / (nf + nr), nr / (nf + nr))
    total = math.inf
    for unit, grip, share in zip((dt.front, dt.rear), grips, shares, strict=True):
        current = amp
        if not braking:
            emf = unit.torque_constant_n_m_per_a * dt.motor_speed_per_speed_rad_per_m * speed
            current = servo_drive_current_limit_a(bus_v, emf, unit.resistance_ohm(winding_c), amp)
        # the amplifiers' own split follows the normal loads: the more loaded drive saturates
        # first and the other does not take over (a strategy's commanded split may do better)
        total = min(total, min(servo_force_n(unit, dt, current, braking), grip) / max(share, 1e-9))
    return total


def _return_power_w(model: BrakingModel, slope: float) -> tuple[float, float]:
    """(battery power [W], speed [m/s]) to run a segment of ``slope`` backwards: driven at the
    servo speed where the reverse climbs, braked unpowered (the auxiliaries only) elsewhere."""
    dt = model.dt
    robot = dt.robot
    back = -slope
    speed = model.reference_speed_m_per_s(back)
    power = robot.auxiliary_power_w
    if model.required_force_n(back, speed) > 0.0:
        omega = dt.motor_speed_per_speed_rad_per_m * speed
        hot = max(dt.front.max_winding_temperature_c, dt.rear.max_winding_temperature_c)
        for unit, current in zip(
            (dt.front, dt.rear), servo_currents_a(dt, back, speed), strict=True
        ):
            current = max(current, 0.0)
            electrical = (
                unit.torque_constant_n_m_per_a * omega * current
                + unit.resistance_ohm(hot) * current * current
            )
            power += electrical / robot.servo_amplifier.efficiency
    return power, speed


def _load_positions(
    edges: tuple[float, float], jumps: list[float], towers: list[float], half_m: float
) -> list[float]:
    """Where a driving segment's load is evaluated [m]: :data:`LOAD_SAMPLES` points evenly over
    it (its ends a hair inside, so that a tower edge is the segment's own span), both sides of
    every slope jump inside it (``jumps``, sorted: a wheel crossing a tower on a loaded line)
    and :data:`STRADDLE_SAMPLES` points over every stretch of it where the wheelbase
    (``half_m`` either side of the reference point) straddles one of the ``towers``."""
    start_m, end_m = edges
    inset = 1e-6 * max(end_m - start_m, 1.0)
    a, b = start_m + inset, end_m - inset
    out = np.linspace(a, b, LOAD_SAMPLES).tolist()
    for x in jumps[bisect_left(jumps, a - 1e-6) : bisect_right(jumps, b + 1e-6)]:
        out.extend(y for y in (x - 1e-6, x + 1e-6) if a <= y <= b)
    if half_m > 0.0:
        for t in towers[bisect_left(towers, a - half_m) : bisect_right(towers, b + half_m)]:
            lo, hi = max(t - half_m, a), min(t + half_m, b)
            if lo < hi:
                out.extend(np.linspace(lo, hi, STRADDLE_SAMPLES).tolist())
    return out


@dataclass(frozen=True)
class _Capacities:
    """What every segment's capacities are evaluated with: the controller's model and its
    unrated twin, the hottest winding, the bus at the reserve, the adhesion coefficient, the
    speed band and the winding grid."""

    model: BrakingModel
    unrated: BrakingModel
    hot_c: float
    bus_low_v: float
    mu: float
    speed_tolerance: float
    brake_servo_max_n: float

    @classmethod
    def of(cls, model: BrakingModel, mu: float, speed_tolerance: float) -> _Capacities:
        dt = model.dt
        robot = dt.robot
        unrated = BrakingModel(
            dt, model.ambient_c, model.speed_time_constant_s, continuous_rating=False
        )
        hot = max(dt.front.max_winding_temperature_c, dt.rear.max_winding_temperature_c)
        b = robot.battery
        bus_low = open_circuit_voltage_v(
            b.min_state_of_charge, b.cells_in_series, b.cell_voltage_empty_v, b.cell_voltage_full_v
        )
        brake_servo_max = sum(
            servo_force_n(u, dt, robot.servo_amplifier.max_current_a, True)
            for u in (dt.front, dt.rear)
        )
        return cls(model, unrated, hot, bus_low, mu, speed_tolerance, brake_servo_max)

    def braking(self, slope: float, ref: float) -> tuple[float, ...]:
        """(need, nominal, unpowered, servo, decel) on a descent the strategies brake on, at
        the reference speed ``ref``.

        Within the rating the capacity is not monotone: where the rated RMS current caps the
        rear, a faster or cooler motor brakes less (a higher peak current leaves it a shorter
        duty); the strategy must hold at every speed of the band and every winding temperature,
        so the smallest margin over a grid of both counts."""
        model, dt, tol = self.model, self.model.dt, self.speed_tolerance
        v = ref * (1.0 + tol)
        need = -model.required_force_n(slope, v)
        grip = sum(adhesion_limits_n(dt, slope, -need, self.mu))
        ambient = model.ambient_c
        winding_grid = (ambient, 0.5 * (ambient + self.hot_c), self.hot_c)
        nominal = (
            min(
                model.capacity_n(ref * (1.0 + f * tol), t)
                + model.required_force_n(slope, ref * (1.0 + f * tol))
                for f in (0.0, 0.5, 1.0)
                for t in winding_grid
            )
            + need
        )
        nominal = min(nominal, grip)
        unpowered = min(self.unrated.capacity_n(v, self.hot_c), grip)
        servo = _servo_capacity_n(dt, slope, need, True, self.mu, v, self.hot_c, self.bus_low_v)
        held = -model.required_force_n(slope, ref)
        decel = max(servo - held, 0.0) / dt.effective_mass_kg
        powered_from = math.inf if need <= unpowered else self.powered_from_c(need, v, grip)
        return need, nominal, unpowered, servo, decel, powered_from

    def powered_from_c(self, need_n: float, speed: float, grip_n: float) -> float:
        """The lowest winding temperature [°C] (both windings) from which unpowered braking
        beyond the rating no longer gives ``need_n`` at ``speed`` (R(T) rises with the winding
        temperature, so the EMF-limited currents and the capacity fall): bisected between the
        ambient and the limit to :data:`SCHEDULE_BISECTIONS` steps, rounded down (below the
        value returned, unpowered braking holds). −inf: it does not hold even at the ambient
        (or the wheels' adhesion is short)."""

        def holds(winding_c: float) -> bool:
            return min(self.unrated.capacity_n(speed, winding_c), grip_n) >= need_n

        lo, hi = min(self.model.ambient_c, self.hot_c), self.hot_c
        if not holds(lo):
            return -math.inf
        for _ in range(SCHEDULE_BISECTIONS):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if holds(mid) else (lo, mid)
        return lo

    def driving(
        self, line: LineSection, positions_m: list[float], ref: float
    ) -> tuple[tuple[float, ...], float]:
        """((need, nominal, unpowered, servo, decel, powered_from), slope) in servo drive (a
        climb, a flat, or a descent too gentle to brake on) where the load leaves the drives
        the least margin among ``positions_m``: the robot's slope there (the force along the
        wire), each wheel's contact slope for the split between the drives and their grip, as
        the plant computes them. To stop, the drives brake and gravity and rolling help on a
        climb."""
        dt = self.model.dt
        worst = (math.inf, 0.0, 0.0, 0.0)  # (margin, need, servo, slope)
        for x in positions_m:
            slope = line.geometry_at(x)[2]
            need = self.model.required_force_n(slope, ref)
            servo = _servo_capacity_n(
                dt,
                slope,
                abs(need),
                need < 0.0,
                self.mu,
                ref,
                self.hot_c,
                self.bus_low_v,
                line.wheel_slopes_at(x),
            )
            if servo - abs(need) < worst[0]:
                worst = (servo - abs(need), need, servo, slope)
        _, need, servo, slope = worst
        decel = max(self.brake_servo_max_n + need, 0.0) / dt.effective_mass_kg
        return (abs(need), servo, servo, servo, decel, math.inf), slope


def _means(
    need: float, nominal: float, unpowered: float, servo: float, braking: bool, servo_margin: float
) -> int:
    """The mildest means that holds a segment. The margin is for a descent, where too little
    braking runs away; a climb the drives only just make stalls at worst (the supervisor's
    watchdog)."""
    if need > servo * (1.0 - servo_margin if braking else 1.0):
        return Means.BEYOND
    if braking and need > unpowered:
        return Means.POWERED_BRAKING
    if braking and need > nominal:
        return Means.ABOVE_RATING
    return Means.NOMINAL


def _approach(means: np.ndarray, decel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """From the end: each segment's next BEYOND segment and the least deceleration to it."""
    n = len(means)
    nxt = np.full(n, n, dtype=int)
    approach = np.full(n, np.inf)
    for k in range(n - 2, -1, -1):
        if means[k] == Means.BEYOND:
            nxt[k] = k
        elif means[k + 1] == Means.BEYOND:
            nxt[k], approach[k] = k + 1, decel[k]
        else:
            nxt[k], approach[k] = nxt[k + 1], min(decel[k], approach[k + 1])
    if means[n - 1] == Means.BEYOND:
        nxt[n - 1] = n - 1
    return nxt, approach


def build_envelope(
    line: LineSection,
    model: BrakingModel,
    *,
    speed_tolerance: float,
    servo_margin: float,
    adhesion_coefficient: float,
    segment_m: float = 10.0,
    descent_speed_m_per_s: np.ndarray | None = None,
) -> EnvelopeMap:
    """The map for ``line`` with the controller's model (its ambient's continuous ratings).

    ``descent_speed_m_per_s``: the strategy's reference speed per segment of
    :func:`segment_edges_m` on descents (the optimal strategy may descend faster than the
    robot's descent speed); None: the robot's descent speed. A descent's need is taken at the
    segment's middle (the speed band covers the rest of the segment, and the supervisor's
    unplanned escalation what a model error leaves), a driving segment's where the load leaves
    the drives the least margin (:func:`_load_positions`). The means recorded are those at the
    windings' limit; ``powered_from_c`` says from which winding temperature a segment needs
    powered braking (:meth:`EnvelopeMap.means_at`)."""
    edges = segment_edges_m(line, segment_m)
    n = len(edges) - 1
    prof = line.profile(0.5 * (edges[:-1] + edges[1:]))
    slopes = np.asarray(prof.slope_angle_rad, dtype=float)
    threshold = brake_threshold_n(model)
    caps = _Capacities.of(model, adhesion_coefficient, speed_tolerance)
    where = (
        sorted(line.slope_jumps_m),
        list(line.tower_arc_positions_m),
        0.5 * model.dt.robot.wheelbase_m,
    )
    names = ("need", "nominal", "unpowered", "servo", "decel", "powered_from")
    out = {name: np.zeros(n) for name in (*names, "speed", "back", "slope")}
    braking = np.zeros(n, dtype=bool)
    means, cool = np.zeros(n, dtype=int), np.zeros(n, dtype=int)
    for k, mid in enumerate(slopes.tolist()):
        ref = model.reference_speed_m_per_s(mid)
        braking[k] = -model.required_force_n(mid, ref) > threshold  # the strategies brake here
        if braking[k]:
            slope = mid
            if descent_speed_m_per_s is not None:
                ref = max(float(descent_speed_m_per_s[k]), ref)
            values = caps.braking(slope, ref)
        else:
            segment = (float(edges[k]), float(edges[k + 1]))
            values, slope = caps.driving(line, _load_positions(segment, *where), ref)
        for name, value in zip(names, values, strict=True):
            out[name][k] = value
        out["speed"][k], out["slope"][k] = ref, slope
        need, nominal, unpowered, servo = values[:4]
        means[k] = _means(need, nominal, unpowered, servo, bool(braking[k]), servo_margin)
        cool[k] = _means(need, nominal, math.inf, servo, bool(braking[k]), servo_margin)
        power, v_back = _return_power_w(model, slope)
        out["back"][k] = power * (edges[k + 1] - edges[k]) / v_back
    spans = np.asarray(prof.span_index, dtype=int)
    back = out["back"]
    for k in range(1, n):  # cumulative from each span's first tower
        if spans[k] == spans[k - 1]:
            back[k] += back[k - 1]
    return _map(edges, spans, out, braking, means, cool)


def _map(
    edges: np.ndarray,
    spans: np.ndarray,
    out: dict[str, np.ndarray],
    braking: np.ndarray,
    means: np.ndarray,
    cool: np.ndarray,
) -> EnvelopeMap:
    """The map of :func:`build_envelope`'s per-segment values (at the windings' limit)."""
    # the stop before a BEYOND segment plans with half of the deceleration the model gives
    decel = STOP_DECELERATION_SHARE * out["decel"]
    nxt, approach = _approach(means, decel)
    return EnvelopeMap(
        start_m=edges[:-1],
        end_m=edges[1:],
        span_index=spans,
        slope_angle_rad=out["slope"],
        speed_m_per_s=out["speed"],
        braking=braking,
        need_n=out["need"],
        nominal_n=out["nominal"],
        unpowered_n=out["unpowered"],
        servo_n=out["servo"],
        means=means,
        stop_deceleration_m_per_s2=decel,
        return_energy_j=out["back"],
        next_beyond_index=nxt,
        approach_deceleration_m_per_s2=approach,
        limit_means=means.copy(),
        powered_from_c=out["powered_from"],
        unpowered_means=cool,
        winding_bound_c=np.full(len(means), np.nan),
    )


def supervisor_envelope(
    line: LineSection,
    model: BrakingModel,
    params: Any,
    adhesion_coefficient: float,
    descent_speed_at: Callable[[float], float] | None = None,
) -> EnvelopeMap:
    """The envelope the supervisor uses (``params``: its SupervisorParams), on segments of
    :data:`ENVELOPE_SEGMENT_M`; ``descent_speed_at(position_m)``: the strategy's descent speed
    (None: the robot's)."""
    speeds = None
    if descent_speed_at is not None:
        edges = segment_edges_m(line, ENVELOPE_SEGMENT_M)
        speeds = np.array([descent_speed_at(x) for x in 0.5 * (edges[:-1] + edges[1:])])
    return build_envelope(
        line,
        model,
        speed_tolerance=params.speed_tolerance,
        servo_margin=params.servo_margin,
        adhesion_coefficient=adhesion_coefficient,
        segment_m=ENVELOPE_SEGMENT_M,
        descent_speed_m_per_s=speeds,
    )


def segment_edges_m(line: LineSection, segment_m: float) -> np.ndarray:
    """Segment edges along ``line`` [m]: each span cut into equal segments of at most
    ``segment_m``, so that a tower (where the wire's slope jumps) is always an edge."""
    towers = list(line.tower_arc_positions_m)
    pieces = [
        np.linspace(a, b, max(math.ceil((b - a) / segment_m - 1e-9), 1) + 1)[:-1]
        for a, b in itertools.pairwise(towers)
    ]
    return np.concatenate([*pieces, [line.total_arc_length_m]])
