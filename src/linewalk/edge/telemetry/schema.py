"""Telemetry topics and payload schema, version 1: the one mapping table of the MQTT interface.

Every field name spells its unit with the project's grammar (``docs/glossary.md``); the table in
``docs/telemetry.md`` is generated from :data:`FIELDS` by :func:`markdown_table` (a test checks the
two agree). Validation is strict: unknown keys (including a known quantity in another unit, e.g.
``speed_km_per_h``), wrong types, out-of-range values, oversized payloads and malformed JSON are
rejected with a reason that names the field; the caller logs it.

Records message (robot → ground, QoS 1) on ``linewalk/v1/robots/<robot_id>/records``::

    {"schema_version": 1, "robot_id": "r1", "boot_id": "<32 hex>",
     "records": [{"sequence": 0, "kind": "telemetry", "time_s": ..., ...}, ...]}

A record is identified by (robot_id, boot_id, sequence); ``sequence`` counts from 0 within a boot.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from linewalk.core.units import unit_of
from linewalk.core.vocabulary import ALARM_KINDS as ALARM_KINDS  # re-exported
from linewalk.core.vocabulary import BINDINGS as BINDINGS  # re-exported
from linewalk.core.vocabulary import EventKind as EventKind  # re-exported
from linewalk.edge.telemetry.fields import (  # re-exported: the field machinery of this schema
    FieldSpec,
    SchemaError,
    check_fields,
    decode_json,
    dumps,
    float_field,
    int_field,
    text_field,
)
from linewalk.edge.telemetry.schema_records import ALARMS as ALARMS

# the records' vocabularies and fields (schema_records.py), re-exported
from linewalk.edge.telemetry.schema_records import (
    COMMANDS,
    COMMON_RECORD_FIELDS,
    FIELDS,
    RECORD_KINDS,
    WALL_MAX_UNIX_S,
    WALL_MIN_UNIX_S,
)
from linewalk.edge.telemetry.schema_records import MODES as MODES
from linewalk.edge.telemetry.schema_records import SAFETY_STATES as SAFETY_STATES
from linewalk.edge.telemetry.schema_records import AlarmKind as AlarmKind

SCHEMA_VERSION = 1
TOPIC_ROOT = f"linewalk/v{SCHEMA_VERSION}/robots"

#: topic name -> (direction, QoS, retained, what it carries)
TOPICS: dict[str, tuple[str, int, bool, str]] = {
    "records": (
        "robot → ground",
        1,
        False,
        "batches of telemetry, alarm and command_result records",
    ),
    "status": ("robot → ground", 1, True, "online/offline (the offline one is the MQTT will)"),
    "profile": ("robot → ground", 1, True, "the mission's line profile, for the dashboard"),
    "ack": (
        "ground → robot",
        1,
        False,
        "sequences the ground station has committed to its store (or refused for good)",
    ),
    "command": ("ground → robot", 1, False, "signed operator commands: stop, resume, ΔT_max"),
}

ROBOT_ID_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]{0,31}$")
BOOT_ID_PATTERN = re.compile(r"^[0-9a-f]{32}$")
#: broker user names that are not robots: the ground station's subscriber and its command-line
#: sender (each broker account is one client: the broker binds the client id to the user name)
GROUND_USER = "ground"
GROUND_CLI_USER = "ground-cli"
RESERVED_IDS = frozenset({GROUND_USER, GROUND_CLI_USER})

MAX_RECORDS_MESSAGE_BYTES = 256 * 1024
MAX_RECORDS_PER_MESSAGE = 500
MAX_CONTROL_MESSAGE_BYTES = 4096  # command, status
MAX_ACK_MESSAGE_BYTES = 64 * 1024
MAX_PROFILE_MESSAGE_BYTES = 128 * 1024
MAX_PROFILE_POINTS = 10_000
MAX_PROFILE_TOWERS = 1_000
#: a profile's bounds: those of a telemetry record's chainage and elevation
PROFILE_CHAINAGE_RANGE_M = (
    FIELDS["telemetry"]["horizontal_chainage_m"].minimum or 0.0,
    FIELDS["telemetry"]["horizontal_chainage_m"].maximum or 0.0,
)
PROFILE_ELEVATION_RANGE_M = (
    FIELDS["telemetry"]["elevation_m"].minimum or 0.0,
    FIELDS["telemetry"]["elevation_m"].maximum or 0.0,
)

#: the envelope of a records message
ENVELOPE_FIELDS: dict[str, FieldSpec] = {
    "schema_version": int_field("payload schema version", SCHEMA_VERSION, SCHEMA_VERSION),
    "robot_id": text_field(f"robot's id, `{ROBOT_ID_PATTERN.pattern}`"),
    "boot_id": text_field("random id of the robot process's boot, 32 hex digits"),
}

#: the wire's bounds of a ΔT_max [K]: every robot's range of them lies within
TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K = (0.0, 100.0)

COMMAND_FIELDS: dict[str, FieldSpec] = {
    "schema_version": int_field("payload schema version", SCHEMA_VERSION, SCHEMA_VERSION),
    "robot_id": text_field("robot the command is for"),
    "command": text_field("what to do", COMMANDS),
    "counter": int_field("strictly increasing per robot (replay protection)", 0, 2**62),
    "issued_unix_s": float_field(
        "ground station's wall clock at signing", WALL_MIN_UNIX_S, WALL_MAX_UNIX_S
    ),
    "expires_unix_s": float_field(
        "not valid after this wall-clock time", WALL_MIN_UNIX_S, WALL_MAX_UNIX_S
    ),
    "temperature_difference_limit_k": float_field(
        "new ΔT_max (set_temperature_difference_limit only)",
        *TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K,
        nullable=True,
    ),
    "hmac_sha256": text_field("HMAC-SHA256 over the canonical encoding, 64 hex digits"),
}

ACK_FIELDS: dict[str, FieldSpec] = {
    "schema_version": int_field("payload schema version", SCHEMA_VERSION, SCHEMA_VERSION),
    "robot_id": text_field("robot whose records were stored"),
    "boot_id": text_field("boot the sequences belong to"),
    "stored_sequence_ranges": FieldSpec(list, "[[first, last], ...] committed (or already held)"),
    "highest_contiguous_sequence": int_field(
        "all of 0..this are stored (-1: not yet 0)", -1, 2**62
    ),
}

#: the robot's settings as operator commands left them, in its status (optional within
#: version 1: robots from before it do not send them)
SETTINGS_FIELDS: dict[str, FieldSpec] = {
    "operator_stop": FieldSpec(
        bool,
        "an operator stop is in force (until an authenticated resume; optional)",
        required=False,
    ),
    "temperature_difference_limit_k": FieldSpec(
        float,
        "the ΔT_max in force (null: the strategy has none; optional)",
        *TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K,
        nullable=True,
        required=False,
    ),
    "temperature_difference_limit_min_k": FieldSpec(
        float,
        "the least ΔT_max this robot accepts (optional)",
        *TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K,
        required=False,
    ),
    "temperature_difference_limit_max_k": FieldSpec(
        float,
        "the greatest ΔT_max this robot accepts (optional)",
        *TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K,
        required=False,
    ),
}

STATUS_FIELDS: dict[str, FieldSpec] = {
    "schema_version": int_field("payload schema version", SCHEMA_VERSION, SCHEMA_VERSION),
    "robot_id": text_field("robot"),
    "boot_id": text_field("boot"),
    "online": FieldSpec(bool, "false in the will the broker sends when the robot drops off"),
    # optional within version 1 (robots from before it do not send it)
    "telemetry_period_s": FieldSpec(
        float,
        "wall-clock time between telemetry records (the "
        "ground marks data stale after three; optional)",
        0.001,
        3600.0,
        required=False,
    ),
    **SETTINGS_FIELDS,
}

PROFILE_FIELDS: dict[str, FieldSpec] = {
    "schema_version": int_field("payload schema version", SCHEMA_VERSION, SCHEMA_VERSION),
    "robot_id": text_field("robot"),
    "mission": text_field("mission name"),
    "horizontal_chainage_m": FieldSpec(list, "profile abscissae"),
    "elevation_m": FieldSpec(list, "profile elevations, same length"),
    "tower_horizontal_chainage_m": FieldSpec(list, "tower positions"),
    "tower_ids": FieldSpec(list, "tower names, same length"),
}


def topic(robot_id: str, name: str) -> str:
    """The MQTT topic ``linewalk/v1/robots/<robot_id>/<name>``."""
    if name not in TOPICS:
        raise KeyError(f"unknown topic {name!r} (expected one of {', '.join(TOPICS)})")
    check_robot_id(robot_id)
    return f"{TOPIC_ROOT}/{robot_id}/{name}"


def parse_topic(name: str) -> tuple[str, str]:
    """(robot_id, topic name) of a version-1 topic; SchemaError otherwise."""
    parts = name.split("/")
    if len(parts) != 5 or "/".join(parts[:3]) != TOPIC_ROOT or parts[4] not in TOPICS:
        raise SchemaError(f"topic {name!r} is not {TOPIC_ROOT}/<robot_id>/<{'|'.join(TOPICS)}>")
    check_robot_id(parts[3])
    return parts[3], parts[4]


def check_robot_id(robot_id: str) -> None:
    if (
        not isinstance(robot_id, str)
        or not ROBOT_ID_PATTERN.match(robot_id)
        or robot_id in RESERVED_IDS
    ):
        raise SchemaError(
            f"robot_id = {robot_id!r}: expected {ROBOT_ID_PATTERN.pattern}, "
            f"not one of {sorted(RESERVED_IDS)}"
        )


# ---------------------------------------------------------------- messages


def _check_envelope(obj: Any, specs: Mapping[str, FieldSpec], what: str) -> dict[str, Any]:
    check_fields(obj, specs, what)
    check_robot_id(obj["robot_id"])
    if "boot_id" in obj and not BOOT_ID_PATTERN.match(obj["boot_id"]):
        raise SchemaError(f"{what}: boot_id = {obj['boot_id'][:40]!r}: expected 32 hex digits")
    checked: dict[str, Any] = obj
    return checked


def validate_record(record: Any) -> dict[str, Any]:
    """One record of a records message (common fields + its kind's fields)."""
    if not isinstance(record, dict):
        raise SchemaError(f"record: expected a JSON object, got {type(record).__name__}")
    kind = record.get("kind")
    if kind not in FIELDS:
        raise SchemaError(
            f"record: kind = {str(kind)[:40]!r}: expected one of {', '.join(RECORD_KINDS)}"
        )
    seq = record.get("sequence")
    return check_fields(
        record,
        {**COMMON_RECORD_FIELDS, **FIELDS[kind]},
        f"{kind} record {seq if isinstance(seq, int) else '?'}",
    )


@dataclass(frozen=True, slots=True)
class RecordsMessage:
    robot_id: str
    boot_id: str
    records: list[dict[str, Any]]  # the valid ones
    rejected: list[tuple[int | None, str]]  # (sequence if readable, reason)


def decode_records(payload: bytes, topic_robot_id: str | None = None) -> RecordsMessage:
    """Validate a records message. The envelope must be valid (else SchemaError); each record is
    checked on its own: invalid ones are returned in ``rejected`` with their reason."""
    obj = decode_json(payload, MAX_RECORDS_MESSAGE_BYTES, "records message", clean=True)
    if not isinstance(obj, dict):
        raise SchemaError(f"records message: expected a JSON object, got {type(obj).__name__}")
    records = obj.get("records")
    if not isinstance(records, list):
        raise SchemaError("records message: 'records' must be a list")
    if len(records) > MAX_RECORDS_PER_MESSAGE:
        raise SchemaError(
            f"records message: {len(records)} records, at most {MAX_RECORDS_PER_MESSAGE}"
        )
    envelope = {k: v for k, v in obj.items() if k != "records"}
    _check_envelope(envelope, ENVELOPE_FIELDS, "records message")
    if topic_robot_id is not None and envelope["robot_id"] != topic_robot_id:
        raise SchemaError(
            f"records message: robot_id {envelope['robot_id']!r} does not match "
            f"the topic's {topic_robot_id!r}"
        )
    good: list[dict[str, Any]] = []
    bad: list[tuple[int | None, str]] = []
    for record in records:
        try:
            good.append(validate_record(record))
        except SchemaError as error:
            seq = record.get("sequence") if isinstance(record, dict) else None
            bad.append(
                (seq if isinstance(seq, int) and not isinstance(seq, bool) else None, str(error))
            )
    return RecordsMessage(envelope["robot_id"], envelope["boot_id"], good, bad)


def encode_records(robot_id: str, boot_id: str, records: Iterable[Mapping[str, Any]]) -> bytes:
    return dumps(
        {
            "schema_version": SCHEMA_VERSION,
            "robot_id": robot_id,
            "boot_id": boot_id,
            "records": list(records),
        }
    )


def decode_ack(payload: bytes) -> dict[str, Any]:
    obj = _check_envelope(decode_json(payload, MAX_ACK_MESSAGE_BYTES, "ack"), ACK_FIELDS, "ack")
    ranges = obj["stored_sequence_ranges"]
    for item in ranges:
        if (
            not isinstance(item, list)
            or len(item) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in item)
            or item[0] > item[1]
        ):
            raise SchemaError(
                f"ack: stored_sequence_ranges item {str(item)[:40]}: expected "
                "[first, last] with 0 <= first <= last"
            )
    return obj


