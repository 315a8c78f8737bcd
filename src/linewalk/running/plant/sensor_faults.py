"""Flange-sensor fault injection between the plant and the estimators.

An injector transforms a :class:`~linewalk.core.interface.Measurement` into another from its start
time on (``Measurement → Measurement``); before it, the measurement passes unchanged. Each
models one failure of a DS18B20-type flange sensor on one motor (or both, for a swap):

- :class:`NotANumber`: the driver reports NaN (CRC error, bus timeout) with fresh sample times;
- :class:`FixedReading`: a fixed value with fresh sample times: an open bus (−127 °C, the
  DS18B20 libraries' "disconnected"), a short (+127.94 °C, all data bits set) or the
  power-on value 85 °C of a sensor that keeps resetting;
- :class:`Stuck`: the value freezes at the last sample before the start, times keep coming;
- :class:`Stale`: no new sample after the start (value and sample time frozen);
- :class:`Drift`: a bias growing at a constant rate [K/s];
- :class:`Offset`: a constant bias [K] (a loosened sensor);
- :class:`Swapped`: front and rear readings exchanged (cabling).

:class:`SensorHarness` is the hook: an ``Estimator`` that applies injectors to each measurement,
feeds the same faulted measurement to several estimators, records what each returns and hands
one of them (the *driver*) to the controller. With it ``simulate(mission, estimator=harness)``
runs the simulator's own closed loop unchanged while every estimator sees identical data.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from linewalk.core.interface import Command, Estimator, Measurement, WindingEstimate

MOTORS = ("front", "rear")
OPEN_CIRCUIT_C = -127.0
SHORT_CIRCUIT_C = 127.9375
POWER_ON_C = 85.0


class Injector(Protocol):
    def apply(self, m: Measurement) -> Measurement: ...


def _with(m: Measurement, **changes: float) -> Measurement:
    """``m`` with some float fields replaced (names checked by dataclasses.replace)."""
    return dataclasses.replace(m, **changes)  # type: ignore[arg-type]


def _fields(motor: str) -> tuple[str, str]:
    if motor not in MOTORS:
        raise ValueError(f"motor = {motor!r}: expected one of {', '.join(MOTORS)}")
    return f"flange_temperature_{motor}_c", f"flange_sample_time_{motor}_s"


@dataclass(slots=True)
class NotANumber:
    """From ``start_s`` [s] the sensor of ``motor`` reports NaN."""

    motor: str
    start_s: float

    def apply(self, m: Measurement) -> Measurement:
        value, _ = _fields(self.motor)
        if m.time_s < self.start_s:
            return m
        return _with(m, **{value: math.nan})


@dataclass(slots=True)
class FixedReading:
    """From ``start_s`` [s] the sensor of ``motor`` reads ``value_c`` [°C] at every sample."""

    motor: str
    start_s: float
    value_c: float = OPEN_CIRCUIT_C

    def apply(self, m: Measurement) -> Measurement:
        value, _ = _fields(self.motor)
        if m.time_s < self.start_s:
            return m
        return _with(m, **{value: self.value_c})


@dataclass(slots=True)
class Stuck:
    """From ``start_s`` [s] the reading of ``motor`` stays at its last value before it."""

    motor: str
    start_s: float
    _held: float = math.nan

    def apply(self, m: Measurement) -> Measurement:
        value, _ = _fields(self.motor)
        if m.time_s < self.start_s:
            self._held = getattr(m, value)
            return m
        return _with(m, **{value: self._held})


@dataclass(slots=True)
class Stale:
    """From ``start_s`` [s] no new sample of ``motor`` arrives (value and time frozen)."""

    motor: str
    start_s: float
    _held: tuple[float, float] = (math.nan, -math.inf)

    def apply(self, m: Measurement) -> Measurement:
        value, time = _fields(self.motor)
        if m.time_s < self.start_s:
            self._held = (getattr(m, value), getattr(m, time))
            return m
        return _with(m, **{value: self._held[0], time: self._held[1]})


@dataclass(slots=True)
class Drift:
    """From ``start_s`` [s] the reading of ``motor`` gains a bias ``rate_k_per_s``·(t − start)."""

    motor: str
    start_s: float
    rate_k_per_s: float

    def apply(self, m: Measurement) -> Measurement:
        value, _ = _fields(self.motor)
        if m.time_s < self.start_s:
            return m
        bias = self.rate_k_per_s * (m.time_s - self.start_s)
        return _with(m, **{value: getattr(m, value) + bias})


@dataclass(slots=True)
class Offset:
    """From ``start_s`` [s] the reading of ``motor`` is off by ``offset_k`` [K]."""

    motor: str
    start_s: float
    offset_k: float

    def apply(self, m: Measurement) -> Measurement:
        value, _ = _fields(self.motor)
        if m.time_s < self.start_s:
            return m
        return _with(m, **{value: getattr(m, value) + self.offset_k})


@dataclass(slots=True)
class Swapped:
    """From ``start_s`` [s] the front and rear readings (and their sample times) are exchanged."""

    start_s: float

    def apply(self, m: Measurement) -> Measurement:
        if m.time_s < self.start_s:
            return m
        return dataclasses.replace(
            m,
            flange_temperature_front_c=m.flange_temperature_rear_c,
            flange_temperature_rear_c=m.flange_temperature_front_c,
            flange_sample_time_front_s=m.flange_sample_time_rear_s,
            flange_sample_time_rear_s=m.flange_sample_time_front_s,
        )


@dataclass(slots=True)
class SensorHarness:
    """``Estimator`` that injects faults and fans the measurement out to several estimators.

    ``estimators`` maps a label to an estimator; ``driver`` names the one whose estimate goes to
    the controller. ``history[label]`` lists (time [s], estimate) for every step;
    ``measurements`` the faulted measurements (only if ``keep_measurements``).
    """

    estimators: dict[str, Estimator]
    driver: str
    injectors: Sequence[Injector] = ()
    keep_measurements: bool = False
    history: dict[str, list[tuple[float, WindingEstimate]]] = field(default_factory=dict)
    measurements: list[Measurement] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.driver not in self.estimators:
            raise ValueError(
                f"driver = {self.driver!r}: expected one of {', '.join(self.estimators)}"
            )
        self.history = {label: [] for label in self.estimators}

    def step(self, t_s: float, command: Command, measurement: Measurement) -> WindingEstimate:
        m = measurement
        for injector in self.injectors:
            m = injector.apply(m)
        if self.keep_measurements:
            self.measurements.append(m)
        out = {}
        for label, estimator in self.estimators.items():
            estimate = estimator.step(t_s, command, m)
            self.history[label].append((t_s, estimate))
            out[label] = estimate
        return out[self.driver]

    def pop_events(self) -> list[Any]:
        """The driving estimator's own events, if it has any (the simulator books them)."""
        own = getattr(self.estimators[self.driver], "pop_events", None)
        return list(own()) if own is not None else []
