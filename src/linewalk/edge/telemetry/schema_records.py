"""Telemetry schema version 1: the records' vocabularies and fields, what a telemetry, alarm or
command_result record carries (:mod:`linewalk.edge.telemetry.schema`, the one mapping table of the
MQTT interface, re-exports them)."""

from __future__ import annotations

from linewalk.core.vocabulary import ALARM_KINDS, BINDINGS, EventKind
from linewalk.edge.telemetry.fields import FieldSpec, _f, _i, _s

MODES = ("brake", "servo", "hold")
SAFETY_STATES = ("run", "stopping", "holding", "operator_stop")


#: the alarm kinds are the run's event vocabulary (linewalk.core.vocabulary.EventKind); the former
#: name stays for the runtime's and the ground's imports
AlarmKind = EventKind
ALARMS = tuple(kind.value for kind in ALARM_KINDS)
COMMANDS = ("stop", "resume", "set_temperature_difference_limit")
RECORD_KINDS = ("telemetry", "alarm", "command_result")


_T_LO, _T_HI = -60.0, 400.0  # plausible absolute temperatures [°C]
_WALL_LO, _WALL_HI = 1.0e9, 1.0e10  # 2001 .. 2286 [s since the Unix epoch]

COMMON_RECORD_FIELDS: dict[str, FieldSpec] = {
    "sequence": _i("record number within the boot, from 0", 0, 2**62),
    "kind": _s("record kind", RECORD_KINDS),
    "time_s": _f("robot's mission time", 0.0, 1.0e8),
    "wall_time_unix_s": _f("robot's wall clock when the record was made", _WALL_LO, _WALL_HI),
}

#: kind -> field -> spec (beyond :data:`COMMON_RECORD_FIELDS`). The one mapping of the schema.
FIELDS: dict[str, dict[str, FieldSpec]] = {
    "telemetry": {
        "position_m": _f("arc length along the wire from the first tower", 0.0, 1.0e6),
        "horizontal_chainage_m": _f("horizontal distance from the first tower", 0.0, 1.0e6),
        "elevation_m": _f("elevation of the robot on the wire", -1.0e4, 1.0e4),
        "span_index": _i("span the robot is in, from 0", 0, 10_000),
        "speed_m_per_s": _f("wheel-encoder speed", -20.0, 20.0),
        "mode": _s("drive mode commanded", MODES),
        "safety": _s("safety state (operator_stop: held by a ground command)", SAFETY_STATES),
        "binding": _s("which limit shaped the command (empty if none)", BINDINGS),
        "front_share": _f(
            "λ, front braking force / total (null outside brake mode)", 0.0, 1.0, nullable=True
        ),
        "rear_duty": _f("u, rear chopper duty", 0.0, 1.0),
        # optional within version 1 (robots from before it do not send it)
        "servo_front_share": FieldSpec(
            float,
            "front share of the driving force in servo mode "
            "(null: the amplifiers' own normal-load split, and "
            "outside servo mode; optional)",
            0.0,
            1.0,
            nullable=True,
            required=False,
        ),
        "armature_current_front_a": _f("front motor mean current magnitude", 0.0, 100.0),
        "armature_current_rear_a": _f("rear motor mean current magnitude", 0.0, 100.0),
        "estimated_winding_temperature_front_c": _f(
            "estimated front winding temperature", _T_LO, _T_HI, nullable=True
        ),
        "estimated_winding_temperature_rear_c": _f(
            "estimated rear winding temperature", _T_LO, _T_HI, nullable=True
        ),
        "measured_flange_temperature_front_c": _f(
            "front flange sensor (null before a sample)", _T_LO, _T_HI, nullable=True
        ),
        "measured_flange_temperature_rear_c": _f(
            "rear flange sensor (null before a sample)", _T_LO, _T_HI, nullable=True
        ),
        # optional within version 1: sent only in the record after a reading was taken
        **{
            f"measured_winding_temperature_{motor}_c": FieldSpec(
                float,
                f"{motor} winding thermometer reading taken since the previous record "
                "(absent: none; optional)",
                _T_LO,
                _T_HI,
                nullable=True,
                required=False,
            )
            for motor in ("front", "rear")
        },
        "winding_temperature_difference_k": _f(
            "ΔT, estimated front − rear winding", -400.0, 400.0, nullable=True
        ),
        "winding_stop_c": _f("winding temperature at which the robot stops", _T_LO, _T_HI),
        "flange_stop_c": _f("flange temperature at which the robot stops", _T_LO, _T_HI),
        "temperature_difference_limit_k": _f(
            "ΔT_max of the paper strategy (null if none)", 0.0, 100.0, nullable=True
        ),
        "state_of_charge": _f("battery state of charge", 0.0, 1.0),
        "battery_voltage_v": _f("battery terminal voltage", 0.0, 200.0, nullable=True),
        "dropped_record_count": _i("telemetry records the outbox dropped in this boot", 0, 2**62),
    },
    "alarm": {
        "alarm": _s("what happened", ALARMS),
        "reason": _s("why, in words"),
        "position_m": _f("where", 0.0, 1.0e6, nullable=True),
    },
    "command_result": {
        "command": _s("the command's name", (*COMMANDS, "unknown")),
        "counter": _i("the command's counter (-1 if unreadable)", -1, 2**62),
        "accepted": FieldSpec(bool, "whether the robot applied it"),
        "reason": _s("why it was rejected (empty if accepted)"),
    },
}
