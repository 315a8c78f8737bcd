"""The board's fault messages stay bounded on a robot that runs for days, and each source's
first fault reaches the ground once as a ``hardware_fault`` alarm (the red team found a failing
DS18B20 appending a message every sensor period, never alarmed)."""

from __future__ import annotations

from pathlib import Path

from linewalk.core.mission import load_mission
from linewalk.edge.runtime.fault_log import MAX_KEPT, MAX_SOURCES, FaultLog
from linewalk.edge.runtime.hardware import LinuxHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.telemetry.outbox import Outbox

from .conftest import REFERENCE
from .test_encoder_faults import alarms, records
from .test_hardware import REAR, fake_sysfs


def test_the_log_is_bounded_and_hands_each_source_out_once() -> None:
    log = FaultLog()
    for k in range(10_000):
        log.append("28-0000000a: unreadable or CRC error")
        log.append(f"winding probe front: {k} °C outside the plausible range")
    assert log.count == 20_000 and len(log) == MAX_KEPT
    assert log[-1] == "winding probe front: 9999 °C outside the plausible range"
    assert log.pop_new() == [
        "28-0000000a: unreadable or CRC error",
        "winding probe front: 0 °C outside the plausible range",
    ]
    assert log.pop_new() == []
    for k in range(2 * MAX_SOURCES):
        log.append(f"source {k}: broken")
    assert len(log.pop_new()) == MAX_SOURCES - 2  # the two sources above count


def test_a_failing_flange_sensor_is_one_alarm_and_a_bounded_log(tmp_path: Path) -> None:
    config = fake_sysfs(tmp_path)
    (tmp_path / "sys/bus/w1/devices" / REAR / "w1_slave").write_text(
        "72 01 4b : crc=57 NO\n72 01 4b t=39875\n"
    )
    mission = load_mission(REFERENCE)
    hw = LinuxHardware(config, mission.line, sensor_thread=False)
    for _ in range(1000):  # 1000 sensor periods of CRC errors
        hw.read_sensors()
    assert hw.faults.count == 1000 and len(hw.faults) == 1
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    rt = RobotRuntime(mission, hw, box, "r1", speedup=0, max_time_s=5.0)
    rt.run()
    found = alarms(records(box), "hardware_fault")
    assert len(found) == 1, found
    assert found[0]["reason"] == f"{REAR}: unreadable or CRC error"
    assert not rt.controller.supervisor.halt  # the controller handles the missing flange
