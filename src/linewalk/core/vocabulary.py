"""The one vocabulary of a run: what happened (:class:`EventKind`) and which limit shaped a
command (:class:`Binding`), shared by the simulator, the supervisor, the robot runtime, the
telemetry schema and the ground station.

Both are ``StrEnum``: each member *is* its string value, so events, alarms and bindings serialise
and compare as the plain text the wire has always carried (schema version 1 is unchanged).

- A simulated run reports events; the robot runtime sends a subset of the same kinds as alarms
  (:data:`ALARM_KINDS`), plus its own (operator stop and resume, rejected commands, dropped
  telemetry, hardware faults, the check before departure).
- A binding is a :class:`Binding`; only :attr:`Binding.BOUND_INFEASIBLE` carries a detail after a
  colon (``bound_infeasible:front_saturated``, one of :class:`InfeasibleReason`), which
  :func:`binding_kind` strips and :func:`bound_infeasible` adds.
"""

from __future__ import annotations

import enum


class EventKind(enum.StrEnum):
    """Everything a run (simulated or on the robot) reports as an event or an alarm."""

    THERMAL_STOP = "thermal_stop"
    THERMAL_RESUME = "thermal_resume"
    #: the supervisor's escalations (control/safety/envelope.py, control/safety/supervisor.py)
    ABOVE_RATING = "above_rating"
    POWERED_BRAKING = "powered_braking"
    CANNOT_PROCEED = "cannot_proceed"
    BATTERY_RESERVE = "battery_reserve"
    #: what the plant did that it should not (the simulator's truth; on the robot, its sensors)
    BRAKING_CAPACITY_SHORTFALL = "braking_capacity_shortfall"
    DRIVE_CAPACITY_SHORTFALL = "drive_capacity_shortfall"
    OVERSPEED = "overspeed"
    WINDING_LIMIT_EXCEEDED = "winding_limit_exceeded"
    ENCODER_LIMIT_EXCEEDED = "encoder_limit_exceeded"
    THERMAL_RUNAWAY = "thermal_runaway"
    BATTERY_FULL = "battery_full"
    BATTERY_EMPTY = "battery_empty"
    STALLED = "stalled"
    TIMEOUT = "timeout"
    MISSION_COMPLETE = "mission_complete"
    #: the look-ahead strategy's plan failed or is too old: the paper's rule brakes meanwhile
    # the observer's adapted housing-to-ambient resistance left its plausible band
    HOUSING_RESISTANCE_OUT_OF_RANGE = "housing_resistance_out_of_range"
    #: the observer's flange innovations are biased: a motor is not its model (the estimate
    #: goes on; not a sensor fault, which the fault monitor flags)
    MODEL_MISMATCH = "model_mismatch"
    PLANNER_FALLBACK = "planner_fallback"
    #: the supervisor's estimate of the brake resistor's temperature nears its limit: more
    #: braking to the front, then powered braking, then a stop to cool (control/safety/resistor_guard.py)
    BRAKE_RESISTOR_HOT = "brake_resistor_hot"
    #: the robot runtime's own
    OPERATOR_STOP = "operator_stop"
    OPERATOR_RESUME = "operator_resume"
    COMMAND_REJECTED = "command_rejected"
    TELEMETRY_DROPPED = "telemetry_dropped"
    HARDWARE_FAULT = "hardware_fault"
    DEPARTURE_CHECK = "departure_check"  # the check before departure: verdict and stretches


#: the kinds a simulated run reports (the runtime's own are not among them)
RUN_EVENT_KINDS: tuple[EventKind, ...] = tuple(EventKind)[
    : tuple(EventKind).index(EventKind.OPERATOR_STOP)
]

