"""The supervisor's settings, events and constants, the braking-shortfall test it shares with
the simulator and the words of its envelope's stretches and escalations (which the batch engine
shares) (:mod:`linewalk.control.safety.supervisor`, whose docstring describes what it does)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from linewalk.control.safety.envelope import EnvelopeMap, Means
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.core import event_details
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import EventKind, Measurement, WindingEstimate
from linewalk.core.models.thermal import adiabatic_rise_k, heat_input_w
from linewalk.core.params.safety import SPEED_SLACK_M_PER_S
from linewalk.core.vocabulary import Binding


def braking_short(
    speed: float, speed_prev: float, reference: float, tolerance: float, braking_steps: int
) -> bool:
    """Unpowered braking does not hold the speed: braking for two control steps at least (the
    first step from rest or from servo drive is a transient), more than ``tolerance`` (and
    :data:`SPEED_SLACK_M_PER_S`) above the reference, and not slowing down. The supervisor
    escalates on it and the simulator reports it (``braking_capacity_shortfall``)."""
    return (
        braking_steps >= 2
        and speed > reference * (1.0 + tolerance) + SPEED_SLACK_M_PER_S
        and speed >= speed_prev
    )


#: the strategy's braking command cannot meet its demand within the continuous rating (where
#: the envelope allows more, the supervisor lifts the rating for it)
SHORT_BINDINGS = frozenset({Binding.CAPACITY_SHORTFALL, Binding.ACCELERATING})


class Halt(enum.Enum):
    """Why a supervisor has halted the robot for good (None while it runs)."""

    CANNOT_PROCEED = EventKind.CANNOT_PROCEED.value
    BATTERY_RESERVE = EventKind.BATTERY_RESERVE.value
    #: a sensor the robot cannot do without failed its plausibility check (the robot runtime's
    #: :mod:`linewalk.edge.runtime.plausibility`); its commands carry ``cannot_proceed`` (the wire's
    #: bindings are fixed in schema version 1), the alarm names the fault
    HARDWARE_FAULT = EventKind.HARDWARE_FAULT.value


def halt_binding(halt: Halt) -> str:
    """The binding a halt's commands carry (a :class:`~linewalk.core.vocabulary.Binding` text)."""
    return Binding.CANNOT_PROCEED if halt is Halt.HARDWARE_FAULT else halt.value


#: a halting robot whose speed sensor failed brakes blind in servo mode for this multiple of the
#: time its servo amplifiers' first-order response needs to fall from the last good speed to the
#: clamp's engage threshold, then engages the clamp (2×: margin for a force-limited braking)
BLIND_STOP_FACTOR = 2.0


@dataclass(slots=True)
class Watch:
    furthest_m: float = -math.inf
    running_s: float = 0.0  # running time since the furthest position last advanced
    last_stop_m: float = math.nan  # where the previous thermal stop began
    last_resume_full: bool = False  # did that stop end by the full hysteresis?
    thermal: SafetyState = SafetyState.RUN


def preview_end_m(
    envelope: EnvelopeMap, k: int, position_m: float, speed_m_per_s: float, preview_s: float
) -> float:
    """Where the guard's preview from ``position_m`` (in its segment ``k``) at
    ``speed_m_per_s`` (≥ 0) ends [m]."""
    return position_m + max(speed_m_per_s, envelope.reference_at(k)[0]) * preview_s


def preview_worst(
    envelope: EnvelopeMap,
    k: int,
    position_m: float,
    speed_m_per_s: float,
    preview_s: float,
    winding_c: float | None = None,
) -> tuple[Means, int]:
    """The worst means of the envelope over the guard's preview from ``position_m`` (in its
    segment ``k``) at ``speed_m_per_s`` (≥ 0), and the segment where it is; ``winding_c``:
    the bound on the windings [°C] (None: the means the map records)."""
    ahead = preview_end_m(envelope, k, position_m, speed_m_per_s, preview_s)
    return envelope.worst(position_m, ahead, winding_c)


def preview_heating_k(
    dt: Drivetrain, ambient_c: float, top_speed_m_per_s: float, horizon_s: float
) -> float:
    """The most either winding can heat over ``horizon_s`` [K]: adiabatic, at the largest
    current a channel carries up to ``top_speed_m_per_s`` (the top of the working speed band:
    beyond it the supervisor brakes powered, unplanned) — the servo amplifiers', the
    converter's, or the rear chopper's peak with the winding at the ambient — the copper at its
    limit, plus the motor's no-load loss at that speed."""
    robot = dt.robot
    omega = dt.motor_speed_per_speed_rad_per_m * top_speed_m_per_s
    rise = 0.0
    for unit in (dt.front, dt.rear):
        peak = (
            unit.torque_constant_n_m_per_a
            * omega
            / (unit.resistance_ohm(ambient_c) + robot.brake_chopper.resistance_ohm)
        )
        current = max(
            robot.servo_amplifier.max_current_a, robot.regen_converter.max_input_current_a, peak
        )
        heat = heat_input_w(
            unit.resistance_ohm(unit.max_winding_temperature_c),
            current * current,
            unit.friction_torque_n_m * omega,
        )
        rise = max(rise, adiabatic_rise_k(heat, horizon_s, unit.thermal.winding_capacity_j_per_k))
    return rise


def winding_bound_c(
    estimate: WindingEstimate, measurement: Measurement, margin_k: float, heating_k: float
) -> float:
    """The bound on both windings the guard picks its means for [°C]: the hotter estimate plus
    ``margin_k`` and the preview's ``heating_k``, never below what the robot measures (its
    flanges, and the winding thermometer's readings); NaN where the estimate is not a number
    (the envelope then takes the limit)."""
    est = max(estimate.winding_front_c, estimate.winding_rear_c)
    if not math.isfinite(est) or not math.isfinite(
        min(estimate.winding_front_c, estimate.winding_rear_c)
    ):
        return math.nan
    bound = est + margin_k + heating_k
    for reading in (
        measurement.flange_temperature_front_c,
        measurement.flange_temperature_rear_c,
        measurement.winding_reading_front_c,
        measurement.winding_reading_rear_c,
    ):
        if math.isfinite(reading):
            bound = max(bound, reading + heating_k)
    return bound


def stretch_reason(envelope: EnvelopeMap, k: int, means: Means | None = None) -> str:
    """The envelope's stretch of ``means`` (None: the means the map records there) that holds
    segment ``k``, in words ("" if none)."""
    for stretch in envelope.stretches(Means(int(envelope.means[k])) if means is None else means):
        if stretch.start_m <= float(envelope.start_m[k]) < stretch.end_m:
            return event_details.stretch(stretch.start_m, stretch.end_m, stretch.reason)
    return ""


def escalation_detail(
    envelope: EnvelopeMap,
    unplanned: bool,
    speed_m_per_s: float,
    k: int,
    winding_c: float | None = None,
) -> str:
    """The detail of an escalation's event: unplanned (the speed against segment ``k``'s
    reference), or the stretch it was planned for (the segment ``k`` of the worst means, with
    the windings at most ``winding_c`` [°C]; None: the means the map records)."""
    if unplanned:
        return event_details.unplanned_braking(speed_m_per_s, float(envelope.speed_m_per_s[k]))
    if winding_c is None:
        return stretch_reason(envelope, k)
    bounds = np.full(len(envelope.start_m), winding_c)
    return stretch_reason(envelope.scheduled(bounds), k)
