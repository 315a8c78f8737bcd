"""The robot runtime: the closed loop in real time (or a set multiple of it) on a hardware layer.

    loop = ClosedLoop(gate, estimator, hardware.apply, hardware.measure(0))   # linewalk.control.closed_loop
    each period:  operator commands queued since the last one are applied
                  command → hardware → plausibility → estimate (loop.step; the gate is the
                  mission controller unless stopped)
                  outbox.append(telemetry record); alarms on their rising edge

The controller object is the one the simulator uses (:mod:`linewalk.control.assemble`); it
runs unchanged.
Operator commands arrive on the MQTT thread, are verified there (signature, expiry, counter) and
queued; the control loop applies them at the start of its next period, so the controller is only
ever touched by the loop's own thread. An accepted ``stop`` is written to the outbox database (with
the command counter, in one transaction) before it is queued, so it survives a crash, a kill or a
reboot: a runtime opened on that outbox starts held (``safety = operator_stop``) until an
authenticated ``resume``.
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from linewalk.control.assemble import (
    build_controller,
    build_estimator,
    controller_setup,
    estimator_name,
)
from linewalk.control.closed_loop import ClosedLoop, frozen_heap
from linewalk.control.safety.supervised import Supervised
from linewalk.control.strategies import PaperPolicy
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.mission import Mission
from linewalk.core.params.paper import PaperStrategyParams
from linewalk.core.params.safety import CLAMP_SPEED_FRACTION
from linewalk.core.vocabulary import Binding, EventKind
from linewalk.edge.runtime.hardware import Hardware
from linewalk.edge.runtime.loop_records import RuntimeRecords, alarm_item
from linewalk.edge.runtime.loop_records import line_profile as line_profile
from linewalk.edge.runtime.plausibility import MeasurementCheck
from linewalk.edge.telemetry.commands import CommandRejected, CommandVerifier
from linewalk.edge.telemetry.outbox import Outbox
from linewalk.edge.telemetry.schema import COMMANDS

log = logging.getLogger("linewalk.edge.runtime")

COMMAND_COUNTER_KEY = "last_command_counter"
#: 1 while an operator stop is in force (kept in the outbox database across restarts)
OPERATOR_STOP_KEY = "operator_stop"


class OperatorGate:
    """Wraps the mission controller: after an operator ``stop`` it brakes to standstill in servo
    mode (speed setpoint 0), then holds on the clamp until ``resume``."""

    def __init__(self, controller: Supervised) -> None:
        self.controller = controller
        self.stopped = False

    def step(self, t_s: float, m: Measurement, est: WindingEstimate) -> Command:
        if not self.stopped or self.controller.supervisor.halt is not None:
            # a supervisor's halt (a hardware fault: its speed may be unknown) comes first
            return self.controller.step(t_s, m, est)
        clamp_speed = self.controller.safety.clamp_speed_m_per_s
        if m.clamped or abs(m.speed_m_per_s) <= CLAMP_SPEED_FRACTION * clamp_speed:
            return Command(Mode.HOLD, binding=Binding.OPERATOR_STOP)
        return Command(Mode.SERVO, speed_setpoint_m_per_s=0.0, binding=Binding.OPERATOR_STOP)


@dataclass(slots=True)
class RuntimeStats:
    steps: int = 0
    overruns: int = 0  # periods that ended later than their real-time deadline
    commands_accepted: int = 0
    commands_rejected: int = 0


class RobotRuntime(RuntimeRecords):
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
        #: an operator stop from an earlier boot still in force (alarmed once the loop starts)
        self.restored_stop = outbox.get_meta(OPERATOR_STOP_KEY, 0) == 1
        self.gate.stopped = self.restored_stop
        self.stats = RuntimeStats()
        self.verifier = (
            None
            if command_key is None
            else CommandVerifier(
                robot_id,
                command_key,
                outbox.get_meta(COMMAND_COUNTER_KEY, -1),
                self._persist,
                clock,
            )
        )
        self._commands: queue.Queue[dict[str, Any]] = queue.Queue()
        self._stop = threading.Event()
        self._edges: dict[str, bool] = {}
        self.t_s = 0.0
        self.finished = ""
        #: the check before departure also runs the twin (thermal stops, energy), not only the
        #: supervisor's envelope; its result once run
        self.check_twin = check_twin
        self.check_result: Any = None

    # ------------------------------------------------------------ commands (MQTT thread)
    def _persist(self, cmd: dict[str, Any]) -> None:
        """Make an accepted command durable before it is applied: its counter (against replay)
        and, for stop/resume, whether the robot is held (one transaction)."""
        values = {COMMAND_COUNTER_KEY: int(cmd["counter"])}
        if cmd["command"] in ("stop", "resume"):
            values[OPERATOR_STOP_KEY] = int(cmd["command"] == "stop")
        self.outbox.set_meta_many(values)

    def on_command(self, payload: bytes) -> None:
        if self.verifier is None:
            self._reject(CommandRejected("this robot has no command key: commands are off"))
            return
        try:
            cmd = self.verifier.verify(payload)
        except CommandRejected as error:
            self._reject(error)
            return
        self._commands.put(cmd)

    def _reject(self, error: CommandRejected) -> None:
        self.stats.commands_rejected += 1
        log.warning(
            "robot %s: command %s (counter %d) rejected: %s",
            self.robot_id,
            error.command,
            error.counter,
            error.reason,
        )
        t = self.t_s
        self.outbox.append_many(
            [
                (
                    "command_result",
                    {
                        "command": error.command if error.command in COMMANDS else "unknown",
                        "counter": error.counter,
                        "accepted": False,
                        "reason": error.reason[:200],
                    },
                    t,
                ),
                (
                    "alarm",
                    {
                        "alarm": EventKind.COMMAND_REJECTED.value,
                        "position_m": None,
                        "reason": f"{error.command}: {error.reason}"[:200],
                    },
                    t,
                ),
            ]
        )
        self._notify()

    def _apply(self, cmd: dict[str, Any], m: Measurement) -> None:
        name = cmd["command"]
        reason = ""
        alarm: tuple[EventKind, str] | None = None
        if name == "stop":
            self.gate.stopped = True
            alarm = (EventKind.OPERATOR_STOP, "stop commanded from the ground")
        elif name == "resume":
            self.gate.stopped = False
            alarm = (EventKind.OPERATOR_RESUME, "resume commanded from the ground")
        else:
            policy = getattr(self.controller, "policy", None)
            value = cmd["temperature_difference_limit_k"]
            if not isinstance(policy, PaperPolicy):
                reason = f"strategy {self.controller.name!r} has no ΔT_max"
            else:
                try:
                    new = PaperStrategyParams.model_validate(
                        {**policy.params.model_dump(), "temperature_difference_limit_k": value}
                    )
                    policy.params = policy.params.model_copy(
                        update={
                            "temperature_difference_limit_k": new.temperature_difference_limit_k
                        }
                    )
                except ValidationError as error:
                    reason = "; ".join(
                        e["msg"].removeprefix("Value error, ") for e in error.errors()
                    )
        accepted = not reason
        if accepted:
            self.stats.commands_accepted += 1
            log.info(
                "robot %s: command %s (counter %d) applied", self.robot_id, name, cmd["counter"]
            )
        else:
            self.stats.commands_rejected += 1
            log.warning(
                "robot %s: command %s (counter %d) rejected: %s",
                self.robot_id,
                name,
                cmd["counter"],
                reason,
            )
            alarm = (EventKind.COMMAND_REJECTED, f"{name}: {reason}")
        items: list[tuple[str, dict[str, Any], float]] = [
            (
                "command_result",
                {
                    "command": name,
                    "counter": cmd["counter"],
                    "accepted": accepted,
                    "reason": reason[:200],
                },
                self.t_s,
            )
        ]
        if alarm is not None:
            items.append(
                (
                    "alarm",
                    {"alarm": alarm[0].value, "reason": alarm[1][:200], "position_m": m.position_m},
                    self.t_s,
                )
            )
        self.outbox.append_many(items)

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

    def run(self) -> str:
        """Run until the mission ends, the time limit, or :meth:`stop`; why it ended."""
        h = self.step_s
        line_end = self.mission.line.total_arc_length_m - 1e-6
        battery_min = self.mission.robot.battery.min_state_of_charge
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
        if self.restored_stop:
            first.append(
                alarm_item(
                    EventKind.OPERATOR_STOP,
                    "held: an operator stop from "
                    "before this start is in force until an authenticated "
                    "resume",
                    loop.measurement.position_m,
                    self.t_s,
                )
            )
            self.restored_stop = False
        self.outbox.append_many(first)
        self._notify()
        with frozen_heap():  # what was built before departure lives for the mission
            start = time.monotonic()
            next_telemetry = self.telemetry_period_s
            while not self._stop.is_set():
                while not self._commands.empty():
                    self._apply(self._commands.get_nowait(), loop.measurement)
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
                end: EventKind | None = None
                if m.position_m >= line_end:
                    end = EventKind.MISSION_COMPLETE
                elif m.state_of_charge <= battery_min:
                    end = EventKind.BATTERY_EMPTY
                elif self.t_s >= self.max_time_s:
                    end = EventKind.TIMEOUT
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
