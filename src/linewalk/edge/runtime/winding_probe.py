"""The winding thermometer on a real board: two test currents through each winding while the
robot is clamped, the terminal voltages read back, R(T_w) → T_w (issue 13, item 2).

The physics is :mod:`linewalk.core.models.thermometer` (the two-current reading, in which a constant
brush drop cancels, and eq. 1 solved for T); this module is only the board's wiring and the
sequence. Each motor has a test-current source with a sysfs setpoint (a DAC or a
programmable current sink, e.g. IIO's ``out_current0_raw``: the value written is
``round(current_a × current_setpoint_scale)``) and an ADC input for the terminal voltage
(``raw × scale + offset`` [V]), optionally one for the test current actually flowing (else the
setpoint is taken as the current). The sequence per motor, every ``sample_period_s`` of the
robot's ``[winding_thermometer]`` while holding:

    setpoint ← I;   wait settle_s;  read V_1 (and I_1)
    setpoint ← 2·I; wait settle_s;  read V_2 (and I_2)
    setpoint ← 0                                   (always, also on an error)
    T_w = temperature_from_resistance_c((V_2 − V_1) / (I_2 − I_1))

The test current, the reading's resolution and noise (which the observer takes as the
reading's σ) and the period are the robot's ``[winding_thermometer]`` table, so the simulator
and the board read with the same figures; the board file says only where the signals are.

Safety: a test current flows only while the runtime has commanded HOLD *and* the clamp switch
(if configured) reads closed. :meth:`WindingProbe.abort`, called by the control thread the
moment a command leaves HOLD, zeroes both setpoints and makes a reading in progress stop at its
next step (the setpoint writes and the abort share one lock, so no write follows an abort).
A reading that is not finite, whose two currents do not differ by at least half the test
current, or whose temperature is outside ``plausible_range_c`` is dropped (NaN) and listed in
the hardware's faults.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

from pydantic import Field, model_validator

from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models.thermometer import (
    temperature_from_resistance_c,
    two_current_resistance_ohm,
)
from linewalk.core.params.base import Record, check
from linewalk.core.params.records import WindingThermometerParams
from linewalk.edge.runtime.fault_log import FaultSink
from linewalk.edge.runtime.sysfs import SysfsInput, read_input


class ProbeChannel(Record):
    """One motor's test-current source and terminal-voltage input."""

    current_setpoint_path: str = Field(min_length=1)
    current_setpoint_scale: float = Field(default=1000.0, gt=0.0, allow_inf_nan=False)
    """value written per ampere (1000: the source takes milliamperes)"""
    voltage_v: SysfsInput
    current_a: SysfsInput | None = None
    """the test current measured; none: the setpoint is taken as the current"""


class WindingProbeConfig(Record):
    """Where the winding thermometer's signals are on the board (``[winding_probe]``)."""

    front: ProbeChannel
    rear: ProbeChannel
    settle_s: float = Field(default=0.02, ge=0.0, le=1.0, allow_inf_nan=False)
    """wait after each setpoint before reading (the winding's L/R is a fraction of a ms)"""
    plausible_range_c: tuple[float, float] = (-50.0, 250.0)

    @model_validator(mode="after")
    def _consistent(self) -> WindingProbeConfig:
        low, high = self.plausible_range_c
        check(
            math.isfinite(low) and math.isfinite(high) and low < high,
            "plausible_range_c",
            self.plausible_range_c,
            "[low, high] in °C with low < high",
        )
        check(
            self.front.current_setpoint_path != self.rear.current_setpoint_path,
            "rear.current_setpoint_path",
            self.rear.current_setpoint_path,
            "a source of its own (the front's is the same file)",
        )
        return self


