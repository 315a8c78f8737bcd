"""The supervisor's guard of the brake resistor R_Z (issue 24 item 5).

The rear channel burns its braking energy in R_Z; the robot has no thermometer on it, but it knows
the duty it applied and the rear current it measured, so it runs the same lumped node as the
plant (:class:`~linewalk.control.estimation.brake_resistor.BrakeResistorEstimator`). When that
estimate nears the robot's ``resistor_max_temperature_c`` the guard escalates, each level an
event ``brake_resistor_hot`` with the estimate and the limit, each command it reshapes bound
``brake_resistor``:

1. within ``brake_resistor_front_margin_k``: **more to the front** — the same braking force with
   the front at its hard limit (λ up) and the rear making up only the rest;
2. within ``brake_resistor_powered_margin_k``: **powered braking** — servo mode at the reference
   speed (the amplifiers brake; R_Z carries no current and cools);
3. within ``brake_resistor_stop_margin_k``: **a stop** — servo to standstill, then the clamp,
   until the estimate has cooled below the powered level.

A level is left when the estimate falls :data:`HYSTERESIS_K` below the threshold that entered it.
The supervisor calls :meth:`ResistorGuard.observe` with each measurement, :meth:`ResistorGuard.apply`
on the command it would send (not on its halts or the thermal stop, which need no chopper) and
:meth:`ResistorGuard.applied` with what it sent.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import Protocol

from linewalk.control.braking import BrakingModel
from linewalk.core.interface import Command, EventKind, Measurement, Mode, WindingEstimate
from linewalk.core.params.safety import CLAMP_SPEED_FRACTION, SupervisorParams
from linewalk.core.vocabulary import Binding

#: a level is left this far below the threshold that entered it [K]
HYSTERESIS_K = 5.0


class ResistorLevel(enum.IntEnum):
    """The guard's escalation, mildest first."""

    NOMINAL = 0
    FRONT = 1
    POWERED = 2
    STOP = 3


LEVEL_WORDS = {
    ResistorLevel.FRONT: "more braking to the front",
    ResistorLevel.POWERED: "powered braking",
    ResistorLevel.STOP: "a stop to cool",
}


def thresholds_c(limit_c: float, params: SupervisorParams) -> dict[ResistorLevel, float]:
    """The estimate's temperature [°C] at which each level begins."""
    return {
        ResistorLevel.FRONT: limit_c - params.brake_resistor_front_margin_k,
        ResistorLevel.POWERED: limit_c - params.brake_resistor_powered_margin_k,
        ResistorLevel.STOP: limit_c - params.brake_resistor_stop_margin_k,
    }


def level_for(
    temperature_c: float, current: ResistorLevel, thresholds: dict[ResistorLevel, float]
) -> ResistorLevel:
    """The level for an estimate: the highest whose threshold it reaches, or the current one
    while the estimate stays within its hysteresis."""
    level = ResistorLevel.NOMINAL
    for candidate, start_c in thresholds.items():
        if temperature_c >= start_c:
            level = candidate
    if level < current and temperature_c > thresholds[current] - HYSTERESIS_K:
        return current
    return level


Emit = Callable[..., None]


class ResistorEstimate(Protocol):
    """What the guard needs of its estimator
    (:class:`linewalk.control.estimation.brake_resistor.BrakeResistorEstimator`; control.assemble
    hands it in)."""

    temperature_c: float

    def start(self, m: Measurement) -> None: ...

    def step(
        self, dt_s: float, applied: Command, m: Measurement, winding_rear_c: float
    ) -> float: ...


class ResistorGuard:
    """The estimate, its level and the commands it reshapes."""

    def __init__(
        self,
        estimator: ResistorEstimate,
        model: BrakingModel,
        params: SupervisorParams,
        period_s: float,
    ) -> None:
        self.model = model
        self.period_s = period_s
        self.estimator = estimator
        self.limit_c = model.dt.robot.brake_chopper.resistor_max_temperature_c
        self.thresholds = thresholds_c(self.limit_c, params)
        self.level = ResistorLevel.NOMINAL
        self._applied: Command | None = None
        self._clamp_speed = CLAMP_SPEED_FRACTION * model.dt.robot.clamp.max_engage_speed_m_per_s

    @property
    def temperature_c(self) -> float:
        """The estimate now [°C] (NaN before the first measurement)."""
        return self.estimator.temperature_c

    def observe(self, m: Measurement, est: WindingEstimate, emit: Emit) -> None:
        """Advance the estimate over the step just driven and set the level (an event when it
        rises)."""
        if self._applied is None:
            self.estimator.start(m)
        else:
            self.estimator.step(self.period_s, self._applied, m, est.winding_rear_c)
        level = level_for(self.estimator.temperature_c, self.level, self.thresholds)
        if level > self.level:
            self._event(m, level, emit)
        self.level = level

    def _event(self, m: Measurement, level: ResistorLevel, emit: Emit) -> None:
        t = self.estimator.temperature_c
        emit(
            EventKind.BRAKE_RESISTOR_HOT,
            m,
            f"brake resistor at {t:.1f} °C (estimate), limit {self.limit_c:g} °C: "
            f"{LEVEL_WORDS[level]}",
            level=int(level),
            temperature_c=t,
            limit_c=self.limit_c,
        )

    def applied(self, command: Command) -> None:
        """The command the supervisor sent this period (the next step's heat)."""
        self._applied = command

    def apply(
        self, m: Measurement, est: WindingEstimate, command: Command, reference_m_per_s: float
    ) -> Command:
        """The command with the level's remedy (unchanged at NOMINAL, or where it does not use
        the chopper)."""
        if self.level is ResistorLevel.STOP:
            if m.clamped or abs(m.speed_m_per_s) <= self._clamp_speed:
                return Command(Mode.HOLD, binding=Binding.BRAKE_RESISTOR)
            return Command(Mode.SERVO, speed_setpoint_m_per_s=0.0, binding=Binding.BRAKE_RESISTOR)
        if command.mode is not Mode.BRAKE or command.rear_duty <= 0.0:
            return command
        if self.level is ResistorLevel.POWERED:
            return Command(
                Mode.SERVO,
                speed_setpoint_m_per_s=reference_m_per_s,
                binding=Binding.BRAKE_RESISTOR,
            )
        if self.level is ResistorLevel.FRONT:
            return self._more_to_front(m, est, command)
        return command

    def _more_to_front(self, m: Measurement, est: WindingEstimate, command: Command) -> Command:
        """The command's braking force with the front at its hard limit."""
        model = self.model
        v = max(m.speed_m_per_s, 0.0)
        force = model.braking_force_n(
            command.front_current_a, command.rear_duty, v, est.winding_rear_c
        )
        alloc = model.allocate(force, float("inf"), v, est.winding_front_c, est.winding_rear_c)
        if alloc.rear_duty >= command.rear_duty:  # the front has nothing more to give
            return command
        return alloc.command(Binding.BRAKE_RESISTOR)
