"""Signed commands: authenticity, replay, expiry; applied by the runtime (no broker needed)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from linewalk.core.mission import load_mission
from linewalk.edge.runtime.hardware import SimHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.telemetry.commands import CommandRejected, CommandVerifier, sign_command
from linewalk.edge.telemetry.outbox import Outbox

from .conftest import REFERENCE

KEY = bytes(range(32))
NOW = 1.8e9


def verifier(last: int = -1, now: float = NOW) -> CommandVerifier:
    stored: list[int] = []
    return CommandVerifier("r1", KEY, last, stored.append, lambda: now)


def test_signed_command_is_accepted_once() -> None:
    v = verifier()
    payload = sign_command(KEY, "r1", "resume", 5, now_unix_s=NOW)
    assert v.verify(payload).name == "resume"
    with pytest.raises(CommandRejected, match="replay: counter 5 <= last accepted 5"):
        v.verify(payload)


def test_a_replayed_stop_is_honoured_but_its_counter_is_not_kept_again() -> None:
    """Replaying a stop can only stop the robot again; the counter stays where it was."""
    v = verifier()
    payload = sign_command(KEY, "r1", "stop", 5, now_unix_s=NOW)
    assert v.verify(payload).kept_counter == 5
    again = v.verify(payload)
    assert again.name == "stop" and again.kept_counter is None and v.last_counter == 5


def _tamper(payload: bytes, **over: object) -> bytes:
    obj = json.loads(payload)
    obj.update(over)
    return json.dumps(obj).encode()


@pytest.mark.parametrize(
    "make, reason",
    [
        (lambda: sign_command(b"\x01" * 32, "r1", "stop", 9, now_unix_s=NOW), "bad signature"),
        (
            lambda: _tamper(sign_command(KEY, "r1", "resume", 9, now_unix_s=NOW), command="stop"),
            "bad signature",
        ),
        (
            lambda: _tamper(sign_command(KEY, "r1", "stop", 9, now_unix_s=NOW), counter=99),
            "bad signature",
        ),
        (
            lambda: _tamper(sign_command(KEY, "r1", "stop", 9, now_unix_s=NOW), hmac_sha256="00"),
            "bad signature",
        ),
        (lambda: sign_command(KEY, "r2", "stop", 9, now_unix_s=NOW), "for robot 'r2'"),
        (
            lambda: sign_command(KEY, "r1", "stop", 9, now_unix_s=NOW - 100, lifetime_s=30),
            "expired",
        ),
        (
            lambda: sign_command(KEY, "r1", "stop", 9, now_unix_s=NOW, lifetime_s=3600),
            "lifetime 3600 s exceeds",
        ),
        (lambda: sign_command(KEY, "r1", "resume", 9, now_unix_s=NOW + 600), "in the future"),
        (lambda: sign_command(KEY, "r1", "resume", 3, now_unix_s=NOW), "replay"),
        (
            lambda: sign_command(
                KEY, "r1", "stop", 9, now_unix_s=NOW, temperature_difference_limit_k=3.0
            ),
            "only with",
        ),
        (lambda: sign_command(KEY, "r1", "reboot", 9, now_unix_s=NOW), "expected one of"),
        (lambda: b"not json", "not JSON"),
        (lambda: b"{}" + b" " * 5000, "at most 4096"),
        (lambda: b'{"command":"stop"}', "missing field"),
    ],
)
def test_forged_replayed_expired_rejected(make, reason: str) -> None:  # type: ignore[no-untyped-def]
    v = verifier(last=5)
    with pytest.raises(CommandRejected) as info:
        v.verify(make())
    assert reason in info.value.reason
    assert v.last_counter == 5


@pytest.fixture
def runtime(tmp_path: Path) -> RobotRuntime:
    mission = load_mission(REFERENCE)
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    return RobotRuntime(
        mission, SimHardware(mission), box, "r1", command_key=KEY, speedup=0, max_time_s=200.0
    )


def _records(rt: RobotRuntime, kind: str) -> list[dict[str, object]]:
    return [
        r for r in (json.loads(p.body) for p in rt.outbox.pending(0, 100_000)) if r["kind"] == kind
    ]


def test_stop_brakes_to_standstill_and_holds_then_resume(runtime: RobotRuntime) -> None:
    runtime.max_time_s = 120.0
    runtime.run()
    moving = _records(runtime, "telemetry")[-1]
    assert moving["speed_m_per_s"] > 0.1
    runtime.on_command(sign_command(KEY, "r1", "stop", 1))
    runtime.max_time_s = 180.0
    runtime.run()
    after = _records(runtime, "telemetry")
    last = after[-1]
    assert last["speed_m_per_s"] == 0.0 and last["mode"] == "hold"
    assert last["safety"] == "operator_stop"
    held = [r for r in after if r["time_s"] > 150.0]
    assert all(r["position_m"] == held[0]["position_m"] for r in held)  # holds
    runtime.on_command(sign_command(KEY, "r1", "resume", 2))
    runtime.max_time_s = 260.0
    runtime.run()
    assert _records(runtime, "telemetry")[-1]["speed_m_per_s"] > 0.0
    results = _records(runtime, "command_result")
    assert [(r["command"], r["accepted"]) for r in results] == [("stop", True), ("resume", True)]
    alarms = [a["alarm"] for a in _records(runtime, "alarm")]
    assert "operator_stop" in alarms and "operator_resume" in alarms


def test_change_temperature_difference_limit(
    runtime: RobotRuntime, caplog: pytest.LogCaptureFixture
) -> None:
    runtime.max_time_s = 1.0
    runtime.on_command(
        sign_command(
            KEY, "r1", "set_temperature_difference_limit", 1, temperature_difference_limit_k=10.0
        )
    )
    runtime.run()
    params = runtime.controller.policy.params  # type: ignore[union-attr]
    assert params.temperature_difference_limit_k == 10.0
    assert params.temperature_difference_release_k == 6.0
    assert _records(runtime, "telemetry")[-1]["temperature_difference_limit_k"] == 10.0
    # below the release threshold: authentic but invalid, rejected with the reason
    runtime.on_command(
        sign_command(
            KEY, "r1", "set_temperature_difference_limit", 2, temperature_difference_limit_k=5.0
        )
    )
    runtime.max_time_s = 2.0
    with caplog.at_level(logging.WARNING):
        runtime.run()
    assert runtime.controller.policy.params.temperature_difference_limit_k == 10.0  # type: ignore[union-attr]
    result = _records(runtime, "command_result")[-1]
    assert result["accepted"] is False and "temperature_difference_release_k" in result["reason"]
    assert "rejected" in caplog.text


def test_every_rejection_is_logged_and_recorded(
    runtime: RobotRuntime, caplog: pytest.LogCaptureFixture
) -> None:
    good = sign_command(KEY, "r1", "resume", 10)
    with caplog.at_level(logging.WARNING, logger="linewalk.edge.runtime"):
        runtime.on_command(good)
        runtime.on_command(good)  # replay
        runtime.on_command(sign_command(b"\x02" * 32, "r1", "resume", 11))  # forged
        runtime.on_command(sign_command(KEY, "r1", "resume", 12, now_unix_s=1.7e9))  # expired
    assert runtime.stats.commands_rejected == 3
    assert caplog.text.count("rejected") == 3
    reasons = [r["reason"] for r in _records(runtime, "command_result")]
    assert any("replay" in r for r in reasons) and any("signature" in r for r in reasons)
    assert any("expired" in r for r in reasons)
    # the counter is durable: a fresh runtime on the same outbox refuses the replay too
    fresh = RobotRuntime(
        runtime.mission,
        SimHardware(runtime.mission),
        runtime.outbox,
        "r1",
        command_key=KEY,
        speedup=0,
    )
    fresh.on_command(good)
    assert fresh.stats.commands_rejected == 1


def test_an_operator_stop_survives_a_new_runtime_on_the_same_outbox(runtime: RobotRuntime) -> None:
    """The stop is durable as soon as it is accepted (before the loop applies it): a runtime
    opened on the outbox afterwards (a restart) starts held and says so, until a resume."""
    runtime.on_command(sign_command(KEY, "r1", "stop", 1))  # accepted, not yet applied
    restarted = RobotRuntime(
        runtime.mission,
        SimHardware(runtime.mission),
        runtime.outbox,
        "r1",
        command_key=KEY,
        speedup=0,
        max_time_s=60.0,
    )
    assert restarted.gate.stopped
    restarted.run()
    telemetry = [
        r for r in _records(restarted, "telemetry") if r["time_s"] > 0 and r["wall_time_unix_s"] > 0
    ]
    assert telemetry and all(
        r["safety"] == "operator_stop" and r["speed_m_per_s"] == 0.0 for r in telemetry
    )
    reasons = [a["reason"] for a in _records(restarted, "alarm") if a["alarm"] == "operator_stop"]
    assert any("before this start" in r for r in reasons), reasons
    restarted.on_command(sign_command(KEY, "r1", "resume", 2))
    again = RobotRuntime(
        runtime.mission,
        SimHardware(runtime.mission),
        runtime.outbox,
        "r1",
        command_key=KEY,
        speedup=0,
    )
    assert not again.gate.stopped
