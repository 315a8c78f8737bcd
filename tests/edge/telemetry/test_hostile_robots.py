"""What a hostile (or broken) robot can send the ground station, and what the station must do with
it: reject that message alone (logged, recorded as a rejection), acknowledge a record it refuses
for good so that the robot's outbox drops it, keep every number it stores or serves finite, keep
control and bidi characters out of every text, and keep every page bounded.

Most tests drive the station's writer (``_ingest``) in process with a fake MQTT client (what it
publishes is recorded); one runs the red-team's repro on the real broker."""

from __future__ import annotations

import json
import logging
import sqlite3
import time
from pathlib import Path
from typing import Any

import pytest

from linewalk.edge.ground import station as station_module
from linewalk.edge.ground.station import GroundStation, LogLimiter
from linewalk.edge.ground.store import GroundStore
from linewalk.edge.telemetry import schema
from linewalk.edge.telemetry.link import BrokerAddress

from .conftest import Broker, wait_for
from .test_reliability import ALARM, _client, _connect, robot, telemetry_fields

BOOT1, BOOT2 = "ab" * 16, "cd" * 16


class FakeClient:
    """Stands in for paho's client: records what the station publishes."""

    def __init__(self) -> None:
        self.published: list[tuple[str, bytes]] = []

    def publish(self, topic: str, payload: bytes, qos: int = 0, retain: bool = False) -> None:
        self.published.append((topic, payload))

    def acks(self, robot_id: str) -> list[dict[str, Any]]:
        return [
            schema.decode_ack(p) for t, p in self.published if t == schema.topic(robot_id, "ack")
        ]


@pytest.fixture
def offline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> GroundStation:
    """A station that is not started: the test calls its writer directly."""
    monkeypatch.setattr(station_module, "make_client", lambda address: FakeClient())
    store = GroundStore(tmp_path / "ground.db")
    station = GroundStation(
        store, BrokerAddress("127.0.0.1", 1, "ground", "-", "-"), {"r1": b"k" * 32}
    )
    station._connected.set()
    return station


def acked(station: GroundStation, robot_id: str) -> set[int]:
    client = station._client
    assert isinstance(client, FakeClient)
    out: set[int] = set()
    for ack in client.acks(robot_id):
        for first, last in ack["stored_sequence_ranges"]:
            out.update(range(first, last + 1))
    return out


def record(seq: int, **overrides: Any) -> dict[str, Any]:
    return {
        "sequence": seq,
        "kind": "telemetry",
        "time_s": float(seq),
        "wall_time_unix_s": time.time(),
        **telemetry_fields(seq),
        "dropped_record_count": 0,
        **overrides,
    }


def records_message(robot_id: str, boot: str, records: list[dict[str, Any]]) -> tuple[str, bytes]:
    return schema.topic(robot_id, "records"), schema.encode_records(robot_id, boot, records)


def status_message(robot_id: str, boot: str) -> tuple[str, bytes]:
    body = {"schema_version": 1, "robot_id": robot_id, "boot_id": boot, "online": True}
    return schema.topic(robot_id, "status"), json.dumps(body).encode()


def poison(robot_id: str = "r1") -> tuple[str, bytes]:
    """The red-team's F4 message: a records message whose sequence has 5,000 digits."""
    topic, payload = records_message(robot_id, BOOT1, [record(40)])
    return topic, payload.replace(b'"sequence":40', b'"sequence":' + b"9" * 5000)


# ---------------------------------------------------------------- F4: one message, one rejection


@pytest.mark.parametrize(
    "number",
    [b"9" * 5000, b"9" * 25, b"1e999", b"-1e400", b"1" + b"0" * 400 + b".5"],
    ids=["5000-digit", "25-digit", "1e999", "-1e400", "long-float"],
)
def test_any_decode_failure_of_a_number_is_a_schema_error(number: bytes) -> None:
    payload = b'{"schema_version":1,"robot_id":"r1","boot_id":"' + BOOT1.encode()
    payload += b'","records":[{"sequence":' + number + b"}]}"
    with pytest.raises(schema.SchemaError, match="records message"):
        schema.decode_records(payload, "r1")