class WindingProbe:
    """The sequence of the module docstring for both motors."""

    def __init__(
        self,
        config: WindingProbeConfig,
        thermometer: WindingThermometerParams,
        motors: tuple[MotorUnit, MotorUnit],
        faults: FaultSink | None = None,
    ) -> None:
        self.config = config
        self.thermometer = thermometer
        self.motors = motors
        self._lock = threading.Lock()
        self._armed = False
        self.faults: FaultSink = [] if faults is None else faults
        """what went wrong, appended to (the hardware's own list when it passes one)"""
        for channel in (config.front, config.rear):
            self._write(channel, 0.0)

    @staticmethod
    def _write(channel: ProbeChannel, current_a: float) -> None:
        value = round(current_a * channel.current_setpoint_scale)
        Path(channel.current_setpoint_path).write_text(f"{value}\n")

    @property
    def armed(self) -> bool:
        """Whether HOLD is commanded (test currents allowed)."""
        return self._armed

    def arm(self) -> None:
        """HOLD commanded: readings may drive test currents."""
        with self._lock:
            self._armed = True

    def abort(self) -> None:
        """A command left HOLD: both setpoints to zero now, no further test current (a write
        that fails is a fault, not an exception in the control loop)."""
        with self._lock:
            self._armed = False
            for name, channel in (("front", self.config.front), ("rear", self.config.rear)):
                self._zero_locked(name, channel)

    def _zero_locked(self, name: str, channel: ProbeChannel) -> None:
        try:
            self._write(channel, 0.0)
        except OSError as error:
            self.faults.append(f"winding probe {name}: cannot zero the test current: {error}")

    def _set(self, channel: ProbeChannel, current_a: float) -> bool:
        with self._lock:
            if not self._armed:
                return False
            self._write(channel, current_a)
            return True

    def _zero(self, name: str, channel: ProbeChannel) -> None:
        with self._lock:
            self._zero_locked(name, channel)

    def _point(self, channel: ProbeChannel, current_a: float) -> tuple[float, float]:
        """(V, I) at one test current; NaN if aborted or unreadable."""
        if not self._set(channel, current_a):
            return math.nan, math.nan
        if self.config.settle_s > 0.0:
            time.sleep(self.config.settle_s)
        voltage = read_input(channel.voltage_v, math.nan)
        current = read_input(channel.current_a, current_a)
        return voltage, current

    def read_one(self, name: str, channel: ProbeChannel, unit: MotorUnit) -> float:
        """One winding's temperature [°C], NaN (and a fault) if the reading is not usable."""
        test_a = self.thermometer.test_current_a
        try:
            v_low, i_low = self._point(channel, test_a)
            v_high, i_high = self._point(channel, 2.0 * test_a)
        except OSError as error:
            self.faults.append(f"winding probe {name}: {error}")
            return math.nan
        finally:
            self._zero(name, channel)
        if not all(map(math.isfinite, (v_low, i_low, v_high, i_high))):
            if self._armed:
                self.faults.append(f"winding probe {name}: voltage or current unreadable")
            return math.nan
        if not i_high - i_low >= 0.5 * test_a:
            self.faults.append(
                f"winding probe {name}: test currents {i_low:.4g} A and {i_high:.4g} A "
                f"differ by less than half the test current {test_a:g} A"
            )
            return math.nan
        temperature_c = temperature_from_resistance_c(
            two_current_resistance_ohm(v_low, v_high, i_low, i_high),
            unit.resistance_ref_ohm,
            unit.reference_temperature_c,
            unit.temperature_coefficient_per_k,
        )
        low, high = self.config.plausible_range_c
        if not low <= temperature_c <= high:
            self.faults.append(
                f"winding probe {name}: {temperature_c:.1f} °C outside the plausible "
                f"{low:g} … {high:g} °C"
            )
            return math.nan
        return temperature_c

    def read(self) -> tuple[float, float]:
        """(front, rear) winding temperatures [°C]; NaN where a reading was not usable."""
        front = self.read_one("front", self.config.front, self.motors[0])
        rear = self.read_one("rear", self.config.rear, self.motors[1])
        return front, rear
