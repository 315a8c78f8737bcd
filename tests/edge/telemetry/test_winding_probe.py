"""The winding thermometer on the Linux backend (issue 13, item 2), against a fake sysfs tree.

The fake test-current source is a file the probe writes its setpoint to [mA]; the terminal
voltage input reads that same file with ``scale = R/1000`` and ``offset`` = a brush drop, i.e.
an ideal source into a winding of resistance R behind 0.3 V of brushes. The reading must give
back the temperature whose R(T) is R, whatever the drop.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Command, Mode
from linewalk.core.mission import load_mission
from linewalk.core.models.motor import winding_resistance_ohm
from linewalk.core.params.base import ParameterError
from linewalk.core.params.records import WindingThermometerParams
from linewalk.edge.runtime import winding_probe
from linewalk.edge.runtime.hardware import LinuxBoardConfig, LinuxHardware
from linewalk.edge.runtime.sysfs import SysfsInput
from linewalk.edge.runtime.winding_probe import ProbeChannel, WindingProbeConfig

from .conftest import REFERENCE
from .test_hardware import fake_sysfs

BRUSH_DROP_V = 0.3
FRONT_C, REAR_C = 104.0, 71.5


def resistance(dt: Drivetrain, front: bool, temperature_c: float) -> float:
    unit = dt.front if front else dt.rear
    return winding_resistance_ohm(
        temperature_c,
        unit.resistance_ref_ohm,
        unit.reference_temperature_c,
        unit.temperature_coefficient_per_k,
    )


def board(tmp_path: Path, dt: Drivetrain) -> LinuxBoardConfig:
    config = fake_sysfs(tmp_path)
    (tmp_path / "clamp_switch").write_text("1\n")
    channels = {}
    for name, front, temperature_c in (("front", True, FRONT_C), ("rear", False, REAR_C)):
        setpoint = tmp_path / f"{name}_test_current_ma"
        setpoint.write_text("0\n")
        channels[name] = ProbeChannel(
            current_setpoint_path=str(setpoint),
            current_setpoint_scale=1000.0,
            voltage_v=SysfsInput(
                path=str(setpoint),
                scale=resistance(dt, front, temperature_c) / 1000.0,
                offset=BRUSH_DROP_V,
            ),
        )
    return config.model_copy(
        update={
            "winding_probe": WindingProbeConfig(settle_s=0.0, **channels),
            "clamp_closed": SysfsInput(path=str(tmp_path / "clamp_switch")),
        }
    )


def with_thermometer(dt: Drivetrain) -> Drivetrain:
    robot = dt.robot.model_copy(
        update={"winding_thermometer": WindingThermometerParams(sample_period_s=10.0)}
    )
    return dataclasses.replace(dt, robot=robot)


@pytest.fixture
def setup(tmp_path: Path) -> tuple[LinuxHardware, Path]:
    mission = load_mission(REFERENCE)
    dt = with_thermometer(mission.drivetrain())
    hw = LinuxHardware(board(tmp_path, dt), mission.line, sensor_thread=False, drivetrain=dt)
    yield hw, tmp_path
    hw.close()


def setpoints(root: Path) -> list[str]:
    return [(root / f"{n}_test_current_ma").read_text().strip() for n in ("front", "rear")]


def test_reads_both_windings_in_a_hold_and_leaves_no_current(setup) -> None:
    hw, root = setup
    hw.apply(0.0, 0.5, Command(Mode.HOLD))
    hw.measure(3.0)
    hw.read_sensors()
    m = hw.measure(3.5)
    # the brush drop cancels; what is left is float rounding of R(T) and its inverse
    assert m.winding_reading_front_c == pytest.approx(FRONT_C, abs=1e-9)
    assert m.winding_reading_rear_c == pytest.approx(REAR_C, abs=1e-9)
    assert m.winding_reading_time_s == 3.0
    assert setpoints(root) == ["0", "0"] and not hw.faults
    # within the robot's sample period no new reading; after it, one at the new time
    hw.measure(9.0)
    hw.read_sensors()
    assert hw.measure(9.0).winding_reading_time_s == 3.0
    hw.measure(13.0)
    hw.read_sensors()
    assert hw.measure(13.0).winding_reading_time_s == 13.0


def test_no_test_current_unless_holding_and_clamped(setup) -> None:
    hw, root = setup
    writes: list[str] = []
    real_write = winding_probe.WindingProbe._write

    def spy(channel: ProbeChannel, current_a: float) -> None:
        writes.append(f"{current_a:g}")
        real_write(channel, current_a)

    hw.probe._write = spy  # type: ignore[union-attr,method-assign]
    hw.apply(0.0, 0.5, Command(Mode.BRAKE, front_current_a=1.0, rear_duty=0.2))
    hw.read_sensors()
    hw.apply(0.5, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5))
    hw.read_sensors()
    assert not any(w != "0" for w in writes)
    assert math.isnan(hw.measure(1.0).winding_reading_front_c)
    # HOLD commanded but the clamp switch reads open: still none
    (root / "clamp_switch").write_text("0\n")
    hw.apply(1.0, 0.5, Command(Mode.HOLD))
    hw.read_sensors()
    assert not any(w != "0" for w in writes)
    (root / "clamp_switch").write_text("1\n")
    hw.read_sensors()
    assert {"1", "2"} <= set(writes)
    assert setpoints(root) == ["0", "0"]


def test_leaving_hold_aborts_a_reading_in_progress(setup, monkeypatch) -> None:
    """The control thread commands BRAKE while the probe thread is between its two currents:
    the second current is never set, the setpoints are zero, the reading is NaN."""
    hw, root = setup
    hw.apply(0.0, 0.5, Command(Mode.HOLD))
    real_read = winding_probe.read_input

    def read_then_leave_hold(spec, default):
        value = real_read(spec, default)
        hw.apply(0.5, 0.5, Command(Mode.BRAKE, front_current_a=1.0, rear_duty=0.2))
        return value

    monkeypatch.setattr(winding_probe, "read_input", read_then_leave_hold)
    front, rear = hw.probe.read()  # type: ignore[union-attr]
    assert math.isnan(front) and math.isnan(rear)
    assert setpoints(root) == ["0", "0"] and not hw.probe.armed  # type: ignore[union-attr]


def test_unusable_readings_are_dropped_and_said(setup) -> None:
    hw, root = setup
    config = hw.config.winding_probe
    assert config is not None
    hw.apply(0.0, 0.5, Command(Mode.HOLD))
    # an ADC file that cannot be read
    hw.probe.config = config.model_copy(  # type: ignore[union-attr]
        update={
            "front": config.front.model_copy(
                update={"voltage_v": SysfsInput(path=str(root / "no-such-adc"))}
            )
        }
    )
    front, rear = hw.probe.read()  # type: ignore[union-attr]
    assert math.isnan(front) and rear == pytest.approx(REAR_C, abs=1e-9)
    assert "front: voltage or current unreadable" in hw.faults[-1]
    # a measured test current that did not change between the two steps (open circuit)
    stuck = root / "stuck_current"
    stuck.write_text("1.0\n")
    hw.probe.config = config.model_copy(  # type: ignore[union-attr]
        update={"rear": config.rear.model_copy(update={"current_a": SysfsInput(path=str(stuck))})}
    )
    assert math.isnan(hw.probe.read()[1])  # type: ignore[union-attr]
    assert "differ by less than half the test current" in hw.faults[-1]
    # a resistance that is no winding's (a short: R = 0 reads as −256 °C)
    hw.probe.config = config.model_copy(  # type: ignore[union-attr]
        update={
            "front": config.front.model_copy(
                update={
                    "voltage_v": SysfsInput(path=config.front.voltage_v.path, scale=0.0, offset=0.3)
                }
            )
        }
    )
    assert math.isnan(hw.probe.read()[0])  # type: ignore[union-attr]
    assert "outside the plausible" in hw.faults[-1]
    assert setpoints(root) == ["0", "0"]


def test_a_probe_needs_the_robots_thermometer_and_a_valid_wiring(tmp_path: Path) -> None:
    from pydantic import ValidationError

    mission = load_mission(REFERENCE)
    dt = mission.drivetrain()
    config = board(tmp_path, with_thermometer(dt))
    with pytest.raises(ParameterError, match=r"winding_probe.*\[winding_thermometer\]"):
        LinuxHardware(config, mission.line, sensor_thread=False, drivetrain=dt)
    probe = config.winding_probe
    assert probe is not None
    with pytest.raises(ValidationError, match=r"rear\.current_setpoint_path"):
        WindingProbeConfig(front=probe.front, rear=probe.front)
    with pytest.raises(ValidationError, match="settle_s"):
        WindingProbeConfig(front=probe.front, rear=probe.rear, settle_s=-1.0)
    with pytest.raises(ValidationError, match="setpoint_scale"):
        ProbeChannel(current_setpoint_path="x", setpoint_scale=1.0, voltage_v=probe.front.voltage_v)


def test_the_board_file_in_the_docs_builds() -> None:
    """docs/telemetry.md's board file and its [winding_probe] table, as written."""
    import re
    import tomllib

    from linewalk.core.params.base import build

    text = (Path(__file__).parents[3] / "docs/telemetry.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text[text.index("### Hardware") :], re.S)
    config = build(LinuxBoardConfig, tomllib.loads(blocks[0] + blocks[1]), "docs/telemetry.md")
    assert config.winding_probe is not None
    assert config.winding_probe.rear.voltage_v.scale == 0.0005


def test_a_setpoint_that_cannot_be_written_is_a_fault_not_a_dead_thread(setup) -> None:
    """The probe runs on the sensor thread and its abort in the control loop: a source whose
    setpoint file has gone must neither kill the flange readings nor the control step."""
    hw, root = setup
    front = root / "front_test_current_ma"
    hw.apply(0.0, 0.5, Command(Mode.HOLD))
    front.unlink()
    front.mkdir()  # writing to it now raises IsADirectoryError
    hw.read_sensors()  # must not raise
    m = hw.measure(0.5)
    assert math.isnan(m.winding_reading_front_c)
    assert m.winding_reading_rear_c == pytest.approx(REAR_C, abs=1e-9)
    assert m.flange_temperature_front_c == 41.25
    assert any("front" in f and "Is a directory" in f for f in hw.faults)
    hw.apply(0.5, 0.5, Command(Mode.BRAKE, front_current_a=1.0, rear_duty=0.2))  # no raise
    assert "cannot zero the test current" in hw.faults[-1]
    assert not hw.probe.armed  # type: ignore[union-attr]
    assert (root / "rear_test_current_ma").read_text().strip() == "0"