def test_a_poisoned_message_is_rejected_alone_and_the_batch_is_stored(
    offline: GroundStation, caplog: pytest.LogCaptureFixture
) -> None:
    offline._ingest(
        [
            poison("r1"),
            records_message("r2", BOOT2, [record(0), record(1)]),
            status_message("r2", BOOT2),
        ]
    )
    assert acked(offline, "r2") == {0, 1}
    assert offline.store.count() == 2
    assert offline.status["r2"]["online"] is True
    reasons = [r for _, _, r in offline.store.rejections()]
    assert len(reasons) == 1 and "integer of 5000 characters" in reasons[0]
    assert offline.stats.rejected == 1
    assert "ingest failed" not in caplog.text


def test_a_message_failing_in_any_way_fails_no_other(
    offline: GroundStation, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = schema.decode_status

    def broken(payload: bytes) -> dict[str, Any]:
        if b'"r1"' in payload:
            raise RuntimeError("a bug that one message triggers")
        return real(payload)

    monkeypatch.setattr(station_module, "decode_status", broken)
    offline._ingest(
        [
            status_message("r1", BOOT1),
            records_message("r2", BOOT2, [record(0)]),
            status_message("r2", BOOT2),
        ]
    )
    assert acked(offline, "r2") == {0} and "r2" in offline.status and "r1" not in offline.status
    assert any("RuntimeError" in r for _, _, r in offline.store.rejections())


def test_a_message_the_store_cannot_hold_holds_back_no_other(
    offline: GroundStation, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = offline.store.commit_batch

    def fails_for_r1(items: Any, rejections: Any = (), refused: Any = ()) -> Any:
        items = list(items)
        if any(robot_id == "r1" for robot_id, _, _ in items):
            raise sqlite3.OperationalError("disk I/O error")
        return real(items, rejections, refused)

    monkeypatch.setattr(offline.store, "commit_batch", fails_for_r1)
    offline._ingest(
        [records_message("r1", BOOT1, [record(0)]), records_message("r2", BOOT2, [record(0)])]
    )
    assert acked(offline, "r2") == {0}
    assert acked(offline, "r1") == set()  # not stored, not acknowledged: the robot resends it
    assert offline.store.count() == 1


def test_the_red_team_repro_on_the_real_broker(broker: Broker, ground: GroundStation) -> None:
    acks: list[bytes] = []
    r1, r2 = _client(broker, "r1"), _client(broker, "r2")
    for c in (r1, r2):
        assert not _connect(c, broker).is_failure
    r2.on_message = lambda c, u, m: acks.append(bytes(m.payload))
    r2.subscribe(schema.topic("r2", "ack"), qos=1)
    time.sleep(0.3)
    topic, payload = poison("r1")
    r1.publish(topic, payload, qos=1).wait_for_publish(5)
    for topic, payload in (
        records_message("r2", BOOT2, [record(0), record(1)]),
        status_message("r2", BOOT2),
    ):
        r2.publish(topic, payload, qos=1, retain=topic.endswith("status")).wait_for_publish(5)
    wait_for(lambda: bool(acks), 10, "r2's ack")
    wait_for(lambda: "r2" in ground.status, 10, "r2's status")
    assert schema.decode_ack(acks[0])["stored_sequence_ranges"] == [[0, 1]]
    assert any("5000 characters" in r for _, _, r in ground.store.rejections())
    for c in (r1, r2):
        c.loop_stop()
        c.disconnect()


# ---------------------------------------------------------------- F2: refused for good


def test_a_refused_record_is_recorded_once_and_acknowledged(offline: GroundStation) -> None:
    bad = record(1, speed_m_per_s=None)
    for _ in range(3):  # the robot's retransmissions
        offline._ingest([records_message("r1", BOOT1, [record(0), bad, record(2)])])
    assert acked(offline, "r1") == {0, 1, 2}
    assert offline.store.count() == 2
    reasons = [r for _, _, r in offline.store.rejections()]
    assert len(reasons) == 1 and "speed_m_per_s = null: not nullable" in reasons[0]
    assert offline.stats.rejected == 1
    # the highest contiguous sequence moves past the refused record
    client = offline._client
    assert isinstance(client, FakeClient)
    assert client.acks("r1")[-1]["highest_contiguous_sequence"] == 2


def test_refusal_log_lines_are_rate_limited(
    offline: GroundStation, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, "linewalk.edge.ground")
    for seq in range(100):
        offline._ingest([records_message("r1", BOOT1, [record(seq, speed_m_per_s=None)])])
    lines = [r for r in caplog.records if "refused" in r.getMessage()]
    assert len(lines) == offline._log_limit.per_window
    assert offline.stats.rejected == 100 and len(offline.store.rejections(1000)) == 100


def test_the_log_limiter_reports_what_it_held_back(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    limiter = LogLimiter(per_window=2, window_s=60.0, clock=lambda: now[0])
    assert [limiter.allow("r1") for _ in range(5)] == [True, True, False, False, False]
    assert limiter.allow("r2")  # another robot has its own budget
    now[0] = 61.0
    with caplog.at_level(logging.WARNING, "linewalk.edge.ground"):
        assert limiter.allow("r1")
    assert "3 more warnings about r1" in caplog.text


def test_the_robot_outbox_drops_a_record_the_station_refuses(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    box, link = robot(broker, tmp_path)
    try:
        box.append("telemetry", {**telemetry_fields(0), "speed_m_per_s": float("nan")}, 0.0)
        box.append("telemetry", telemetry_fields(1), 1.0)
        link.wake()
        wait_for(lambda: len(box) == 0, 20, "the outbox to be acknowledged")
        time.sleep(0.5)
        assert ground.store.count() == 1 and ground.stats.rejected == 1
        assert link.stats.published_records <= 3  # no retransmission storm
    finally:
        link.stop()
        box.close()


# ---------------------------------------------------------------- F10: the profile


def profile(**overrides: Any) -> bytes:
    body = {
        "schema_version": 1,
        "robot_id": "r1",
        "mission": "m",
        "horizontal_chainage_m": [0.0, 100.0, 200.0],
        "elevation_m": [10.0, 12.0, 11.0],
        "tower_horizontal_chainage_m": [0.0, 200.0],
        "tower_ids": ["T1", "T2"],
        **overrides,
    }
    return json.dumps(body).encode()


def test_a_profile_is_bounded_as_telemetry_is() -> None:
    assert schema.decode_profile(profile())["elevation_m"] == [10.0, 12.0, 11.0]
    for bad in (
        {"elevation_m": [10.0, 1e308, 11.0]},
        {"elevation_m": [10.0, -10_001.0, 11.0]},
        {"horizontal_chainage_m": [0.0, 2e6, 200.0]},
        {"horizontal_chainage_m": [-1.0, 100.0, 200.0]},
        {"tower_horizontal_chainage_m": [0.0, 1e9]},
        {
            "horizontal_chainage_m": [0.0] * (schema.MAX_PROFILE_POINTS + 1),
            "elevation_m": [0.0] * (schema.MAX_PROFILE_POINTS + 1),
        },
    ):
        with pytest.raises(schema.SchemaError, match="profile"):
            schema.decode_profile(profile(**bad))


# ---------------------------------------------------------------- F12: text


UNSAFE = "\u202eevil\x00\x1b[31m\u2066x\u2069\ud800\u200b"


def test_control_and_bidi_characters_are_replaced_in_every_text_a_robot_sends(
    offline: GroundStation,
) -> None:
    alarm = {
        "sequence": 0,
        "kind": "alarm",
        "time_s": 0.0,
        "wall_time_unix_s": time.time(),
        **ALARM,
        "reason": UNSAFE,
    }
    payload = json.dumps(
        {"schema_version": 1, "robot_id": "r1", "boot_id": BOOT1, "records": [alarm]}
    )  # json.dumps escapes every one of them as \uXXXX: the decoder must still catch them
    msg = schema.decode_records(payload.encode(), "r1")
    reason = msg.records[0]["reason"]
    assert reason == "\ufffdevil\ufffd\ufffd[31m\ufffdx\ufffd\ufffd\ufffd"
    assert len(reason) == len(UNSAFE)
    prof = schema.decode_profile(profile(mission=UNSAFE[:10], tower_ids=["T\u202e1", "T2"]))
    assert prof["mission"].count("\ufffd") == 3 and prof["tower_ids"][0] == "T\ufffd1"
    # stored as cleaned, acknowledged, and the snapshot serialises it
    offline._ingest([(schema.topic("r1", "records"), payload.encode())])
    assert acked(offline, "r1") == {0}
    (stored,) = offline.store.history("r1", "alarm", None, 10)
    assert stored["reason"] == reason


def test_printable_text_is_kept_as_it_is() -> None:
    from linewalk.edge.telemetry.fields import clean_text

    for text in ("Überhitzung am Mast T3 – ΔT 8 K", "温度", "tab-free text", "emoji 🔥"):
        assert clean_text(text) == text
