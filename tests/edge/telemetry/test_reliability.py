"""Reliability on a real Mosquitto on loopback: each test reports sent / stored / lost /
duplicates / rejected and asserts nothing acknowledged is lost, no duplicate is stored, no forged
or replayed command is accepted, and nothing crashed."""

from __future__ import annotations

import json
import random
import signal
import sqlite3
import subprocess
import threading
import time
from pathlib import Path

import paho.mqtt.client as mqtt
import pytest

from linewalk.edge.ground.station import GroundStation
from linewalk.edge.telemetry import schema
from linewalk.edge.telemetry.link import RobotLink
from linewalk.edge.telemetry.outbox import Outbox

from .conftest import REFERENCE, Broker, Proxy, python_cli, report, start_robot, wait_for, wait_port

ALARM = {"alarm": "overspeed", "reason": "test alarm", "position_m": 1.0}


def telemetry_fields(i: int) -> dict[str, object]:
    return {
        "position_m": float(i % 1000),
        "horizontal_chainage_m": 0.0,
        "elevation_m": 0.0,
        "span_index": 0,
        "speed_m_per_s": 0.5,
        "mode": "brake",
        "safety": "run",
        "binding": "",
        "front_share": 0.5,
        "rear_duty": 0.2,
        "armature_current_front_a": 1.0,
        "armature_current_rear_a": 1.0,
        "estimated_winding_temperature_front_c": 50.0,
        "estimated_winding_temperature_rear_c": 49.0,
        "measured_flange_temperature_front_c": 45.0,
        "measured_flange_temperature_rear_c": 44.0,
        "winding_temperature_difference_k": 1.0,
        "winding_stop_c": 150.0,
        "flange_stop_c": 80.0,
        "temperature_difference_limit_k": 8.0,
        "state_of_charge": 0.8,
        "battery_voltage_v": 25.0,
    }


class Producer:
    """Appends records to the outbox at a steady rate on its own thread (the control loop)."""

    def __init__(
        self,
        outbox: Outbox,
        link: RobotLink,
        per_tick: int = 10,
        tick_s: float = 0.01,
        alarm_every: int = 50,
    ) -> None:
        self.outbox, self.link = outbox, link
        self.per_tick, self.tick_s, self.alarm_every = per_tick, tick_s, alarm_every
        self._stop = threading.Event()
        self.ticks = 0
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            items = [
                ("telemetry", telemetry_fields(i), float(self.ticks)) for i in range(self.per_tick)
            ]
            if self.ticks % self.alarm_every == 0:
                items.append(("alarm", ALARM, float(self.ticks)))
            self.outbox.append_many(items)
            self.link.wake()
            self.ticks += 1
            time.sleep(self.tick_s)

    def start(self) -> Producer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def robot(
    broker: Broker,
    tmp_path: Path,
    port: int | None = None,
    budget: int = 200_000,
    name: str = "outbox.db",
) -> tuple[Outbox, RobotLink]:
    box = Outbox(str(tmp_path / name), budget_records=budget, fsync="normal")
    link = RobotLink("r1", box, broker.address("r1", port), retransmit_s=2.0)
    link.start()
    return box, link


def stored_keys(db_path: Path | str, robot_id: str = "r1") -> list[tuple[str, int]]:
    with sqlite3.connect(str(db_path)) as db:
        return [
            (b, s)
            for b, s in db.execute(
                "SELECT boot_id, sequence FROM records WHERE robot_id = ?", (robot_id,)
            )
        ]


def audit(
    name: str,
    sent: set[tuple[str, int]],
    stored: list[tuple[str, int]],
    remaining: set[tuple[str, int]],
    dropped: int = 0,
    rejected: int = 0,
    received_duplicates: int | None = None,
    **extra: object,
) -> None:
    stored_set = set(stored)
    duplicates_stored = len(stored) - len(stored_set)
    lost = len(sent - stored_set - remaining) - dropped
    report(
        name,
        sent=len(sent),
        stored=len(stored_set),
        lost=lost,
        duplicates=duplicates_stored,
        rejected=rejected,
        duplicates_received_and_dropped=received_duplicates,
        dropped_by_policy=dropped,
        **extra,
    )
    assert duplicates_stored == 0
    assert not remaining, f"{len(remaining)} records never acknowledged"
    assert lost == 0
    assert stored_set <= sent


