"""One vocabulary for events, alarms and bindings: its members are the wire's text, unchanged."""

from __future__ import annotations

import json

import pytest

from linewalk.core import interface
from linewalk.core.interface import Command, Mode
from linewalk.core.vocabulary import (
    ALARM_KINDS,
    BINDINGS,
    RUN_EVENT_KINDS,
    Binding,
    EventKind,
    InfeasibleReason,
    binding_kind,
    bound_infeasible,
)
from linewalk.edge.telemetry import schema
from linewalk.running.sim.result import EVENT_KINDS

#: the wire's choices of schema version 1 as they were written out before the vocabulary (the
#: ground station must keep accepting every one of them)
WIRE_ALARMS_V1 = (
    "thermal_stop",
    "thermal_resume",
    "braking_capacity_shortfall",
    "overspeed",
    "winding_limit_exceeded",
    "battery_empty",
    "stalled",
    "mission_complete",
    "timeout",
    "operator_stop",
    "operator_resume",
    "command_rejected",
    "telemetry_dropped",
    "hardware_fault",
    "cannot_proceed",
    "battery_reserve",
    "powered_braking",
    "above_rating",
    "departure_check",
    "model_mismatch",  # issue 22: appended (the robot is not its model)
    "brake_resistor_hot",  # issue 24 item 5: appended (the supervisor's resistor guard)
)
WIRE_BINDINGS_V1 = (
    "",
    "front_limit",
    "front_rated_current",
    "charge_acceptance",
    "adhesion_front",
    "adhesion_rear",
    "rear_duty_max",
    "rear_rated_current",
    "capacity_shortfall",
    "accelerating",
    "temperature_difference",
    "thermal_limit_ahead",
    "servo_split",
    "servo_overloaded",
    "bound_infeasible:front_saturated",
    "bound_infeasible:rear_saturated",
    "bound_infeasible:servo_split_limited",
    "thermal_stop",
    "operator_stop",
    "above_rating",
    "powered_braking",
    "stop_before",
    "cannot_proceed",
    "battery_reserve",
    "servo_start",
    "brake_resistor",  # issue 24 item 5: appended (the supervisor's resistor guard)
)


def test_the_wire_text_is_unchanged() -> None:
    assert schema.SCHEMA_VERSION == 1
    assert schema.ALARMS == WIRE_ALARMS_V1
    assert BINDINGS == WIRE_BINDINGS_V1
    assert schema.FIELDS["telemetry"]["binding"].choices == WIRE_BINDINGS_V1
    assert schema.FIELDS["alarm"]["alarm"].choices == WIRE_ALARMS_V1


def test_one_definition_re_exported() -> None:
    assert interface.EventKind is EventKind and interface.Binding is Binding
    assert interface.BINDINGS is BINDINGS
    assert schema.AlarmKind is EventKind
    assert EVENT_KINDS == RUN_EVENT_KINDS
    assert set(ALARM_KINDS) <= set(EventKind)
    # the runtime's own kinds are alarms, not something a simulated run reports
    assert EventKind.OPERATOR_STOP in ALARM_KINDS and EventKind.OPERATOR_STOP not in EVENT_KINDS


def test_members_are_their_text() -> None:
    assert (
        EventKind.THERMAL_STOP == "thermal_stop" and f"{EventKind.THERMAL_STOP}" == "thermal_stop"
    )
    assert (
        json.dumps({"binding": Binding.CAPACITY_SHORTFALL}) == '{"binding": "capacity_shortfall"}'
    )
    assert Command(Mode.HOLD).binding == "" and Command(Mode.HOLD).binding is Binding.NONE


def test_binding_details() -> None:
    text = bound_infeasible(InfeasibleReason.FRONT_SATURATED)
    assert text == "bound_infeasible:front_saturated"
    assert binding_kind(text) is Binding.BOUND_INFEASIBLE
    assert binding_kind("servo_split") is Binding.SERVO_SPLIT
    assert binding_kind("") is Binding.NONE
    with pytest.raises(ValueError):
        binding_kind("front_limt")
    # every text on the wire has a kind; only the infeasible bound carries a detail
    for text in BINDINGS:
        kind = binding_kind(text)
        assert (text == kind.value) != (kind is Binding.BOUND_INFEASIBLE)
