"""The payload schema: one mapping, the documented table, strict validation with reasons."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from linewalk.core.units import UNIT_SUFFIXES
from linewalk.core.vocabulary import ALARM_KINDS, EventKind
from linewalk.edge.telemetry import schema
from linewalk.edge.telemetry.schema import SchemaError, decode_records, encode_records

BOOT = "0" * 32


def telemetry(seq: int = 0, **over: object) -> dict[str, object]:
    rec: dict[str, object] = {
        "sequence": seq,
        "kind": "telemetry",
        "time_s": 1.0,
        "wall_time_unix_s": 1.8e9,
        "position_m": 10.0,
        "horizontal_chainage_m": 9.9,
        "elevation_m": 30.0,
        "span_index": 0,
        "speed_m_per_s": 0.5,
        "mode": "brake",
        "safety": "run",
        "binding": "",
        "front_share": 0.4,
        "rear_duty": 0.3,
        "armature_current_front_a": 1.0,
        "armature_current_rear_a": 0.5,
        "estimated_winding_temperature_front_c": 50.0,
        "estimated_winding_temperature_rear_c": 48.0,
        "measured_flange_temperature_front_c": 45.0,
        "measured_flange_temperature_rear_c": None,
        "winding_temperature_difference_k": 2.0,
        "winding_stop_c": 150.0,
        "flange_stop_c": 80.0,
        "temperature_difference_limit_k": 8.0,
        "state_of_charge": 0.7,
        "battery_voltage_v": 25.0,
        "dropped_record_count": 0,
    }
    rec.update(over)
    return rec


def test_every_field_spells_its_unit_or_is_dimensionless() -> None:
    dimensionless = {
        "sequence",
        "kind",
        "span_index",
        "mode",
        "safety",
        "binding",
        "front_share",
        "servo_front_share",
        "rear_duty",
        "state_of_charge",
        "dropped_record_count",
        "alarm",
        "reason",
        "command",
        "counter",
        "accepted",
        "schema_version",
        "robot_id",
        "boot_id",
        "online",
        "operator_stop",
        "mission",
        "tower_ids",
        "stored_sequence_ranges",
        "highest_contiguous_sequence",
        "hmac_sha256",
    }
    tables = [
        schema.COMMON_RECORD_FIELDS,
        *schema.FIELDS.values(),
        schema.ENVELOPE_FIELDS,
        schema.COMMAND_FIELDS,
        schema.ACK_FIELDS,
        schema.STATUS_FIELDS,
        schema.PROFILE_FIELDS,
    ]
    for table in tables:
        for name in table:
            has_unit = any(name.endswith(s) for s in UNIT_SUFFIXES)
            assert has_unit or name in dimensionless, name


def test_docs_table_is_the_code_table() -> None:
    doc = (Path(__file__).resolve().parents[3] / "docs" / "telemetry.md").read_text()
    assert schema.markdown_table() in doc, "regenerate the table in docs/telemetry.md"
    assert schema.topics_table() in doc


def test_topics_are_versioned() -> None:
    assert schema.topic("r1", "records") == "linewalk/v1/robots/r1/records"
    assert schema.parse_topic("linewalk/v1/robots/r1/ack") == ("r1", "ack")
    for bad in (
        "linewalk/v2/robots/r1/ack",
        "linewalk/v1/robots/r1/x",
        "linewalk/v1/robots/+/ack",
        "linewalk/v1/robots/ground/records",
    ):
        with pytest.raises(SchemaError):
            schema.parse_topic(bad)


def test_valid_batch_round_trips() -> None:
    payload = encode_records("r1", BOOT, [telemetry(0), telemetry(1)])
    msg = decode_records(payload, "r1")
    assert [r["sequence"] for r in msg.records] == [0, 1] and not msg.rejected
    assert msg.records[0]["measured_flange_temperature_rear_c"] is None


def test_nan_is_sent_as_null() -> None:
    payload = encode_records("r1", BOOT, [telemetry(0, front_share=math.nan)])
    assert decode_records(payload).records[0]["front_share"] is None


@pytest.mark.parametrize(
    "over, reason",
    [
        ({"speed_km_per_h": 1.8}, "unknown field 'speed_km_per_h'"),
        ({"speed_m_per_s": "fast"}, "speed_m_per_s = 'fast' m/s: expected number"),
        ({"span_index": 1.5}, "expected integer"),
        ({"sequence": True}, "expected integer"),
        ({"mode": "turbo"}, "mode = 'turbo': expected one of"),
        ({"state_of_charge": 1.5}, "above the maximum 1"),
        ({"estimated_winding_temperature_front_c": 9999.0}, "above the maximum 400 °C"),
        ({"rear_duty": None}, "rear_duty = null: not nullable"),
        ({"binding": "x" * 300}, "at most 200"),
    ],
)
def test_bad_record_is_rejected_with_its_reason(over: dict[str, object], reason: str) -> None:
    payload = encode_records("r1", BOOT, [telemetry(0), telemetry(1, **over)])
    msg = decode_records(payload, "r1")
    assert [r["sequence"] for r in msg.records] == [0]
    assert reason in msg.rejected[0][1], msg.rejected


def test_missing_field_is_rejected() -> None:
    rec = telemetry(0)
    del rec["speed_m_per_s"]
    msg = decode_records(encode_records("r1", BOOT, [rec]))
    assert "missing field 'speed_m_per_s' [m/s]" in msg.rejected[0][1]


@pytest.mark.parametrize(
    "payload, reason",
    [
        (b"\xff\xfe", "not JSON"),
        (b"{not json", "not JSON"),
        (b"[1,2]", "expected a JSON object"),
        (
            b'{"schema_version":1,"robot_id":"r1","boot_id":"' + b"0" * 32 + b'"}',
            "'records' must be",
        ),
        (
            b'{"schema_version":2,"robot_id":"r1","boot_id":"' + b"0" * 32 + b'","records":[]}',
            "above the maximum 1",
        ),
        (
            b'{"schema_version":1,"robot_id":"r2","boot_id":"' + b"0" * 32 + b'","records":[]}',
            "does not match the topic",
        ),
        (b'{"schema_version":1,"robot_id":"r1","boot_id":"xyz","records":[]}', "32 hex digits"),
        (
            b'{"schema_version":1,"robot_id":"r1","boot_id":"' + b"0" * 32 + b'","records":[NaN]}',
            "NaN is not allowed",
        ),
        (b" " * (schema.MAX_RECORDS_MESSAGE_BYTES + 1), "at most 262144"),
    ],
)
def test_bad_message_is_rejected(payload: bytes, reason: str) -> None:
    with pytest.raises(SchemaError, match=None) as info:
        decode_records(payload, "r1")
    assert reason in str(info.value)


def test_too_many_records() -> None:
    payload = json.dumps(
        {
            "schema_version": 1,
            "robot_id": "r1",
            "boot_id": BOOT,
            "records": [{}] * (schema.MAX_RECORDS_PER_MESSAGE + 1),
        }
    ).encode()
    with pytest.raises(SchemaError, match="records, at most"):
        decode_records(payload)


def test_ack_ranges() -> None:
    assert schema.to_ranges([5, 1, 2, 3, 7, 8]) == [[1, 3], [5, 5], [7, 8]]
    ack = schema.decode_ack(schema.encode_ack("r1", BOOT, [0, 1, 2, 5], 2))
    assert ack["stored_sequence_ranges"] == [[0, 2], [5, 5]]
    with pytest.raises(SchemaError):
        schema.decode_ack(json.dumps({**ack, "stored_sequence_ranges": [[3, 1]]}).encode())


def test_servo_front_share_is_optional_within_version_1() -> None:
    old = telemetry(0)  # a robot from before the field
    assert "servo_front_share" not in old
    assert not decode_records(encode_records("r1", BOOT, [old])).rejected
    new = telemetry(1, mode="servo", servo_front_share=0.45)
    assert decode_records(encode_records("r1", BOOT, [new])).records[0]["servo_front_share"] == 0.45
    msg = decode_records(encode_records("r1", BOOT, [telemetry(2, servo_front_share=1.5)]))
    assert msg.rejected and "servo_front_share = 1.5" in msg.rejected[0][1]


def test_one_alarm_vocabulary_with_the_supervisors_new_kinds() -> None:
    """The wire's alarm choices are the shared vocabulary's ALARM_KINDS (the run's EventKind);
    every kind, the three the supervisor adds included, passes the ground's validation with a
    position and a reason."""
    assert schema.AlarmKind is EventKind
    assert tuple(k.value for k in ALARM_KINDS) == schema.ALARMS
    assert {"cannot_proceed", "battery_reserve", "powered_braking"} <= set(schema.ALARMS)
    records = [
        {
            "sequence": i,
            "kind": "alarm",
            "time_s": 1.0,
            "wall_time_unix_s": 1.8e9,
            "alarm": kind.value,
            "reason": f"{kind.value} because",
            "position_m": 12.5,
        }
        for i, kind in enumerate(ALARM_KINDS)
    ]
    msg = decode_records(encode_records("r1", BOOT, records), "r1")
    assert not msg.rejected and len(msg.records) == len(ALARM_KINDS)
    bad = decode_records(encode_records("r1", BOOT, [{**records[0], "alarm": "cannot_procede"}]))
    assert "expected one of" in bad.rejected[0][1]


def test_brake_resistor_temperature_is_optional_within_version_1() -> None:
    """Issue 24 item 5: the state message may carry the brake resistor's temperature; robots
    from before it do not send it; an absurd value is refused naming the field."""
    assert not decode_records(encode_records("r1", BOOT, [telemetry(0)])).rejected
    new = telemetry(1, brake_resistor_temperature_c=61.5)
    got = decode_records(encode_records("r1", BOOT, [new])).records[0]
    assert got["brake_resistor_temperature_c"] == 61.5
    msg = decode_records(
        encode_records("r1", BOOT, [telemetry(2, brake_resistor_temperature_c=900.0)])
    )
    assert msg.rejected and "brake_resistor_temperature_c = 900.0" in msg.rejected[0][1]
    assert EventKind.BRAKE_RESISTOR_HOT in ALARM_KINDS


def test_learned_motor_values_are_optional_within_version_1() -> None:
    """Issue 22: an estimator that learns the motors sends each winding estimate's σ and the
    learned R_th1/R_th2 with their σ (the runtime's learned_fields); older records lack them."""
    from linewalk.core.interface import WindingEstimate
    from linewalk.edge.runtime.loop_records import learned_fields

    assert learned_fields(WindingEstimate(60.0, 58.0, 50.0, 49.0)) == {}  # states nothing
    est = WindingEstimate(
        60.0,
        58.0,
        50.0,
        49.0,
        housing_ambient_resistance_front_k_per_w=5.1,
        winding_std_front_k=0.4,
        winding_housing_resistance_front_k_per_w=2.0,
        winding_housing_resistance_std_front_k_per_w=0.05,
        housing_ambient_resistance_std_front_k_per_w=0.1,
    )
    fields = learned_fields(est)
    assert fields == {
        "estimated_winding_temperature_std_front_k": 0.4,
        "learned_winding_housing_resistance_front_k_per_w": 2.0,
        "learned_winding_housing_resistance_std_front_k_per_w": 0.05,
        "learned_housing_ambient_resistance_front_k_per_w": 5.1,
        "learned_housing_ambient_resistance_std_front_k_per_w": 0.1,
    }
    out = decode_records(encode_records("r1", BOOT, [telemetry(1, **fields)]))
    assert out.records[0]["learned_housing_ambient_resistance_front_k_per_w"] == 5.1
    bad = decode_records(
        encode_records(
            "r1", BOOT, [telemetry(2, learned_housing_ambient_resistance_rear_k_per_w=-1.0)]
        )
    )
    assert bad.rejected and "learned_housing_ambient_resistance_rear_k_per_w" in bad.rejected[0][1]
