"""The Linux backend against a fake sysfs tree made here; the sim backend; the loop on both."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from linewalk.core.interface import Command, Mode
from linewalk.core.mission import load_mission
from linewalk.edge.runtime.hardware import LinuxBoardConfig, LinuxHardware, SimHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.runtime.sysfs import SysfsInput, read_ds18b20_c
from linewalk.edge.telemetry.outbox import Outbox

from .conftest import REFERENCE

FRONT, REAR = "28-000000000001", "28-00000000000a"


def fake_sysfs(root: Path) -> LinuxBoardConfig:
    w1 = root / "sys/bus/w1/devices"
    (w1 / FRONT).mkdir(parents=True)
    (w1 / FRONT / "temperature").write_text("41250\n")
    (w1 / REAR).mkdir(parents=True)
    (w1 / REAR / "w1_slave").write_text(
        "72 01 4b 46 7f ff 0e 10 57 : crc=57 YES\n72 01 4b 46 7f ff 0e 10 57 t=39875\n"
    )
    chip = root / "sys/class/pwm/pwmchip0"
    chip.mkdir(parents=True)
    (chip / "export").write_text("")
    for ch in (0, 1, 2):
        d = chip / f"pwm{ch}"
        d.mkdir()
        for name in ("period", "duty_cycle", "enable"):
            (d / name).write_text("0\n")
    iio = root / "sys/bus/iio/devices/iio:device0"
    iio.mkdir(parents=True)
    (iio / "in_speed_raw").write_text("500\n")
    (iio / "in_current0_raw").write_text("1200\n")
    (root / "clamp").write_text("0\n")
    return LinuxBoardConfig(
        w1_root=str(w1),
        front_sensor_id=FRONT,
        rear_sensor_id=REAR,
        pwm_root=str(root / "sys/class/pwm"),
        pwm_period_ns=50_000,
        front_current_full_scale_a=10.0,
        servo_speed_full_scale_m_per_s=1.0,
        speed_m_per_s=SysfsInput(path=str(iio / "in_speed_raw"), scale=0.001),
        armature_current_front_a=SysfsInput(path=str(iio / "in_current0_raw"), scale=0.001),
        clamp_output_path=str(root / "clamp"),
    )


def read(path: Path) -> str:
    return path.read_text().strip()


def test_ds18b20_formats(tmp_path: Path) -> None:
    fake_sysfs(tmp_path)
    w1 = tmp_path / "sys/bus/w1/devices"
    assert read_ds18b20_c(w1 / FRONT) == 41.25
    assert read_ds18b20_c(w1 / REAR) == 39.875
    (w1 / REAR / "w1_slave").write_text("72 01 4b : crc=57 NO\n72 01 4b t=39875\n")
    assert math.isnan(read_ds18b20_c(w1 / REAR))
    assert math.isnan(read_ds18b20_c(w1 / "28-ffffffffffff"))


def test_linux_backend_reads_sensors_and_writes_pwm(tmp_path: Path) -> None:
    config = fake_sysfs(tmp_path)
    mission = load_mission(REFERENCE)
    hw = LinuxHardware(config, mission.line, sensor_thread=False)
    pwm = tmp_path / "sys/class/pwm/pwmchip0"
    assert read(pwm / "pwm0/period") == "50000" and read(pwm / "pwm0/enable") == "0"
    hw.read_sensors()
    m = hw.measure(0.0)
    assert m.flange_temperature_front_c == 41.25 and m.flange_temperature_rear_c == 39.875
    assert m.speed_m_per_s == 0.5 and m.armature_current_front_a == 1.2
    assert math.isfinite(m.slope_angle_rad)
    m = hw.apply(0.0, 2.0, Command(Mode.BRAKE, front_current_a=2.5, rear_duty=0.4))
    assert read(pwm / "pwm0/duty_cycle") == "12500" and read(pwm / "pwm0/enable") == "1"
    assert read(pwm / "pwm1/duty_cycle") == "20000" and read(pwm / "pwm2/enable") == "0"
    assert m.position_m == 1.0  # 0.5 m/s for 2 s
    hw.apply(2.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.25))
    assert read(pwm / "pwm2/duty_cycle") == "12500" and read(pwm / "pwm0/enable") == "0"
    hw.apply(2.5, 0.5, Command(Mode.HOLD))
    assert all(read(pwm / f"pwm{c}/enable") == "0" for c in (0, 1, 2))
    assert read(tmp_path / "clamp") == "1"
    hw.close()


def test_runtime_loop_on_the_linux_backend(tmp_path: Path) -> None:
    config = fake_sysfs(tmp_path)
    mission = load_mission(REFERENCE)
    hw = LinuxHardware(config, mission.line, sensor_thread=False)
    hw.read_sensors()
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    rt = RobotRuntime(mission, hw, box, "r1", speedup=0, max_time_s=10.0)
    assert rt.run() == "timeout"
    assert len(box) >= 20
    hw.close()


def test_runtime_on_the_sim_backend_matches_the_real_time_budget(tmp_path: Path) -> None:
    mission = load_mission(REFERENCE)
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    import time

    rt = RobotRuntime(mission, SimHardware(mission), box, "r1", speedup=100.0, max_time_s=100.0)
    start = time.monotonic()
    rt.run()
    elapsed = time.monotonic() - start
    assert 0.9 <= elapsed < 3.0  # 100 s of mission time at 100 × real time
    assert rt.stats.steps == 200


@pytest.mark.slow
def test_optimal_strategy_telemetry_is_accepted_by_the_schema(tmp_path: Path) -> None:
    """Every binding the look-ahead allocator reports (servo_split, bound_infeasible:<reason>,
    ...) is in the schema's vocabulary, and the driving-torque split travels with the record:
    before, a sixth of the optimal strategy's records were rejected by the ground station."""
    import json

    from linewalk.edge.telemetry.schema import validate_record

    mission = load_mission(REFERENCE)
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    rt = RobotRuntime(
        mission, SimHardware(mission), box, "r1", strategy="optimal", speedup=0, max_time_s=3000.0
    )
    rt.run()
    records = [json.loads(p.body) for p in box.pending(0, 1_000_000)]
    telemetry = [r for r in records if r["kind"] == "telemetry"]
    assert len(telemetry) >= 5000
    for record in records:
        validate_record(record)  # raises on a rejected one
    bindings = {r["binding"] for r in telemetry}
    # the allocator's split and its bound_infeasible details travel (the supervisor's powered
    # braking at the steep top of #115-#116 did too, before the temperature-scheduled envelope
    # left that top to unpowered braking; every binding's wire name is pinned in test_schema)
    assert "servo_split" in bindings
    assert any(b.startswith("bound_infeasible:") for b in bindings), ",".join(sorted(bindings))
    shares = [r["servo_front_share"] for r in telemetry if r["mode"] == "servo"]
    assert any(s is not None and 0.0 <= s <= 1.0 for s in shares)
    assert all(r["servo_front_share"] is None for r in telemetry if r["mode"] != "servo")


