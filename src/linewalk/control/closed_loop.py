"""The closed loop's step, written once: the simulator and the robot runtime both call it.

    start:  measurement = plant.measure(t0)
            estimate = estimator.step(t0, Command(HOLD), measurement)
    step:   command = controller.step(t, measurement, estimate)
            measurement = actuate(t, dt, command);  t += dt
            estimate = estimator.step(t, command, measurement)

The estimator runs once per measurement, right after it and at its time, so the estimate a
record carries belongs to the same instant as the measurement (and, in the simulator, the truth)
beside it, and the controller's next step sees both. ``actuate`` is the simulated plant's
``step`` or the hardware layer's ``apply``; the controller never sees anything else.
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import NamedTuple, Protocol

from linewalk.core.interface import Command, Estimator, Measurement, Mode, WindingEstimate


class Steps(Protocol):
    """The controller's side of the step interface (``linewalk.core.interface.Controller``)."""

    def step(self, t_s: float, measurement: Measurement, estimate: WindingEstimate) -> Command: ...


#: drive the actuators for one period: (t [s], dt [s], command) -> the measurement at t + dt
Actuate = Callable[[float, float, Command], Measurement]


class LoopStep(NamedTuple):
    """What one step produced: the command applied over the period, and the measurement and
    estimate at its end (``time_s``)."""

    time_s: float
    command: Command
    measurement: Measurement
    estimate: WindingEstimate


class ClosedLoop:
    """The loop's state between steps: time, the last command, measurement and estimate."""

    def __init__(
        self,
        controller: Steps,
        estimator: Estimator,
        actuate: Actuate,
        measurement: Measurement,
        t_s: float = 0.0,
    ) -> None:
        self.controller = controller
        self.estimator = estimator
        self.actuate = actuate
        self.time_s = t_s
        self.command = Command(Mode.HOLD)
        self.measurement = measurement
        self.estimate = estimator.step(t_s, self.command, measurement)

    def step(self, dt_s: float) -> LoopStep:
        """One control period of ``dt_s`` [s]: control, actuate, estimate."""
        t = self.time_s
        command = self.controller.step(t, self.measurement, self.estimate)
        measurement = self.actuate(t, dt_s, command)
        t += dt_s
        estimate = self.estimator.step(t, command, measurement)
        self.time_s, self.command = t, command
        self.measurement, self.estimate = measurement, estimate
        return LoopStep(t, command, measurement, estimate)


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Run a mission with what was built before it (line, route, plans' tables, the check's
    twin run, in a benchmark earlier runs' results) frozen out of the garbage collector's reach:
    a full collection during the mission then scans only the mission's own objects. Without it
    a 20-30 ms gen-2 pause over the whole heap landed inside control steps (issue 11's planner
    suite). Unfrozen on leaving, so what the mission leaves behind can be collected."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
