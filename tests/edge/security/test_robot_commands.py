"""Issue 25, the robot's side of commands signed with a leaked or misused key (rows 1, 8 and 11
of the issue's table): the counter cannot be jammed and the operator's stop always gets through;
the robot checks every value it applies against its own range; what it accepted survives its
restart and is reported in its status. The runtime runs on the simulated plant, in-process."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from linewalk.core.mission import load_mission
from linewalk.edge.runtime.hardware import SimHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.runtime.operator import COMMAND_COUNTER_KEY
from linewalk.edge.telemetry.commands import CommandRanges, counter_at, sign_command
from linewalk.edge.telemetry.outbox import Outbox

from .conftest import probe

REFERENCE = Path(__file__).resolve().parents[3] / "examples" / "reference-114-119.toml"
KEY = bytes(range(32))
JAM = 2**62


def _runtime(outbox: Outbox, **options: object) -> RobotRuntime:
    mission = load_mission(REFERENCE)
    return RobotRuntime(
        mission,
        SimHardware(mission),
        outbox,
        "r1",
        command_key=KEY,
        speedup=0,
        max_time_s=1.0,
        **options,  # type: ignore[arg-type]
    )


@pytest.fixture
def outbox(tmp_path: Path) -> Outbox:
    return Outbox(str(tmp_path / "outbox.db"), fsync="normal")


def _results(outbox: Outbox) -> list[tuple[str, int, bool, str]]:
    rows = (json.loads(p.body) for p in outbox.pending(0, 1_000_000))
    return [
        (r["command"], r["counter"], r["accepted"], r["reason"])
        for r in rows
        if r["kind"] == "command_result"
    ]


def _ground_counter() -> int:
    """The counter the ground station issues: its wall clock in milliseconds."""
    return counter_at(time.time())


def test_a_jammed_counter_cannot_keep_the_stop_from_the_robot(outbox: Outbox) -> None:
    """Row 1: one command signed with the robot's key and a counter of 2**62 made the robot
    refuse every later command as a replay, the operator's stop included, across restarts.
    Now the jam is refused (the counter is beyond its issue time), a stop carrying it is
    honoured without keeping it, and the ground's next stop and resume get through, also after
    a restart."""
    runtime = _runtime(outbox)
    runtime.on_command(sign_command(KEY, "r1", "resume", JAM))  # the jam attempt
    runtime.on_command(sign_command(KEY, "r1", "stop", JAM))  # a stop with a jammed counter
    runtime.run()
    assert runtime.gate.stopped
    assert outbox.get_meta(COMMAND_COUNTER_KEY, -1) < JAM
    runtime.on_command(sign_command(KEY, "r1", "resume", _ground_counter()))
    runtime.max_time_s = 2.0
    runtime.run()
    assert not runtime.gate.stopped
    restarted = _runtime(outbox)
    restarted.on_command(sign_command(KEY, "r1", "stop", _ground_counter() + 1))
    restarted.run()
    results = _results(outbox)
    probe(
        "counter_jam",
        "resume and stop with counter 2**62, then the ground's resume, a restart, its stop",
        "; ".join(f"{c} {n}: {'accepted' if a else 'rejected: ' + r}" for c, n, a, r in results),
    )
    assert restarted.gate.stopped
    assert [(c, a) for c, _, a, _ in results] == [
        ("resume", False),
        ("stop", True),
        ("resume", True),
        ("stop", True),
    ]
    assert "beyond its issue time" in results[0][3]


def test_a_counter_jammed_before_this_fix_is_lowered_and_the_stop_gets_through(
    outbox: Outbox,
) -> None:
    """Row 1, the durable side: an outbox that already holds the jammed counter (stored by a
    robot before this fix). The stop is honoured at once, and the counter is lowered to the
    robot's clock, so the ground's resume works again."""
    outbox.set_meta(COMMAND_COUNTER_KEY, JAM)
    runtime = _runtime(outbox)
    runtime.on_command(sign_command(KEY, "r1", "stop", _ground_counter()))
    runtime.run()
    assert runtime.gate.stopped
    runtime.on_command(sign_command(KEY, "r1", "resume", _ground_counter() + 1))
    runtime.max_time_s = 2.0
    runtime.run()
    assert not runtime.gate.stopped
    assert [a for _, _, a, _ in _results(outbox)] == [True, True]


def test_a_replayed_resume_is_refused_but_a_replayed_stop_stops_again(outbox: Outbox) -> None:
    """Row 1: honouring a stop whatever its counter must not open replays of a resume."""
    runtime = _runtime(outbox)
    stop = sign_command(KEY, "r1", "stop", _ground_counter())
    resume = sign_command(KEY, "r1", "resume", _ground_counter() + 1)
    for payload in (stop, resume, resume, stop):
        runtime.on_command(payload)
    runtime.run()
    results = sorted((c, a) for c, _, a, _ in _results(outbox))  # refusals are recorded at once
    assert results == [("resume", False), ("resume", True), ("stop", True), ("stop", True)]
    assert runtime.gate.stopped


@pytest.mark.parametrize("value_k", [100.0, 20.5, 1.5])
def test_the_robot_refuses_a_signed_value_outside_its_own_range(
    outbox: Outbox, value_k: float
) -> None:
    """Row 8: a validly signed ΔT_max of 100 K was applied (the ground allows 2-20 K, the robot
    checked only > 0 and <= 100). The robot checks it against its own range, the one the
    ground shows (CommandRanges)."""
    runtime = _runtime(outbox)
    before = runtime.operator.temperature_difference_limit_k()
    runtime.on_command(
        sign_command(
            KEY,
            "r1",
            "set_temperature_difference_limit",
            _ground_counter(),
            temperature_difference_limit_k=value_k,
        )
    )
    runtime.run()
    (result,) = _results(outbox)
    probe("robot_range", f"a signed ΔT_max of {value_k:g} K", f"{result}")
    assert result[2] is False and "expected 2 to 20 K (this robot's range)" in result[3]
    assert runtime.operator.temperature_difference_limit_k() == before == 8.0


def test_the_robot_range_is_its_own(outbox: Outbox) -> None:
    """Row 8: a robot configured narrower refuses a value its ground would send."""
    ranges = CommandRanges(
        temperature_difference_limit_min_k=6.0, temperature_difference_limit_max_k=12.0
    )
    runtime = _runtime(outbox, command_ranges=ranges)
    runtime.on_command(
        sign_command(
            KEY,
            "r1",
            "set_temperature_difference_limit",
            _ground_counter(),
            temperature_difference_limit_k=15.0,
        )
    )
    runtime.run()
    assert "expected 6 to 12 K" in _results(outbox)[0][3]
    assert runtime.operator.settings()["temperature_difference_limit_max_k"] == 12.0


def test_an_accepted_setting_survives_a_restart_and_is_reported(outbox: Outbox) -> None:
    """Row 11: ΔT_max 20 K accepted, then the robot restarted and ran with the mission's 8 K
    while the audit log showed 20 K. Now the robot restarts with 20 K, its telemetry and its
    status say so."""
    runtime = _runtime(outbox)
    runtime.on_command(
        sign_command(
            KEY,
            "r1",
            "set_temperature_difference_limit",
            _ground_counter(),
            temperature_difference_limit_k=20.0,
        )
    )
    runtime.run()
    assert _results(outbox)[0][2] is True
    restarted = _runtime(outbox)
    restarted.run()
    last = [
        json.loads(p.body)
        for p in outbox.pending(0, 1_000_000)
        if json.loads(p.body)["kind"] == "telemetry"
    ][-1]
    settings = restarted.operator.settings()
    probe(
        "setting_restart",
        "ΔT_max 20 K accepted, then a new runtime on the same outbox",
        f"telemetry ΔT_max {last['temperature_difference_limit_k']} K, status {settings}",
    )
    assert restarted.operator.temperature_difference_limit_k() == 20.0
    assert last["temperature_difference_limit_k"] == 20.0
    assert settings == {
        "operator_stop": False,
        "temperature_difference_limit_k": 20.0,
        "temperature_difference_limit_min_k": 2.0,
        "temperature_difference_limit_max_k": 20.0,
    }
