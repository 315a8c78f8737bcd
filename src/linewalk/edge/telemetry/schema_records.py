"""Telemetry schema version 1: the records' vocabularies and fields, what a telemetry, alarm or
command_result record carries (:mod:`linewalk.edge.telemetry.schema`, the one mapping table of the
MQTT interface, re-exports them)."""

from __future__ import annotations

from linewalk.core.vocabulary import ALARM_KINDS, BINDINGS, EventKind
from linewalk.edge.telemetry.fields import FieldSpec, float_field, int_field, text_field

MODES = ("brake", "servo", "hold")
SAFETY_STATES = ("run", "stopping", "holding", "operator_stop")


#: the alarm kinds are the run's event vocabulary (linewalk.core.vocabulary.EventKind); the former
#: name stays for the runtime's and the ground's imports
AlarmKind = EventKind
ALARMS = tuple(kind.value for kind in ALARM_KINDS)
COMMANDS = ("stop", "resume", "set_temperature_difference_limit")
RECORD_KINDS = ("telemetry", "alarm", "command_result")


_T_LO, _T_HI = -60.0, 400.0  # plausible absolute temperatures [°C]
WALL_MIN_UNIX_S, WALL_MAX_UNIX_S = 1.0e9, 1.0e10  # 2001 .. 2286 [s since the Unix epoch]

COMMON_RECORD_FIELDS: dict[str, FieldSpec] = {
    "sequence": int_field("record number within the boot, from 0", 0, 2**62),
    "kind": text_field("record kind", RECORD_KINDS),
    "time_s": float_field("robot's mission time", 0.0, 1.0e8),
    "wall_time_unix_s": float_field(
        "robot's wall clock when the record was made", WALL_MIN_UNIX_S, WALL_MAX_UNIX_S
    ),
}

#: kind -> field -> spec (beyond :data:`COMMON_RECORD_FIELDS`). The one mapping of the schema.
FIELDS: dict[str, dict[str, FieldSpec]] = {
    "telemetry": {
        "position_m": float_field("arc length along the wire from the first tower", 0.0, 1.0e6),
        "horizontal_chainage_m": float_field(
            "horizontal distance from the first tower", 0.0, 1.0e6
        ),
        "elevation_m": float_field("elevation of the robot on the wire", -1.0e4, 1.0e4),
        "span_index": int_field("span the robot is in, from 0", 0, 10_000),
        "speed_m_per_s": float_field("wheel-encoder speed", -20.0, 20.0),
        "mode": text_field("drive mode commanded", MODES),
        "safety": text_field(
            "safety state (operator_stop: held by a ground command)", SAFETY_STATES
        ),
        "binding": text_field("which limit shaped the command (empty if none)", BINDINGS),
        "front_share": float_field(
            "λ, front braking force / total (null outside brake mode)", 0.0, 1.0, nullable=True
        ),
        "rear_duty": float_field("u, rear chopper duty", 0.0, 1.0),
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
        "armature_current_front_a": float_field("front motor mean current magnitude", 0.0, 100.0),
        "armature_current_rear_a": float_field("rear motor mean current magnitude", 0.0, 100.0),
        "estimated_winding_temperature_front_c": float_field(
            "estimated front winding temperature", _T_LO, _T_HI, nullable=True
        ),
        "estimated_winding_temperature_rear_c": float_field(
            "estimated rear winding temperature", _T_LO, _T_HI, nullable=True
        ),
        "measured_flange_temperature_front_c": float_field(
            "front flange sensor (null before a sample)", _T_LO, _T_HI, nullable=True
        ),
        "measured_flange_temperature_rear_c": float_field(
            "rear flange sensor (null before a sample)", _T_LO, _T_HI, nullable=True
        ),
        # optional within version 1: sent by an estimator that learns the motors (issue 22)
        **{
            name: FieldSpec(
                float,
                f"{text} (absent: not learned; optional)",
                lo,
                hi,
                nullable=True,
                required=False,
            )
            for motor in ("front", "rear")
            for name, text, lo, hi in (
                (
                    f"estimated_winding_temperature_std_{motor}_k",
                    f"σ of the {motor} winding estimate",
                    0.0,
                    100.0,
                ),
                (
                    f"learned_winding_housing_resistance_{motor}_k_per_w",
                    f"learned {motor} R_th1, winding to housing",
                    0.0,
                    100.0,
                ),
                (
                    f"learned_winding_housing_resistance_std_{motor}_k_per_w",
                    f"σ of the learned {motor} R_th1",
                    0.0,
                    100.0,
                ),
                (
                    f"learned_housing_ambient_resistance_{motor}_k_per_w",
                    f"learned {motor} R_th2, housing to ambient in still air",
                    0.0,
                    100.0,
                ),
                (
                    f"learned_housing_ambient_resistance_std_{motor}_k_per_w",
                    f"σ of the learned {motor} R_th2",
                    0.0,
                    100.0,
                ),
            )
        },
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
        # optional within version 1 (robots from before it do not send it)
        "brake_resistor_temperature_c": FieldSpec(
            float,
            "the rear chopper's brake resistor R_Z: the supervisor's estimate on the robot, the "
            "plant's in a simulated run (null before the first estimate; optional)",
            _T_LO,
            _T_HI,
            nullable=True,
            required=False,
        ),
        "winding_temperature_difference_k": float_field(
            "ΔT, estimated front − rear winding", -400.0, 400.0, nullable=True
        ),
        "winding_stop_c": float_field("winding temperature at which the robot stops", _T_LO, _T_HI),
        "flange_stop_c": float_field("flange temperature at which the robot stops", _T_LO, _T_HI),
        "temperature_difference_limit_k": float_field(
            "ΔT_max of the paper strategy (null if none)", 0.0, 100.0, nullable=True
        ),
        "state_of_charge": float_field("battery state of charge", 0.0, 1.0),
        "battery_voltage_v": float_field("battery terminal voltage", 0.0, 200.0, nullable=True),
        "dropped_record_count": int_field(
            "telemetry records the outbox dropped in this boot", 0, 2**62
        ),
    },
    "alarm": {
        "alarm": text_field("what happened", ALARMS),
        "reason": text_field("why, in words"),
        "position_m": float_field("where", 0.0, 1.0e6, nullable=True),
    },
    "command_result": {
        "command": text_field("the command's name", (*COMMANDS, "unknown")),
        "counter": int_field("the command's counter (-1 if unreadable)", -1, 2**62),
        "accepted": FieldSpec(bool, "whether the robot applied it"),
        "reason": text_field("why it was rejected (empty if accepted)"),
    },
}