def sent_keys(box: Outbox) -> set[tuple[str, int]]:
    return {(box.boot_id, s) for s in range(box.next_sequence)}


def drain(box: Outbox, timeout_s: float = 30.0) -> None:
    wait_for(lambda: len(box) == 0, timeout_s, "the outbox to be acknowledged")


# ---------------------------------------------------------------- delivery


def test_end_to_end_delivery(broker: Broker, ground: GroundStation, tmp_path: Path) -> None:
    box, link = robot(broker, tmp_path)
    producer = Producer(box, link).start()
    time.sleep(2.0)
    producer.stop()
    drain(box)
    link.stop()
    audit(
        "end_to_end",
        sent_keys(box),
        stored_keys(ground.store.path),
        set(box.all_keys()),
        received_duplicates=ground.stats.duplicates,
    )
    alarms = ground.store.count("alarm")
    assert alarms == producer.ticks // 50 + (1 if producer.ticks % 50 else 0)


def test_a_lost_batch_is_resent_while_later_ones_are_acknowledged(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    """The ground station loses some messages after the broker handed them over (as when it
    dies between PUBACK and commit) while it goes on acknowledging later ones."""
    ingest = ground._ingest
    lost_messages = []

    def lossy(items: list[tuple[str, bytes]]) -> None:
        if len(lost_messages) < 3 and items and items[0][0].endswith("/records"):
            lost_messages.append(len(items))
            return
        ingest(items)

    ground._ingest = lossy  # type: ignore[method-assign]
    box, link = robot(broker, tmp_path)
    producer = Producer(box, link).start()
    time.sleep(1.0)
    producer.stop()
    drain(box, 20)
    link.stop()
    audit(
        "lost_after_puback",
        sent_keys(box),
        stored_keys(ground.store.path),
        set(box.all_keys()),
        retransmits=link.stats.retransmits,
        messages_lost_at_ground=len(lost_messages),
    )
    assert len(lost_messages) == 3 and link.stats.retransmits >= 1


@pytest.mark.slow
@pytest.mark.parametrize("how", ["graceful", "kill9"])
def test_broker_restarted(broker: Broker, ground: GroundStation, tmp_path: Path, how: str) -> None:
    box, link = robot(broker, tmp_path)
    producer = Producer(box, link).start()
    time.sleep(1.0)
    broker.stop() if how == "graceful" else broker.kill()
    time.sleep(1.5)  # the robot keeps appending to its outbox meanwhile
    broker.start()
    time.sleep(1.0)
    producer.stop()
    drain(box, 40)
    link.stop()
    audit(
        f"broker_{how}",
        sent_keys(box),
        stored_keys(ground.store.path),
        set(box.all_keys()),
        received_duplicates=ground.stats.duplicates,
        reconnects=link.stats.connects - 1,
        retransmits=link.stats.retransmits,
    )
    assert link.stats.connects >= 2


@pytest.mark.slow
def test_link_cut_and_restored(
    broker: Broker, ground: GroundStation, proxy: Proxy, tmp_path: Path
) -> None:
    box, link = robot(broker, tmp_path, port=proxy.port)
    producer = Producer(box, link).start()
    wait_for(lambda: link.connected, 10, "the robot to connect")
    for _ in range(3):
        time.sleep(0.7)
        proxy.cut()
        wait_for(lambda: not link.connected, 10, "the link to drop")
        time.sleep(1.0)  # the robot keeps appending to its outbox meanwhile
        proxy.restore()
        wait_for(lambda: link.connected, 10, "the link to come back")
    time.sleep(0.5)
    producer.stop()
    drain(box, 40)
    link.stop()
    audit(
        "link_cut",
        sent_keys(box),
        stored_keys(ground.store.path),
        set(box.all_keys()),
        received_duplicates=ground.stats.duplicates,
        reconnects=link.stats.connects - 1,
    )
    assert link.stats.connects >= 4


def test_outage_longer_than_the_outbox_budget(
    broker: Broker, ground: GroundStation, proxy: Proxy, tmp_path: Path
) -> None:
    box, link = robot(broker, tmp_path, port=proxy.port, budget=500)
    wait_for(lambda: link.connected, 10, "the robot to connect")
    proxy.cut()
    wait_for(lambda: not link.connected, 10, "the link to drop")
    sent_alarms = 0
    for tick in range(300):  # 3000 telemetry records and 30 alarms while the link is down
        items = [("telemetry", telemetry_fields(i), float(tick)) for i in range(10)]
        if tick % 10 == 0:
            items.append(("alarm", ALARM, float(tick)))
            sent_alarms += 1
        box.append_many(items)
    assert len(box) <= 500 + sent_alarms + 5
    proxy.restore()
    drain(box, 40)
    link.stop()
    keys = stored_keys(ground.store.path)
    stored_alarms = ground.store.history("r1", "alarm")
    test_alarms = [a for a in stored_alarms if a["alarm"] == "overspeed"]
    drop_alarms = [a for a in stored_alarms if a["alarm"] == "telemetry_dropped"]
    audit(
        "outage_over_budget",
        sent_keys(box),
        keys,
        set(box.all_keys()),
        dropped=box.dropped,
        received_duplicates=ground.stats.duplicates,
        alarms_sent=sent_alarms,
        alarms_stored=len(test_alarms),
    )
    assert len(test_alarms) == sent_alarms  # alarms are never dropped
    assert drop_alarms and box.dropped >= 2500
    telemetry = ground.store.history("r1", "telemetry")
    # each record carries the count dropped before it was appended
    assert box.dropped - 11 <= telemetry[-1]["dropped_record_count"] <= box.dropped
    # the oldest telemetry went first: what is stored is the newest
    assert min(r["sequence"] for r in telemetry) > box.dropped - 100


# ---------------------------------------------------------------- processes killed


def _serve(broker: Broker, tmp_path: Path) -> subprocess.Popen[bytes]:
    return python_cli(
        "ground",
        "serve",
        "--config",
        str(broker.layout.config),
        "--log-level",
        "WARNING",
        stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "ground.log", "ab"),
    )


