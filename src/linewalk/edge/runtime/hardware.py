"""The hardware layer under the robot runtime, with two backends behind one small protocol:

    measurement = hardware.measure(t)                 # sensors now
    measurement = hardware.apply(t, dt, command)      # drive the actuators for one period

- :class:`SimHardware`: the simulated plant (:class:`linewalk.running.plant.simulated.SimulatedPlant`).
- :class:`LinuxHardware`: a Linux board through sysfs: DS18B20 flange sensors on 1-Wire
  (``<w1_root>/28-*/temperature`` in m°C, or ``w1_slave`` with its CRC line), the actuators on
  PWM (``<pwm_root>/pwmchipN/pwmM/{period,duty_cycle,enable}``, exported if absent), and plain
  numeric sysfs inputs (IIO-style ``raw × scale``) for the wheel encoder's speed, the motor
  currents, the battery voltage and the clamp switch. Position is the integrated speed; the slope
  comes from the mission's line profile at that position. Root paths are configurable so the
  tests run it against a fake sysfs tree.

PWM wiring assumed (one chip, three channels): ``front`` = regenerative converter current
setpoint (duty = current / ``front_current_full_scale_a``), ``rear`` = the rear chopper
(duty = u), ``servo`` = speed setpoint to the servo amplifiers (duty = speed /
``servo_speed_full_scale_m_per_s``). Optionally a fourth, ``servo_share`` = the front wheel's
share s of the driving force for amplifiers with a torque-share input (duty =
``servo_share_duty_min`` + s·(``servo_share_duty_max`` − ``servo_share_duty_min``); disabled =
the amplifiers' own normal-load split, which is also what a NaN share asks for). Without it a
commanded split is ignored (logged once, listed in ``faults``). In HOLD every channel is
disabled and the clamp output (if configured) is set to 1; in BRAKE the servo channels are
disabled; in SERVO front/rear are.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from pydantic import Field, model_validator

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Command, Measurement, Mode
from linewalk.core.line.section import LineSection
from linewalk.core.mission import Mission
from linewalk.core.params.base import ParameterError, Record, check
from linewalk.core.params.mission import run_ambient_c
from linewalk.edge.runtime.fault_log import FaultLog, FaultSink
from linewalk.edge.runtime.sysfs import PwmChannel, SysfsInput, read_ds18b20_c, read_input
from linewalk.edge.runtime.winding_probe import WindingProbe, WindingProbeConfig
from linewalk.running.plant.simulated import SimulatedPlant

log = logging.getLogger("linewalk.edge.runtime.hardware")


class Hardware(Protocol):
    def measure(self, t_s: float) -> Measurement: ...

    def apply(self, t_s: float, dt_s: float, command: Command) -> Measurement: ...

    def close(self) -> None: ...


class SimHardware:
    """The simulated plant as a hardware backend (its true state is never shown upward)."""

    def __init__(self, mission: Mission, ambient_c: float | None = None, seed: int | None = None):
        cfg = mission.config
        ambient = run_ambient_c(cfg, ambient_c, "SimHardware(ambient_c=...)")
        self.plant = SimulatedPlant(
            mission.plant_drivetrain(),  # the [plant] robot, if the mission names one
            mission.line,
            ambient,
            0.0,
            cfg.initial_temperature_c,
            cfg.simulation.seed if seed is None else seed,
            mission.motor_air(ambient_c),  # the mission's [weather], if any
        )

    def measure(self, t_s: float) -> Measurement:
        return self.plant.measure(t_s)

    def apply(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        return self.plant.step(t_s, dt_s, command)

    def close(self) -> None:
        """Nothing to release."""


# ---------------------------------------------------------------- Linux / sysfs


class LinuxBoardConfig(Record):
    """Where a real board's sensors and actuators are in sysfs (see the module docstring)."""

    w1_root: str = "/sys/bus/w1/devices"
    front_sensor_id: str = Field(pattern=r"^28-[0-9a-f]{12}$")
    rear_sensor_id: str = Field(pattern=r"^28-[0-9a-f]{12}$")
    sensor_period_s: float = Field(default=1.0, gt=0.0, allow_inf_nan=False)
    pwm_root: str = "/sys/class/pwm"
    pwm_chip: int = Field(default=0, ge=0)
    front_pwm_channel: int = Field(default=0, ge=0)
    rear_pwm_channel: int = Field(default=1, ge=0)
    servo_pwm_channel: int = Field(default=2, ge=0)
    pwm_period_ns: int = Field(default=50_000, gt=0)
    front_current_full_scale_a: float = Field(default=10.0, gt=0.0, allow_inf_nan=False)
    servo_speed_full_scale_m_per_s: float = Field(default=1.0, gt=0.0, allow_inf_nan=False)
    servo_share_pwm_channel: int | None = Field(default=None, ge=0)
    servo_share_duty_min: float = Field(default=0.05, ge=0.0, le=1.0, allow_inf_nan=False)
    servo_share_duty_max: float = Field(default=0.95, ge=0.0, le=1.0, allow_inf_nan=False)
    speed_m_per_s: SysfsInput
    armature_current_front_a: SysfsInput | None = None
    armature_current_rear_a: SysfsInput | None = None
    battery_voltage_v: SysfsInput | None = None
    clamp_closed: SysfsInput | None = None  # reads 1 when the clamp is engaged
    clamp_output_path: str | None = None  # gpio value file: 1 engages the clamp
    ambient_temperature_c: float = Field(default=25.0, ge=-40.0, le=60.0)
    state_of_charge: float = Field(default=1.0, ge=0.0, le=1.0)  # no fuel gauge on the board
    winding_probe: WindingProbeConfig | None = None
    """the winding thermometer's wiring (:mod:`linewalk.edge.runtime.winding_probe`); none: no probe"""

    @model_validator(mode="after")
    def _consistent(self) -> LinuxBoardConfig:
        channels = [self.front_pwm_channel, self.rear_pwm_channel, self.servo_pwm_channel]
        if self.servo_share_pwm_channel is not None:
            channels.append(self.servo_share_pwm_channel)
        check(
            len(set(channels)) == len(channels),
            "servo_share_pwm_channel"
            if self.servo_share_pwm_channel in channels[:3]
            else "servo_pwm_channel",
            channels,
            "distinct PWM channels for front, rear, servo (and servo share)",
        )
        check(
            self.servo_share_duty_min > 0.0,
            "servo_share_duty_min",
            self.servo_share_duty_min,
            "> 0 (a zero duty disables the output, which means the amplifiers' own split)",
        )
        check(
            self.servo_share_duty_max > self.servo_share_duty_min,
            "servo_share_duty_max",
            self.servo_share_duty_max,
            f"above servo_share_duty_min = {self.servo_share_duty_min}",
        )
        return self