#: the alarm kinds the telemetry schema accepts, in the order of its documented table (each
#: alarm carries a position and a reason in words)
ALARM_KINDS: tuple[EventKind, ...] = (
    EventKind.THERMAL_STOP,
    EventKind.THERMAL_RESUME,
    EventKind.BRAKING_CAPACITY_SHORTFALL,
    EventKind.OVERSPEED,
    EventKind.WINDING_LIMIT_EXCEEDED,
    EventKind.BATTERY_EMPTY,
    EventKind.STALLED,
    EventKind.MISSION_COMPLETE,
    EventKind.TIMEOUT,
    EventKind.OPERATOR_STOP,
    EventKind.OPERATOR_RESUME,
    EventKind.COMMAND_REJECTED,
    EventKind.TELEMETRY_DROPPED,
    EventKind.HARDWARE_FAULT,
    EventKind.CANNOT_PROCEED,
    EventKind.BATTERY_RESERVE,
    EventKind.POWERED_BRAKING,
    EventKind.ABOVE_RATING,
    EventKind.DEPARTURE_CHECK,
    EventKind.MODEL_MISMATCH,
    EventKind.BRAKE_RESISTOR_HOT,
)


class Binding(enum.StrEnum):
    """Which limit shaped a command, whichever controller made it: the channel allocation's
    (braking.py), the paper's strategy's, the look-ahead allocator's (control/optimal/), the thermal
    supervisor's, the robot runtime's operator stop and the supervisor's escalations and halts
    (supervisor.py)."""

    NONE = ""
    FRONT_LIMIT = "front_limit"
    FRONT_RATED_CURRENT = "front_rated_current"
    CHARGE_ACCEPTANCE = "charge_acceptance"
    ADHESION_FRONT = "adhesion_front"
    ADHESION_REAR = "adhesion_rear"
    REAR_DUTY_MAX = "rear_duty_max"
    REAR_RATED_CURRENT = "rear_rated_current"
    CAPACITY_SHORTFALL = "capacity_shortfall"
    ACCELERATING = "accelerating"
    TEMPERATURE_DIFFERENCE = "temperature_difference"
    THERMAL_LIMIT_AHEAD = "thermal_limit_ahead"
    SERVO_SPLIT = "servo_split"
    SERVO_OVERLOADED = "servo_overloaded"
    #: the look-ahead plan finds the bound impossible; always sent with a detail
    #: (``bound_infeasible:<InfeasibleReason>``)
    BOUND_INFEASIBLE = "bound_infeasible"
    THERMAL_STOP = "thermal_stop"
    OPERATOR_STOP = "operator_stop"
    ABOVE_RATING = "above_rating"
    POWERED_BRAKING = "powered_braking"
    STOP_BEFORE = "stop_before"
    CANNOT_PROCEED = "cannot_proceed"
    BATTERY_RESERVE = "battery_reserve"
    SERVO_START = "servo_start"
    #: the supervisor's brake-resistor guard reshaped the command (control/safety/resistor_guard.py)
    BRAKE_RESISTOR = "brake_resistor"


class InfeasibleReason(enum.StrEnum):
    """The detail of :attr:`Binding.BOUND_INFEASIBLE`: why the bound cannot be held."""

    FRONT_SATURATED = "front_saturated"
    REAR_SATURATED = "rear_saturated"
    SERVO_SPLIT_LIMITED = "servo_split_limited"


DETAIL_SEPARATOR = ":"


def bound_infeasible(reason: InfeasibleReason) -> str:
    """The binding text ``bound_infeasible:<reason>``."""
    return f"{Binding.BOUND_INFEASIBLE}{DETAIL_SEPARATOR}{reason}"


def binding_kind(text: str) -> Binding:
    """The :class:`Binding` of a binding text, its detail after ':' stripped (ValueError if the
    kind is unknown)."""
    return Binding(text.partition(DETAIL_SEPARATOR)[0])


#: every binding text a command carries (the telemetry schema accepts exactly these), in the
#: order of the documented table: each kind, the one with a detail once per detail
BINDINGS: tuple[str, ...] = tuple(
    text
    for kind in Binding
    for text in (
        (bound_infeasible(r) for r in InfeasibleReason)
        if kind is Binding.BOUND_INFEASIBLE
        else (kind.value,)
    )
)