@pytest.mark.slow
def test_ground_station_killed(broker: Broker, tmp_path: Path) -> None:
    db = broker.layout.root / "ground.db"
    station = _serve(broker, tmp_path)
    box, link = robot(broker, tmp_path)
    producer = Producer(box, link).start()
    rng = random.Random(3)
    kills = 0
    for _ in range(3):
        time.sleep(rng.uniform(0.4, 1.2))
        station.send_signal(signal.SIGKILL)
        station.wait()
        kills += 1
        time.sleep(0.5)
        station = _serve(broker, tmp_path)
    time.sleep(0.5)
    producer.stop()
    drain(box, 40)
    link.stop()
    station.terminate()
    assert station.wait(10) == 0
    audit(
        "ground_killed",
        sent_keys(box),
        stored_keys(db),
        set(box.all_keys()),
        kills=kills,
        retransmits=link.stats.retransmits,
    )


def _robot_process(broker: Broker, tmp_path: Path, max_time_s: float) -> subprocess.Popen[bytes]:
    return python_cli(
        "robot",
        "--backend",
        "sim",
        "--mission",
        str(REFERENCE),
        "--speedup",
        "100",
        "--bundle",
        str(broker.bundle("r1")),
        "--broker-port",
        str(broker.port),
        "--outbox",
        str(tmp_path / "rb.db"),
        "--max-time-s",
        str(max_time_s),
        "--retransmit-s",
        "2",
        "--log-level",
        "WARNING",
        stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "robot.log", "ab"),
    )