def test_linux_backend_servo_split_output(tmp_path: Path) -> None:
    config = fake_sysfs(tmp_path)
    pwm = tmp_path / "sys/class/pwm/pwmchip0"
    (pwm / "pwm3").mkdir()
    for name in ("period", "duty_cycle", "enable"):
        (pwm / "pwm3" / name).write_text("0\n")
    mission = load_mission(REFERENCE)
    # without a share channel a commanded split is ignored, once said so
    hw = LinuxHardware(config, mission.line, sensor_thread=False)
    for t in (0.0, 0.5):
        hw.apply(t, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=0.3))
    assert len(hw.faults) == 1 and "servo_share_pwm_channel" in hw.faults[0]
    hw.close()
    # with one: duty = 0.05 + 0.9·s of the period; NaN (the amplifiers' own split) disables it
    hw = LinuxHardware(
        config.model_copy(update={"servo_share_pwm_channel": 3}), mission.line, sensor_thread=False
    )
    hw.apply(0.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=0.25))
    assert read(pwm / "pwm3/duty_cycle") == "13750" and read(pwm / "pwm3/enable") == "1"
    hw.apply(0.5, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=0.0))
    assert read(pwm / "pwm3/duty_cycle") == "2500" and read(pwm / "pwm3/enable") == "1"
    hw.apply(1.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5))
    assert read(pwm / "pwm3/enable") == "0"
    hw.apply(1.5, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=1.0))
    hw.apply(2.0, 0.5, Command(Mode.BRAKE, front_current_a=1.0, rear_duty=0.2))
    assert read(pwm / "pwm3/enable") == "0"  # braking: the split output is off
    assert not hw.faults
    hw.close()


def test_linux_backend_config_rejects_a_shared_pwm_channel(tmp_path: Path) -> None:
    from pydantic import ValidationError

    config = fake_sysfs(tmp_path)
    with pytest.raises(ValidationError, match="servo_share_pwm_channel"):
        LinuxBoardConfig(**{**config.model_dump(), "servo_share_pwm_channel": 2})
    with pytest.raises(ValidationError, match="servo_share_duty_max"):
        LinuxBoardConfig(
            **{**config.model_dump(), "servo_share_duty_min": 0.5, "servo_share_duty_max": 0.4}
        )
