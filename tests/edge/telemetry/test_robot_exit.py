"""On any exit of ``linewalk robot`` (its end, a signal, an exception inside the loop) the
outputs go safe: every PWM channel off, the clamp engaged (red-team finding F1)."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from linewalk.core.interface import Command, Measurement
from linewalk.core.mission import load_mission
from linewalk.edge.runtime.hardware import LinuxHardware

from .conftest import REFERENCE
from .test_hardware import fake_sysfs, read

PWM = "sys/class/pwm/pwmchip0"


def outputs_safe(root: Path) -> bool:
    return (
        all(
            read(root / PWM / f"pwm{c}/enable") == "0"
            and read(root / PWM / f"pwm{c}/duty_cycle") == "0"
            for c in (0, 1, 2)
        )
        and read(root / "clamp") == "1"
    )


class _NoLink:
    """Stands in for the MQTT link (no broker here)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.on_command = None
        self.stats = "no link"

    def start(self) -> None: ...

    def wake(self) -> None: ...

    def stop(self, flush_timeout_s: float = 0.0) -> None: ...


class Exploding:
    """A hardware layer whose ``apply`` raises once the outputs are live (PWM on)."""

    def __init__(self, hw: LinuxHardware, root: Path) -> None:
        self.hw, self.root = hw, root
        self.live_when_raised = False

    def measure(self, t_s: float) -> Measurement:
        return self.hw.measure(t_s)

    def apply(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        m = self.hw.apply(t_s, dt_s, command)
        if t_s >= 2.0 and not outputs_safe(self.root):
            self.live_when_raised = True
            raise RuntimeError("something broke inside the loop")
        return m

    def close(self) -> None:
        self.hw.close()


@pytest.fixture
def keep_signals() -> Iterator[None]:
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


def test_an_exception_in_the_loop_leaves_the_outputs_safe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, keep_signals: None
) -> None:
    from linewalk.edge.cli import robot as cli_robot
    from linewalk.edge.cli.main import main

    mission = load_mission(REFERENCE)
    hw = LinuxHardware(fake_sysfs(tmp_path), mission.line, sensor_thread=False)
    hw.read_sensors()
    exploding = Exploding(hw, tmp_path)
    monkeypatch.setattr(cli_robot, "_hardware", lambda args, mission: exploding)
    monkeypatch.setattr("linewalk.edge.telemetry.link.RobotLink", _NoLink)
    bundle = tmp_path / "r1"
    bundle.mkdir()
    (bundle / "mqtt.password").write_text("pw\n")
    (bundle / "command.key").write_text("00" * 32 + "\n")
    (bundle / "ca.crt").write_text("not read here\n")
    argv = ["--backend", "linux", "--mission", str(REFERENCE), "--bundle", str(bundle)]
    argv += ["--speedup", "0", "--max-time-s", "30", "--outbox", str(tmp_path / "o.db")]
    with pytest.raises(RuntimeError, match="something broke"):
        main(["robot", *argv])
    assert exploding.live_when_raised
    assert outputs_safe(tmp_path)