@pytest.mark.slow
def test_robot_process_killed_at_random_points(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    rng = random.Random(7)
    kills = 0
    outbox_db = tmp_path / "rb.db"

    def boots_started() -> int:
        if not outbox_db.exists():
            return 0
        try:
            with sqlite3.connect(str(outbox_db), timeout=5) as db:
                return int(db.execute("SELECT COUNT(*) FROM boots").fetchone()[0])
        except sqlite3.OperationalError:  # not created yet
            return 0

    for k in range(4):
        proc = _robot_process(broker, tmp_path, 10_000)
        wait_for(lambda k=k: boots_started() > k, 30, "the robot process to open its outbox")
        time.sleep(rng.uniform(0.05, 1.5))  # anywhere in its run: sending, appending, both
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
    proc = _robot_process(broker, tmp_path, 200)  # a last run that ends and flushes
    assert proc.wait(60) == 0
    keys = stored_keys(ground.store.path)
    box = Outbox(str(tmp_path / "rb.db"))
    remaining = {k for k in box.all_keys() if k[0] != box.boot_id}
    boots: dict[str, list[int]] = {}
    for b, s in keys:
        boots.setdefault(b, []).append(s)
    # every boot's records are contiguous from 0: what a killed process committed arrived
    sent = {(b, s) for b, seqs in boots.items() for s in range(max(seqs) + 1)}
    audit(
        "robot_killed",
        sent,
        keys,
        remaining,
        kills=kills,
        boots=len(boots),
        received_duplicates=ground.stats.duplicates,
    )
    assert 2 <= len(boots) <= kills + 1  # a boot killed before its first record sends none


# ---------------------------------------------------------------- hostile input


def _client(broker: Broker, user: str, password: str | None = None) -> mqtt.Client:
    return broker.raw_client(user, password)


def _connect(c: mqtt.Client, broker: Broker) -> mqtt.ReasonCode | None:
    result: list[mqtt.ReasonCode] = []
    c.on_connect = lambda cl, u, f, rc, p: result.append(rc)
    c.connect("127.0.0.1", broker.port)
    c.loop_start()
    wait_for(lambda: bool(result), 5, "CONNACK")
    return result[0]


def test_malformed_oversized_and_forged_payloads(broker: Broker, ground: GroundStation) -> None:
    c = _client(broker, "r1")
    assert not _connect(c, broker).is_failure
    boot = "a" * 32
    good = {"sequence": 0, "kind": "alarm", "time_s": 0.0, "wall_time_unix_s": time.time(), **ALARM}
    t = schema.topic("r1", "records")
    envelope = {"schema_version": 1, "robot_id": "r1", "boot_id": boot}
    bad_payloads = [
        b"",
        b"garbage",
        b"\xff" * 10,
        b"[]",
        b"{}",
        json.dumps({**envelope, "records": "x"}).encode(),
        json.dumps({**envelope, "robot_id": "r2", "records": [good]}).encode(),  # forged id
        json.dumps({**envelope, "schema_version": 0, "records": [good]}).encode(),
        b" " * (schema.MAX_RECORDS_MESSAGE_BYTES + 10),  # oversized for the schema
        json.dumps({**envelope, "records": [{**good, "sequence": 1, "position_km": 1.0}]}).encode(),
        json.dumps({**envelope, "records": [{**good, "sequence": 2, "time_s": "now"}]}).encode(),
        json.dumps({**envelope, "records": [{**good, "sequence": 3, "kind": "evil"}]}).encode(),
        b'{"schema_version":1,"robot_id":"r1","boot_id":"'
        + boot.encode()
        + b'","records":[{"sequence":4,"kind":"alarm","time_s":NaN}]}',
        b"[" * 100_000,  # deep nesting
    ]
    for p in bad_payloads:
        c.publish(t, p, qos=1).wait_for_publish(5)
    c.publish(schema.topic("r1", "status"), b"{bad", qos=1).wait_for_publish(5)
    c.publish(t, json.dumps({**envelope, "records": [good]}).encode(), qos=1).wait_for_publish(5)
    wait_for(lambda: ground.store.count() == 1, 10, "the valid record")
    wait_for(lambda: ground.stats.rejected >= len(bad_payloads) + 1, 10, "the rejections")
    # too large for the broker itself: it closes the sender's connection, nothing arrives
    c.publish(t, b" " * 400_000, qos=1)
    time.sleep(0.5)
    c.loop_stop()
    reasons = [r for _, _, r in ground.store.rejections(100)]
    report(
        "malformed_payloads",
        sent=len(bad_payloads) + 2,
        stored=ground.store.count(),
        lost=0,
        duplicates=0,
        rejected=ground.stats.rejected,
    )
    assert ground.store.count() == 1 and ground.stats.rejected == len(bad_payloads) + 1
    assert any("does not match the topic" in r for r in reasons)
    assert any("at most 262144" in r for r in reasons)
    assert any("unknown field 'position_km'" in r for r in reasons)
    assert ground.connected  # still alive


def test_broker_security(broker: Broker, ground: GroundStation) -> None:
    assert _connect(_client(broker, "r1", "wrong-password"), broker).is_failure
    assert _connect(broker.raw_client(""), broker).is_failure  # anonymous
    # r2 tries to publish as r1, to forge an ack for itself and to read r1's commands
    r2 = _client(broker, "r2")
    got: list[str] = []
    r2.on_message = lambda c, u, m: got.append(m.topic)
    assert not _connect(r2, broker).is_failure
    r2.subscribe(
        [
            (schema.topic("r1", "command"), 1),
            (schema.topic("r1", "ack"), 1),
            (schema.topic("r1", "records"), 1),
        ]
    )
    boot = "b" * 32
    rec = {"sequence": 0, "kind": "alarm", "time_s": 0.0, "wall_time_unix_s": time.time(), **ALARM}
    forged = json.dumps(
        {"schema_version": 1, "robot_id": "r1", "boot_id": boot, "records": [rec]}
    ).encode()
    r2.publish(schema.topic("r1", "records"), forged, qos=1).wait_for_publish(5)
    r2.publish(schema.topic("r2", "ack"), b"{}", qos=1).wait_for_publish(5)
    r2.publish(schema.topic("r2", "command"), b"{}", qos=1).wait_for_publish(5)
    ground.send_command("r1", "stop")
    time.sleep(1.0)
    r2.loop_stop()
    report(
        "broker_acl",
        sent=4,
        stored=ground.store.count(),
        lost=0,
        duplicates=0,
        rejected=4 - ground.store.count(),
    )
    assert ground.store.count() == 0 and got == []


def test_commands_over_mqtt(broker: Broker, ground: GroundStation, tmp_path: Path) -> None:
    from linewalk.edge.telemetry.commands import sign_command

    link, rt, worker = start_robot(broker, tmp_path / "rt.db", retransmit_s=2.0)
    box = rt.outbox
    wait_for(lambda: link.connected, 10, "the robot link")
    time.sleep(0.5)
    # a hostile ground-side client (it has the command sender's broker password, not r1's key)
    evil = _client(broker, "ground-cli")
    assert not _connect(evil, broker).is_failure
    ct = schema.topic("r1", "command")
    key = broker.key("r1")
    forged = sign_command(b"\x00" * 32, "r1", "stop", 10**15)
    expired = sign_command(key, "r1", "stop", 10**15 + 1, now_unix_s=time.time() - 600)
    evil.publish(ct, forged, qos=1).wait_for_publish(5)
    evil.publish(ct, expired, qos=1).wait_for_publish(5)
    evil.publish(ct, b"\x00garbage" * 1000, qos=1).wait_for_publish(5)
    ground.send_command("r1", "stop")
    wait_for(lambda: rt.gate.stopped, 10, "the stop to be applied")
    resumed = ground.send_command("r1", "resume")
    wait_for(lambda: not rt.gate.stopped, 10, "the resume")
    ground.send_command("r1", "set_temperature_difference_limit", 9.5)
    wait_for(
        lambda: rt.controller.policy.params.temperature_difference_limit_k == 9.5,  # type: ignore[union-attr]
        10,
        "ΔT_max to change",
    )
    # replay the captured resume after a new stop: refused (a replayed stop would be honoured,
    # harmlessly: issue 25 row 1)
    ground.send_command("r1", "stop")
    wait_for(lambda: rt.gate.stopped, 10, "the second stop")
    replay = sign_command(key, "r1", "resume", resumed)  # same counter, even freshly signed
    evil.publish(ct, replay, qos=1).wait_for_publish(5)
    wait_for(lambda: rt.stats.commands_rejected >= 4, 10, "the rejections")
    rt.stop()
    worker.join(10)
    drain(box, 20)
    link.stop()
    evil.loop_stop()
    results = ground.store.history("r1", "command_result")
    accepted = [r["command"] for r in results if r["accepted"]]
    rejected = [r["reason"] for r in results if not r["accepted"]]
    report(
        "commands",
        sent=8,
        stored=len(results),
        lost=8 - len(results),
        duplicates=0,
        rejected=len(rejected),
        accepted=len(accepted),
    )
    assert accepted == ["stop", "resume", "set_temperature_difference_limit", "stop"]
    assert len(rejected) == 4 and rt.gate.stopped
    assert any("not JSON" in r or "at most 4096" in r for r in rejected)
    assert any("signature" in r for r in rejected) and any("expired" in r for r in rejected)
    assert any("replay" in r for r in rejected)
    assert wait_port(broker.port) is None