def encode_ack(
    robot_id: str, boot_id: str, sequences: Iterable[int], highest_contiguous: int
) -> bytes:
    return dumps(
        {
            "schema_version": SCHEMA_VERSION,
            "robot_id": robot_id,
            "boot_id": boot_id,
            "stored_sequence_ranges": to_ranges(sequences),
            "highest_contiguous_sequence": highest_contiguous,
        }
    )


def to_ranges(sequences: Iterable[int]) -> list[list[int]]:
    """Sorted sequences as [[first, last], ...] runs."""
    out: list[list[int]] = []
    for s in sorted(set(sequences)):
        if out and s == out[-1][1] + 1:
            out[-1][1] = s
        else:
            out.append([s, s])
    return out


def decode_status(payload: bytes) -> dict[str, Any]:
    obj = decode_json(payload, MAX_CONTROL_MESSAGE_BYTES, "status", clean=True)
    return _check_envelope(obj, STATUS_FIELDS, "status")


def decode_profile(payload: bytes) -> dict[str, Any]:
    """A line profile, bounded as telemetry is: chainages within
    :data:`PROFILE_CHAINAGE_RANGE_M`, elevations within :data:`PROFILE_ELEVATION_RANGE_M`, at
    most :data:`MAX_PROFILE_POINTS` points and :data:`MAX_PROFILE_TOWERS` towers."""
    obj = _check_envelope(
        decode_json(payload, MAX_PROFILE_MESSAGE_BYTES, "profile", clean=True),
        PROFILE_FIELDS,
        "profile",
    )
    xs, ys = obj["horizontal_chainage_m"], obj["elevation_m"]
    tx, tids = obj["tower_horizontal_chainage_m"], obj["tower_ids"]
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs + ys + tx)
    if (
        len(xs) != len(ys)
        or len(tx) != len(tids)
        or not numbers
        or not all(isinstance(v, str) and len(v) <= 40 for v in tids)
    ):
        raise SchemaError(
            "profile: chainage/elevation (and towers/ids) must be numbers of equal "
            "length, tower ids short strings"
        )
    if len(xs) > MAX_PROFILE_POINTS or len(tx) > MAX_PROFILE_TOWERS:
        raise SchemaError(
            f"profile: {len(xs)} points and {len(tx)} towers, at most {MAX_PROFILE_POINTS} "
            f"and {MAX_PROFILE_TOWERS}"
        )
    for name, values, (lo, hi) in (
        ("horizontal_chainage_m", xs, PROFILE_CHAINAGE_RANGE_M),
        ("elevation_m", ys, PROFILE_ELEVATION_RANGE_M),
        ("tower_horizontal_chainage_m", tx, PROFILE_CHAINAGE_RANGE_M),
    ):
        bad = next((v for v in values if not lo <= v <= hi), None)
        if bad is not None:
            raise SchemaError(f"profile: {name} has {bad!r} m, expected {lo:g} … {hi:g} m")
    return obj


