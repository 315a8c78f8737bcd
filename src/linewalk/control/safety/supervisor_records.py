"""The supervisor's settings, events and constants, the braking-shortfall test it shares with
the simulator and the words of its envelope's stretches and escalations (which the batch engine
shares) (:mod:`linewalk.control.safety.supervisor`, whose docstring describes what it does)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from linewalk.control.safety.envelope import EnvelopeMap, Means
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.core import event_details
from linewalk.core.interface import EventKind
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


def preview_worst(
    envelope: EnvelopeMap, k: int, position_m: float, speed_m_per_s: float, preview_s: float
) -> tuple[Means, int]:
    """The worst means of the envelope over the guard's preview from ``position_m`` (in its
    segment ``k``) at ``speed_m_per_s`` (≥ 0), and the segment where it is."""
    ahead = position_m + max(speed_m_per_s, envelope.reference_at(k)[0]) * preview_s
    return envelope.worst(position_m, ahead)


def stretch_reason(envelope: EnvelopeMap, k: int) -> str:
    """The envelope's stretch that holds segment ``k``, in words ("" if none)."""
    for stretch in envelope.stretches(Means(int(envelope.means[k]))):
        if stretch.start_m <= float(envelope.start_m[k]) < stretch.end_m:
            return event_details.stretch(stretch.start_m, stretch.end_m, stretch.reason)
    return ""


def escalation_detail(envelope: EnvelopeMap, unplanned: bool, speed_m_per_s: float, k: int) -> str:
    """The detail of an escalation's event: unplanned (the speed against segment ``k``'s
    reference), or the stretch it was planned for (the segment ``k`` of the worst means)."""
    if unplanned:
        return event_details.unplanned_braking(speed_m_per_s, float(envelope.speed_m_per_s[k]))
    return stretch_reason(envelope, k)
