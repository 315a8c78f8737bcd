"""The broker side: a robot cannot take the ground station's client id (the broker binds every
client id to its user name), and an operator stop survives a robot kill -9 and restart."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import pytest
from telemetry.conftest import REFERENCE, start_robot

from linewalk.edge.ground.station import GroundStation

from .conftest import Broker, elapsed, probe, python_cli, wait_for


@pytest.mark.slow
def test_a_robot_cannot_take_the_ground_stations_client_id(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    before = ground.stats.broker_disconnects
    outcomes = []
    for client_id in ("ground", "ground-station", "ground-cli"):
        peer = broker.raw_client("r1", client_id=client_id)
        result: list[object] = []
        peer.on_connect = lambda c, u, f, rc, p, result=result: result.append(rc)
        peer.connect("127.0.0.1", broker.port)
        peer.loop_start()
        wait_for(lambda result=result: bool(result), 5, "CONNACK")
        time.sleep(1.0)  # a takeover would have disconnected the station by now
        peer.loop_stop()
        peer.disconnect()
        outcomes.append((client_id, str(result[0])))
    link, rt, worker = start_robot(broker, tmp_path / "r1.db")
    wait_for(lambda: ground.store.count("telemetry") > 5, 20, "records after the attempts")
    rt.stop()
    worker.join(10)
    link.stop()
    log = (broker.directory / "mosquitto.log").read_text()
    connected_as = sorted(
        {
            line.split(" as ")[1].split(" ")[0]
            for line in log.splitlines()
            if "New client connected" in line and " u'r1'" in line
        }
    )
    probe(
        "client_id_takeover",
        "r1's credentials with client ids " + ", ".join(c for c, _ in outcomes),
        f"the broker connected them as {connected_as}; "
        f"ground station disconnects {ground.stats.broker_disconnects - before}, still "
        f"connected {ground.connected}, records stored afterwards "
        f"{ground.store.count('telemetry')}",
    )
    assert ground.stats.broker_disconnects == before and ground.connected
    assert connected_as == ["r1"]


def _robot(broker: Broker, outbox: Path, log: Path) -> subprocess.Popen[bytes]:
    return python_cli(
        "robot",
        "--backend",
        "sim",
        "--mission",
        str(REFERENCE),
        "--speedup",
        "4",
        "--bundle",
        str(broker.bundle("r1")),
        "--broker-port",
        str(broker.port),
        "--outbox",
        str(outbox),
        "--max-time-s",
        "100000",
        "--log-level",
        "INFO",
        stdout=subprocess.DEVNULL,
        stderr=open(log, "ab"),
    )


def _boot_telemetry(ground: GroundStation, boot: str) -> list[dict[str, object]]:
    return [r for r in ground.store.history("r1", "telemetry") if r["boot_id"] == boot]


@pytest.mark.slow
def test_an_operator_stop_survives_kill_9_and_restart(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    outbox, log = tmp_path / "r1-outbox.db", tmp_path / "robot.log"
    robot = _robot(broker, outbox, log)
    wait_for(
        lambda: any(
            (r["speed_m_per_s"] or 0) > 0.1 for r in ground.store.latest("r1", "telemetry", 5)
        ),
        30,
        "the robot moving",
    )
    ground.send_command("r1", "stop")
    wait_for(
        lambda: ground.store.latest("r1", "telemetry", 1)[0]["mode"] == "hold",
        30,
        "the robot held after the stop",
    )
    first_boot = ground.store.latest("r1", "telemetry", 1)[0]["boot_id"]
    robot.send_signal(signal.SIGKILL)
    robot.wait(10)
    with sqlite3.connect(str(outbox)) as db:
        kept = dict(db.execute("SELECT key, value FROM meta").fetchall())
    restart = time.monotonic()
    robot = _robot(broker, outbox, log)
    wait_for(lambda: len(ground.store.boots("r1")) == 2, 30, "the second boot's records")
    second_boot = ground.store.boots("r1")[-1]
    time.sleep(3.0)  # the runtime at 4 × real time would have gone 12 s of mission by now
    held = _boot_telemetry(ground, second_boot)
    alarms = [a for a in ground.store.history("r1", "alarm") if a["boot_id"] == second_boot]
    counter = ground.send_command("r1", "resume")
    wait_for(
        lambda: (_boot_telemetry(ground, second_boot)[-1]["speed_m_per_s"] or 0) > 0.1,
        30,
        "the robot moving after the resume",
    )
    moving = _boot_telemetry(ground, second_boot)[-1]
    robot.terminate()
    robot.wait(20)
    answer = next(c for c in ground.store.commands("r1") if c["counter"] == counter)
    probe(
        "stop_survives_restart",
        "stop, then kill -9 of the robot process and a restart on the same outbox",
        f"outbox kept {kept}; the new boot sent {len(held)} records over "
        f"{elapsed(restart):.0f} s, all safety={sorted({r['safety'] for r in held})} speed "
        f"max {max(abs(r['speed_m_per_s']) for r in held):.2f} m/s, alarm "  # type: ignore[arg-type]
        f"{[a['reason'] for a in alarms if a['alarm'] == 'operator_stop']}; after an "
        f"authenticated resume ({answer['outcome']}): speed {moving['speed_m_per_s']:.2f} m/s,"
        f" safety {moving['safety']}",
    )
    assert first_boot != second_boot and kept.get("operator_stop") == 1
    assert len(held) > 10
    assert all(r["safety"] == "operator_stop" and r["speed_m_per_s"] == 0.0 for r in held)
    assert any("before this start" in a["reason"] for a in alarms)
    assert answer["outcome"] == "accepted" and moving["safety"] == "run"
    assert "operator stop is in force" in log.read_text()
    json.dumps(held)  # plain data, printed above