# ---------------------------------------------------------------- documentation


def markdown_table() -> str:
    """The field table of docs/telemetry.md (generated from this module)."""
    rows = [
        "| message | field | type | unit | range | null | meaning |",
        "|---|---|---|---|---|---|---|",
    ]

    def add(message: str, specs: Mapping[str, FieldSpec]) -> None:
        for name, spec in specs.items():
            if spec.choices is not None:
                rng = ", ".join(c or '""' for c in spec.choices)
            elif spec.minimum is not None or spec.maximum is not None:
                lo = "" if spec.minimum is None else f"{spec.minimum:g}"
                hi = "" if spec.maximum is None else f"{spec.maximum:g}"
                rng = f"{lo} … {hi}"
            else:
                rng = ""
            unit = unit_of(name) or "-"
            null = "yes" if spec.nullable else ""
            rows.append(
                f"| {message} | `{name}` | {spec.type_name} | {unit} | {rng} | {null} "
                f"| {spec.description} |"
            )

    add("records (envelope)", ENVELOPE_FIELDS)
    add("every record", COMMON_RECORD_FIELDS)
    for kind, specs in FIELDS.items():
        add(f"{kind} record", specs)
    add("ack", ACK_FIELDS)
    add("command", COMMAND_FIELDS)
    add("status", STATUS_FIELDS)
    add("profile", PROFILE_FIELDS)
    return "\n".join(rows)


def topics_table() -> str:
    rows = ["| topic | direction | QoS | retained | carries |", "|---|---|---|---|---|"]
    for name, (direction, qos, retained, what) in TOPICS.items():
        rows.append(
            f"| `{TOPIC_ROOT}/<robot_id>/{name}` | {direction} | {qos} | "
            f"{'yes' if retained else 'no'} | {what} |"
        )
    return "\n".join(rows)
