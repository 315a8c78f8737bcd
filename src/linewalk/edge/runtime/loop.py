"""The robot runtime: the closed loop in real time (or a set multiple of it) on a hardware layer.

    loop = ClosedLoop(gate, estimator, hardware.apply, hardware.measure(0))   # linewalk.control.closed_loop
    each period:  operator commands queued since the last one are applied
                  command → hardware → plausibility → estimate (loop.step; the gate is the
                  mission controller unless stopped)
                  outbox.append(telemetry record); alarms on their rising edge

The controller object is the one the simulator uses (:mod:`linewalk.control.assemble`); it runs
unchanged.
Operator commands (:mod:`linewalk.edge.runtime.operator`) arrive on the MQTT thread, are verified
there and queued; the control loop applies them at the start of its next period. What they set
(the operator stop, ΔT_max) is kept in the outbox database and in force across restarts.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from linewalk.control.assemble import (
    build_controller,
    build_estimator,
    controller_setup,
    estimator_name,
)
from linewalk.control.closed_loop import ClosedLoop, frozen_heap
from linewalk.core.interface import Command, Measurement
from linewalk.core.mission import Mission
from linewalk.core.vocabulary import EventKind
from linewalk.edge.runtime.hardware import Hardware
from linewalk.edge.runtime.loop_records import RuntimeRecords, alarm_item
from linewalk.edge.runtime.loop_records import line_profile as line_profile
from linewalk.edge.runtime.operator import CommandCounts, OperatorCommands, OperatorGate
from linewalk.edge.runtime.plausibility import MeasurementCheck
from linewalk.edge.telemetry.commands import CommandRanges
from linewalk.edge.telemetry.outbox import Outbox

log = logging.getLogger("linewalk.edge.runtime")


@dataclass(slots=True)
class RuntimeStats:
    steps: int = 0
    overruns: int = 0  # periods that ended later than their real-time deadline
    commands: CommandCounts = dataclasses.field(default_factory=CommandCounts)

    @property
    def commands_accepted(self) -> int:
        return self.commands.accepted

    @property
    def commands_rejected(self) -> int:
        return self.commands.rejected


class RobotRuntime(RuntimeRecords):
    gate: OperatorGate

    def __init__(
        self,
        mission: Mission,
        hardware: Hardware,
        outbox: Outbox,
        robot_id: str,
        *,
        command_key: bytes | None = None,
        strategy: str | None = None,
        speedup: float = 1.0,
        telemetry_period_s: float | None = None,
        max_time_s: float | None = None,
        on_record: Callable[[], None] | None = None,
        clock: Callable[[], float] = time.time,
        check_twin: bool = False,
        command_ranges: CommandRanges | None = None,
    ) -> None:
        cfg = mission.config
        if cfg.optimal.plan_clock != "threaded":
            # on the robot the look-ahead's plans are solved on a worker thread: the control
            # step never waits for one (the twin's default clock is the reproducible one)
            optimal = cfg.optimal.model_copy(update={"plan_clock": "threaded"})
            cfg = cfg.model_copy(update={"optimal": optimal})
            mission = dataclasses.replace(mission, config=cfg)
        self.mission = mission
        self.hardware = hardware
        self.outbox = outbox
        self.robot_id = robot_id
        self.speedup = speedup
        self.step_s = cfg.simulation.step_s
        self.telemetry_period_s = telemetry_period_s or self.step_s
        self.max_time_s = cfg.simulation.max_time_s if max_time_s is None else max_time_s
        self.on_record = on_record
        air = mission.motor_air()  # the forecast, where the mission has [weather]
        setup = controller_setup(mission, air=air, source="robot")
        self.controller = build_controller(strategy or cfg.strategy, setup)
        self.estimator = build_estimator(
            estimator_name(strategy or cfg.strategy, cfg.estimator), mission.drivetrain(), air
        )
        self.gate = OperatorGate(self.controller)
        #: every measurement of the hardware passes this before anything uses it
        self.plausibility = MeasurementCheck(
            mission.line.total_arc_length_m, mission.robot.max_speed_m_per_s
        )
        self.t_s = 0.0
        self.operator = self._operator(command_key, command_ranges or CommandRanges(), clock)
        self.stats = RuntimeStats(commands=self.operator.counts)
        self._stop = threading.Event()
        self._edges: dict[str, bool] = {}
        self.finished = ""
        #: the check before departure also runs the twin (thermal stops, energy), not only the
        #: supervisor's envelope; its result once run
        self.check_twin = check_twin
        self.check_result: Any = None

    # ------------------------------------------------------------ commands
    def _operator(
        self, command_key: bytes | None, ranges: CommandRanges, clock: Callable[[], float]
    ) -> OperatorCommands:
        """The operator's commands on this runtime (the settings of an earlier boot restored)."""
        return OperatorCommands(
            self.robot_id,
            self.outbox,
            self.gate,
            self.controller,
            command_key=command_key,
            ranges=ranges,
            clock=clock,
            time_s=lambda: self.t_s,
            notify=self._notify,
        )

    def on_command(self, payload: bytes) -> None:
        """A command's payload, as it came from the broker (called on the MQTT thread)."""
        self.operator.on_command(payload)

    # ------------------------------------------------------------ loop
    def stop(self) -> None:
        self._stop.set()

    def _notify(self) -> None:
        if self.on_record is not None:
            self.on_record()

    def _checked(self, m: Measurement, dt_s: float | None) -> Measurement:
        """The hardware's measurement with only plausible values; each new fault goes to the
        supervisor (a ``hardware_fault`` alarm and a halt on the clamp) and the log."""
        m, faults = self.plausibility.check(m, dt_s)
        for fault in faults:
            log.error(
                "robot %s: hardware fault at %.1f s: %s", self.robot_id, m.time_s, fault.message
            )
            self.controller.supervisor.hardware_fault(
                m, fault.message, speed_trusted=self.plausibility.speed_trusted
            )
        return m

    def _actuate(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        return self._checked(self.hardware.apply(t_s, dt_s, command), dt_s)

    def departure_check(self) -> tuple[str, dict[str, Any], float]:
        """The check before departure (linewalk.running.planning.check, the supervisor's own envelope;
        with ``check_twin`` a twin run for thermal stops and energy too) as one alarm: the
        verdict and the first stretches it lists."""
        from linewalk.running.planning.check import check_mission

        check = check_mission(
            self.mission, strategy=self.controller.name, simulate_run=self.check_twin
        )
        lines = check.lines()
        reason = lines[-1] + "".join(
            f"; {s.kind} {s.start_m:.0f}-{s.end_m:.0f} m ({s.span})"
            for s in check.stretches
            if s.reached
        )
        self.check_result = check
        return alarm_item(EventKind.DEPARTURE_CHECK, reason, 0.0, self.t_s)

    def _ending(self, m: Measurement) -> EventKind | None:
        """Why the runtime ends after this step (the mission's end, an empty battery, the time
        limit), or None."""
        if m.position_m >= self.mission.line.total_arc_length_m - 1e-6:
            return EventKind.MISSION_COMPLETE
        if m.state_of_charge <= self.mission.robot.battery.min_state_of_charge:
            return EventKind.BATTERY_EMPTY
        if self.t_s >= self.max_time_s:
            return EventKind.TIMEOUT
        return None

    def run(self) -> str:
        """Run until the mission ends, the time limit, or :meth:`stop`; why it ended."""
        h = self.step_s
        loop = ClosedLoop(
            self.gate,
            self.estimator,
            self._actuate,
            self._checked(self.hardware.measure(self.t_s), None),
            self.t_s,
        )
        first: list[tuple[str, dict[str, Any], float]] = [
            ("telemetry", self.telemetry(loop.measurement, loop.estimate, loop.command), self.t_s),
            self.departure_check(),
        ]
        first += self.operator.start_items(loop.measurement.position_m)
        self.outbox.append_many(first)
        self._notify()
        with frozen_heap():  # what was built before departure lives for the mission
            start = time.monotonic()
            next_telemetry = self.telemetry_period_s
            while not self._stop.is_set():
                self.operator.apply_pending(loop.measurement.position_m)
                prev_safety = self.controller.safety_state
                step = loop.step(h)
                self.t_s, command, m, est = (
                    step.time_s,
                    step.command,
                    step.measurement,
                    step.estimate,
                )
                self.stats.steps += 1
                items = self._alarms(m, command, prev_safety)
                if self.t_s + 1e-9 >= next_telemetry or items:
                    items.insert(0, ("telemetry", self.telemetry(m, est, command), self.t_s))
                    next_telemetry += self.telemetry_period_s
                end = self._ending(m)
                if end is not None:
                    items.append(
                        alarm_item(end, f"runtime ended: {end.value}", m.position_m, self.t_s)
                    )
                if items:
                    self.outbox.append_many(items)
                    self._notify()
                if end is not None:
                    self.finished = end.value
                    return end.value
                if self.speedup > 0:
                    delay = start + self.t_s / self.speedup - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                    else:
                        self.stats.overruns += 1
            self.finished = "stopped"
            return "stopped"
