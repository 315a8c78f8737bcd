"""A bad wheel-encoder reading on the robot runtime: a named ``hardware_fault``, a clamped hold,
the outputs safe, records the station accepts; and on any exit of ``linewalk robot`` the outputs
go safe (red-team findings F1-F3)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from linewalk.core.interface import Command, Measurement
from linewalk.core.mission import load_mission
from linewalk.edge.runtime.hardware import LinuxHardware, SimHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.runtime.plausibility import MeasurementCheck
from linewalk.edge.telemetry.outbox import Outbox
from linewalk.edge.telemetry.schema import validate_record

from .conftest import REFERENCE
from .test_hardware import fake_sysfs
from .test_robot_exit import outputs_safe

SPEED_FILE = "sys/bus/iio/devices/iio:device0/in_speed_raw"  # raw × 0.001 = m/s


class Poisoned:
    """A hardware layer whose encoder file reads ``texts[i]`` from ``at_s`` on (one per step,
    the last kept)."""

    def __init__(self, hw: LinuxHardware, root: Path, at_s: float, texts: list[str]) -> None:
        self.hw, self.file, self.at_s, self.texts = hw, root / SPEED_FILE, at_s, texts
        self.poisoned = 0

    def measure(self, t_s: float) -> Measurement:
        return self.hw.measure(t_s)

    def apply(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        if t_s + 1e-9 >= self.at_s and self.texts:
            self.file.write_text(self.texts[min(self.poisoned, len(self.texts) - 1)] + "\n")
            self.poisoned += 1
        return self.hw.apply(t_s, dt_s, command)

    def close(self) -> None:
        self.hw.close()


def records(box: Outbox) -> list[dict[str, Any]]:
    rows = box.pending(limit=1_000_000)
    out = [json.loads(row.body) for row in rows]
    for record in out:
        validate_record(record)  # what the station checks: no NaN, no null where forbidden
        for key, value in record.items():
            assert not isinstance(value, float) or math.isfinite(value), (key, record)
    return out


def alarms(recs: list[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [r for r in recs if r["kind"] == "alarm" and r["alarm"] == kind]


def run_poisoned(
    root: Path,
    texts: list[str],
    at_s: float = 3.0,
    max_time_s: float = 12.0,
    operator_stop: bool = False,
) -> tuple[str, RobotRuntime, Poisoned, Outbox]:
    mission = load_mission(REFERENCE)
    hw = LinuxHardware(fake_sysfs(root), mission.line, sensor_thread=False)
    hw.read_sensors()
    poisoned = Poisoned(hw, root, at_s, texts)
    box = Outbox(str(root / "o.db"), fsync="normal")
    rt = RobotRuntime(mission, poisoned, box, "r1", speedup=0, max_time_s=max_time_s)
    rt.gate.stopped = operator_stop
    return rt.run(), rt, poisoned, box


@pytest.mark.parametrize(
    ("text", "shown"),
    [
        ("nan", "speed_m_per_s = nan m/s (unreadable, not a number, or NaN)"),
        ("abc", "speed_m_per_s = nan m/s (unreadable, not a number, or NaN)"),
        ("1e15", "speed_m_per_s = 1e+12 m/s"),
        ("-inf", "speed_m_per_s = -inf m/s"),
    ],
)
def test_a_bad_speed_reading_is_a_hardware_fault_and_a_clamped_hold(
    tmp_path: Path, text: str, shown: str
) -> None:
    reason, rt, poisoned, box = run_poisoned(tmp_path, [text])
    assert poisoned.poisoned > 0
    assert reason == "timeout"  # no exception, and not "mission_complete" at 1e12 m/s
    recs = records(box)
    faults = alarms(recs, "hardware_fault")
    assert faults and faults[0]["reason"].startswith(f"speed encoder: {shown}, expected a finite")
    assert "2 × max_speed_m_per_s" in faults[0]["reason"]
    assert faults[0]["time_s"] >= 3.0
    assert not alarms(recs, "mission_complete") and not alarms(recs, "thermal_stop")
    telemetry = [r for r in recs if r["kind"] == "telemetry"]
    assert telemetry[-1]["mode"] == "hold" and telemetry[-1]["binding"] == "cannot_proceed"
    assert rt.controller.supervisor.halt is not None
    assert outputs_safe(tmp_path)  # held: every PWM off, the clamp engaged (before close)
    assert all(r["position_m"] < 20.0 for r in telemetry)  # the last good position, not the end
    poisoned.close()


def test_a_speed_fault_during_an_operator_stop_still_ends_on_the_clamp(tmp_path: Path) -> None:
    # the operator stop waits for the measured speed to fall; a failed encoder never reports
    # that, so the supervisor's halt (a timed blind stop, then the clamp) takes over
    reason, _, poisoned, box = run_poisoned(tmp_path, ["nan"], operator_stop=True)
    assert reason == "timeout"
    recs = records(box)
    assert alarms(recs, "hardware_fault")
    assert [r for r in recs if r["kind"] == "telemetry"][-1]["mode"] == "hold"
    assert outputs_safe(tmp_path)
    poisoned.close()


class Jumping:
    """The simulated plant whose odometry jumps ``jump_m`` at ``at_s``."""

    def __init__(self, hw: SimHardware, at_s: float, jump_m: float) -> None:
        self.hw, self.at_s, self.jump_m = hw, at_s, jump_m

    def _shift(self, m: Measurement) -> Measurement:
        import dataclasses

        if m.time_s + 1e-9 < self.at_s:
            return m
        return dataclasses.replace(m, position_m=m.position_m + self.jump_m)

    def measure(self, t_s: float) -> Measurement:
        return self._shift(self.hw.measure(t_s))

    def apply(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        return self._shift(self.hw.apply(t_s, dt_s, command))

    def close(self) -> None:
        self.hw.close()


def test_a_position_jump_is_a_hardware_fault_and_a_clamped_hold(tmp_path: Path) -> None:
    mission = load_mission(REFERENCE)
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    hw = Jumping(SimHardware(mission), at_s=5.0, jump_m=50.0)
    rt = RobotRuntime(mission, hw, box, "r1", speedup=0, max_time_s=15.0)
    assert rt.run() == "timeout"
    recs = records(box)
    faults = alarms(recs, "hardware_fault")
    assert len(faults) == 1 and faults[0]["reason"].startswith("odometry: position_m = ")
    assert "from the last good" in faults[0]["reason"]
    telemetry = [r for r in recs if r["kind"] == "telemetry"]
    assert telemetry[-1]["mode"] == "hold"
    assert max(r["position_m"] for r in telemetry) < 10.0  # the jump never reached a record
    assert hw.hw.plant.measure(rt.t_s).clamped  # the plant's clamp is engaged


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.text(max_size=8),
            st.integers(min_value=-(10**30), max_value=10**30),
            st.none(),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_garbage_readings_never_leave_the_plausible_range(values: list[Any]) -> None:
    check = MeasurementCheck(2731.11, 1.2)
    base = SimHardware(load_mission_cached()).measure(0.0)
    position = 0.0
    import dataclasses

    for i, value in enumerate(values):
        position = position + 0.3 * 0.5 if i % 3 else float("nan")
        m = dataclasses.replace(base, time_s=0.5 * i, speed_m_per_s=value, position_m=position)
        out, _ = check.check(m, 0.5 if i else None)
        assert math.isfinite(out.speed_m_per_s) and abs(out.speed_m_per_s) <= 2.4
        assert math.isfinite(out.position_m) and 0.0 <= out.position_m <= 2731.11
    assert len(check.log) <= 2  # each sensor faults once (latched)


_MISSION: list[Any] = []


def load_mission_cached() -> Any:
    if not _MISSION:
        _MISSION.append(load_mission(REFERENCE))
    return _MISSION[0]


@pytest.mark.slow
@settings(max_examples=8, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.sampled_from(["nan", "inf", "-1e300", "", "0x10", "١٢", "500", "1e999", "\x00"]),
            st.floats().map(repr),
            st.text(max_size=6),
        ),
        min_size=1,
        max_size=10,
    )
)
def test_garbage_encoder_files_never_crash_the_loop(
    tmp_path_factory: Any, texts: list[str]
) -> None:
    root = tmp_path_factory.mktemp("garbage")
    reason, _, poisoned, box = run_poisoned(root, texts, at_s=1.0, max_time_s=6.0)
    assert reason == "timeout"
    records(box)  # every record valid and finite
    poisoned.close()