def _probe(
    config: LinuxBoardConfig, drivetrain: Drivetrain | None, faults: FaultSink
) -> WindingProbe | None:
    """The board's winding probe with the robot's thermometer figures, or None."""
    if config.winding_probe is None:
        return None
    thermometer = None if drivetrain is None else drivetrain.robot.winding_thermometer
    if drivetrain is None or thermometer is None:
        raise ParameterError(
            "winding_probe: the board file wires a winding thermometer; expected the robot's "
            "[winding_thermometer] table beside it (test current, voltage resolution and noise, "
            "sample period: the figures the probe drives and the observer weighs readings with)"
        )
    return WindingProbe(
        config.winding_probe, thermometer, (drivetrain.front, drivetrain.rear), faults
    )


class LinuxHardware:
    """A real board (see the module docstring). Flange sensors are read on their own thread
    (a DS18B20 conversion takes up to 0.75 s) unless ``sensor_thread=False``, in which case
    :meth:`read_sensors` is called by the owner."""

    def __init__(
        self,
        config: LinuxBoardConfig,
        line: LineSection,
        sensor_thread: bool = True,
        drivetrain: Drivetrain | None = None,
    ) -> None:
        self.config = config
        self.line = line
        #: what went wrong (bounded; each source's first fault is alarmed to the ground)
        self.faults = FaultLog()
        self.probe = _probe(config, drivetrain, self.faults)
        self._winding = [math.nan, math.nan]
        self._winding_time_s = -math.inf
        self._next_winding_s = -math.inf
        root = Path(config.pwm_root)
        self.front = PwmChannel(
            root, config.pwm_chip, config.front_pwm_channel, config.pwm_period_ns
        )
        self.rear = PwmChannel(root, config.pwm_chip, config.rear_pwm_channel, config.pwm_period_ns)
        self.servo = PwmChannel(
            root, config.pwm_chip, config.servo_pwm_channel, config.pwm_period_ns
        )
        self.servo_share = (
            None
            if config.servo_share_pwm_channel is None
            else PwmChannel(
                root, config.pwm_chip, config.servo_share_pwm_channel, config.pwm_period_ns
            )
        )
        self._share_ignored = False
        self.position_m = 0.0
        self._samples = [math.nan, math.nan]
        self._sample_times = [-math.inf, -math.inf]
        self._t_s = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if sensor_thread:
            self._thread = threading.Thread(target=self._sensor_loop, name="w1", daemon=True)
            self._thread.start()

    def _sensor_loop(self) -> None:
        while True:
            self.read_sensors()
            if self._stop.wait(self.config.sensor_period_s):
                return

    def read_sensors(self) -> None:
        root = Path(self.config.w1_root)
        for idx, device in enumerate((self.config.front_sensor_id, self.config.rear_sensor_id)):
            value = read_ds18b20_c(root / device)
            with self._lock:
                if math.isfinite(value):
                    self._samples[idx] = value
                    self._sample_times[idx] = self._t_s
                else:
                    self.faults.append(f"{device}: unreadable or CRC error")
        self._read_windings()

    def _read_windings(self) -> None:
        """The winding probe's readings, every sample period while holding and clamped."""
        if self.probe is None or not self.probe.armed:
            self._next_winding_s = -math.inf
            return
        if read_input(self.config.clamp_closed, 1.0) < 0.5:
            return
        t_s = self._t_s
        if t_s + 1e-9 < self._next_winding_s:
            return
        readings = self.probe.read()
        with self._lock:
            self._winding = list(readings)
            self._winding_time_s = t_s
        self._next_winding_s = t_s + self.probe.thermometer.sample_period_s

    def measure(self, t_s: float) -> Measurement:
        c = self.config
        self._t_s = t_s
        _, _, slope, _ = self.line.geometry_at(
            min(max(self.position_m, 0.0), self.line.total_arc_length_m)
        )
        with self._lock:
            samples, times = list(self._samples), list(self._sample_times)
            winding, winding_time_s = list(self._winding), self._winding_time_s
        return Measurement(
            time_s=t_s,
            position_m=self.position_m,
            speed_m_per_s=read_input(c.speed_m_per_s, 0.0),
            slope_angle_rad=slope,
            flange_temperature_front_c=samples[0],
            flange_temperature_rear_c=samples[1],
            flange_sample_time_front_s=times[0],
            flange_sample_time_rear_s=times[1],
            armature_current_front_a=abs(read_input(c.armature_current_front_a, 0.0)),
            armature_current_rear_a=abs(read_input(c.armature_current_rear_a, 0.0)),
            battery_voltage_v=read_input(c.battery_voltage_v, math.nan),
            state_of_charge=c.state_of_charge,
            ambient_temperature_c=c.ambient_temperature_c,
            clamped=read_input(c.clamp_closed, 0.0) >= 0.5,
            winding_reading_front_c=winding[0],
            winding_reading_rear_c=winding[1],
            winding_reading_time_s=winding_time_s,
        )

    def _clamp(self, engaged: bool) -> None:
        if self.config.clamp_output_path:
            Path(self.config.clamp_output_path).write_text("1\n" if engaged else "0\n")

    def apply(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        c = self.config
        if command.mode is not Mode.HOLD and self.probe is not None:
            self.probe.abort()  # no test current once the robot may move
        if command.mode is Mode.HOLD:
            self.front.set(0.0)
            self.rear.set(0.0)
            self.servo.set(0.0)
            self._set_share(math.nan)
            self._clamp(True)
            if self.probe is not None:
                self.probe.arm()
        elif command.mode is Mode.BRAKE:
            self._clamp(False)
            self.servo.set(0.0)
            self._set_share(math.nan)
            self.front.set(command.front_current_a / c.front_current_full_scale_a)
            self.rear.set(command.rear_duty)
        else:
            self._clamp(False)
            self.front.set(0.0)
            self.rear.set(0.0)
            self.servo.set(command.speed_setpoint_m_per_s / c.servo_speed_full_scale_m_per_s)
            self._set_share(command.servo_front_share)
        time_end = t_s + dt_s
        speed = read_input(c.speed_m_per_s, 0.0)
        if math.isfinite(speed):
            self.position_m = min(
                max(self.position_m + speed * dt_s, 0.0), self.line.total_arc_length_m
            )
        return self.measure(time_end)

    def _set_share(self, share: float) -> None:
        """The servo split output (NaN: disabled, the amplifiers' own split)."""
        c = self.config
        if self.servo_share is None:
            if math.isfinite(share) and not self._share_ignored:
                self._share_ignored = True
                self.faults.append(
                    "servo_front_share commanded but no servo_share_pwm_channel "
                    "configured: the amplifiers split the torque themselves"
                )
                log.warning(self.faults[-1])
            return
        if not math.isfinite(share):
            self.servo_share.set(0.0)
            return
        share = min(max(share, 0.0), 1.0)
        self.servo_share.set(
            c.servo_share_duty_min + share * (c.servo_share_duty_max - c.servo_share_duty_min)
        )

    def close(self) -> None:
        """Outputs safe: the probe's test current, every PWM channel off, the clamp engaged.
        Each step is tried whatever the one before it raised (a write that fails must not keep
        the clamp open); may be called more than once."""
        self._stop.set()
        steps: list[tuple[str, Callable[[], None]]] = []
        if self.probe is not None:
            steps.append(("winding probe", self.probe.abort))
        if self.servo_share is not None:
            steps.append(("servo share PWM", self.servo_share.off))
        for name, channel in (("front", self.front), ("rear", self.rear), ("servo", self.servo)):
            steps.append((f"{name} PWM", channel.off))
        steps.append(("clamp", functools.partial(self._clamp, True)))
        for name, action in steps:
            try:
                action()
            except Exception as error:  # the next output must still go safe
                log.error("closing the hardware: %s not made safe: %s", name, error)
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
