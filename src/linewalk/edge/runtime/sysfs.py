"""A real board's sysfs devices: numeric inputs (IIO-style ``raw × scale + offset``, shared by
the hardware layer and the winding probe), DS18B20 thermometers and PWM channels."""

from __future__ import annotations

import math
import time
from pathlib import Path

from pydantic import Field

from linewalk.core.params.base import Record


class SysfsInput(Record):
    """A numeric sysfs file read as ``value × scale + offset`` (unit: that of the quantity)."""

    path: str = Field(min_length=1)
    scale: float = Field(default=1.0, allow_inf_nan=False)
    offset: float = Field(default=0.0, allow_inf_nan=False)


def read_input(spec: SysfsInput | None, default: float) -> float:
    """``spec``'s value; ``default`` without a spec; NaN if the file cannot be read or parsed."""
    if spec is None:
        return default
    try:
        return float(Path(spec.path).read_text().strip()) * spec.scale + spec.offset
    except (OSError, ValueError):
        return math.nan


def read_ds18b20_c(device_dir: Path) -> float:
    """One DS18B20 reading [°C] from sysfs; NaN if unreadable or its CRC failed."""
    try:
        plain = device_dir / "temperature"
        if plain.exists():
            return int(plain.read_text().strip()) / 1000.0
        lines = (device_dir / "w1_slave").read_text().splitlines()
        if len(lines) < 2 or not lines[0].strip().endswith("YES") or "t=" not in lines[1]:
            return math.nan
        return int(lines[1].rsplit("t=", 1)[1]) / 1000.0
    except (OSError, ValueError):
        return math.nan


class PwmChannel:
    """One sysfs PWM channel (exported on first use if its directory is absent)."""

    def __init__(self, root: Path, chip: int, channel: int, period_ns: int) -> None:
        chip_dir = root / f"pwmchip{chip}"
        self.dir = chip_dir / f"pwm{channel}"
        if not self.dir.exists():
            (chip_dir / "export").write_text(f"{channel}\n")
            for _ in range(100):
                if self.dir.exists():
                    break
                time.sleep(0.01)
        self.period_ns = period_ns
        self._duty_ns = -1
        self._enabled: bool | None = None
        self._write("enable", "0")
        self._write("duty_cycle", "0")  # before the period: duty may never exceed it
        self._write("period", str(period_ns))
        self._duty_ns = 0
        self._enabled = False

    def _write(self, name: str, value: str) -> None:
        (self.dir / name).write_text(value + "\n")

    def set(self, duty: float) -> None:
        """Duty in [0, 1] (clipped); 0 disables the output."""
        duty = min(max(duty, 0.0), 1.0) if math.isfinite(duty) else 0.0
        duty_ns = round(duty * self.period_ns)
        if duty_ns != self._duty_ns:
            self._write("duty_cycle", str(duty_ns))
            self._duty_ns = duty_ns
        enable = duty_ns > 0
        if enable != self._enabled:
            self._write("enable", "1" if enable else "0")
            self._enabled = enable

    def off(self) -> None:
        """Disabled, then a zero duty: written whatever was written before."""
        self._duty_ns, self._enabled = -1, None
        self._write("enable", "0")
        self._enabled = False
        self._write("duty_cycle", "0")
        self._duty_ns = 0
