"""Operator commands on the robot: verified on the MQTT thread (signature, expiry, counter, this
robot's own :class:`~linewalk.edge.telemetry.commands.CommandRanges`), made durable, queued, and
applied by the control loop at the start of its next period, so the controller is only ever
touched by the loop's own thread.

What a command changes is a setting of the robot, kept in its outbox database and in force
across restarts (a crash, a kill -9, a reboot) until another authenticated command changes it:

- the operator stop: written with the command counter, in one transaction, as soon as the
  command is verified (before it is applied); a runtime opened on that outbox starts held
  (``safety = operator_stop``) until an authenticated ``resume``;
- ΔT_max: written once the loop has checked it against the strategy (the release threshold) and
  before the robot answers that it accepted it; a runtime opened on that outbox runs with it,
  whatever the mission file says, and says so. It is applied and kept to the millikelvin.

The active settings (and the ranges) are reported in the robot's status message
(:meth:`OperatorCommands.settings`), announced again whenever one changes.
"""

from __future__ import annotations

import logging
import queue
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from linewalk.control.safety.supervised import Supervised
from linewalk.control.strategies import PaperPolicy
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.params.paper import PaperStrategyParams
from linewalk.core.params.safety import CLAMP_SPEED_FRACTION
from linewalk.core.vocabulary import Binding, EventKind
from linewalk.edge.runtime.loop_records import alarm_item
from linewalk.edge.telemetry.commands import (
    CommandRanges,
    CommandRejected,
    CommandVerifier,
    VerifiedCommand,
)
from linewalk.edge.telemetry.outbox import Outbox
from linewalk.edge.telemetry.schema import COMMANDS

log = logging.getLogger("linewalk.edge.runtime")

COMMAND_COUNTER_KEY = "last_command_counter"
#: 1 while an operator stop is in force
OPERATOR_STOP_KEY = "operator_stop"
#: the ΔT_max an operator set [mK] (absent: the mission's)
TEMPERATURE_DIFFERENCE_LIMIT_KEY = "temperature_difference_limit_mk"
MILLI = 1000

Item = tuple[str, dict[str, Any], float]


class OperatorGate:
    """Wraps the mission controller: after an operator ``stop`` it brakes to standstill in servo
    mode (speed setpoint 0), then holds on the clamp until ``resume`` (below the clamp's engage
    speed as the supervisor's halts do)."""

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
class CommandCounts:
    accepted: int = 0
    rejected: int = 0


def result_item(name: str, counter: int, reason: str, time_s: float) -> Item:
    """The command_result record of a command (accepted if ``reason`` is empty)."""
    return (
        "command_result",
        {
            "command": name if name in COMMANDS else "unknown",
            "counter": counter,
            "accepted": not reason,
            "reason": reason[:200],
        },
        time_s,
    )


class OperatorCommands:
    """The robot's operator commands and the settings they made (see the module's docstring).

    ``time_s`` gives the runtime's mission time (for the records), ``notify`` wakes the link
    after records were appended, ``on_settings`` (set by whoever announces the status) is
    called after a setting changed."""

    def __init__(
        self,
        robot_id: str,
        outbox: Outbox,
        gate: OperatorGate,
        controller: Supervised,
        *,
        command_key: bytes | None,
        ranges: CommandRanges,
        clock: Callable[[], float],
        time_s: Callable[[], float],
        notify: Callable[[], None],
    ) -> None:
        self.robot_id = robot_id
        self.outbox = outbox
        self.gate = gate
        self.controller = controller
        self.ranges = ranges
        self.time_s = time_s
        self.notify = notify
        self.on_settings: Callable[[], None] | None = None
        self.counts = CommandCounts()
        self.verifier = (
            None
            if command_key is None
            else CommandVerifier(
                robot_id,
                command_key,
                outbox.get_meta(COMMAND_COUNTER_KEY, -1),
                self._persist,
                clock,
                ranges,
            )
        )
        self._pending: queue.Queue[VerifiedCommand] = queue.Queue()
        #: an operator stop from an earlier boot still in force (alarmed once the loop starts)
        self.restored_stop = outbox.get_meta(OPERATOR_STOP_KEY, 0) == 1
        gate.stopped = self.restored_stop
        self._restore_temperature_difference_limit()

    # ------------------------------------------------------------ the settings
    def _policy(self) -> PaperPolicy | None:
        policy = getattr(self.controller, "policy", None)
        return policy if isinstance(policy, PaperPolicy) else None

    def temperature_difference_limit_k(self) -> float | None:
        """The ΔT_max in force [K] (None: the strategy has none)."""
        policy = self._policy()
        return None if policy is None else policy.params.temperature_difference_limit_k

    def settings(self) -> dict[str, Any]:
        """The active settings and the ranges commands may set, for the status message."""
        return {
            "operator_stop": self.gate.stopped,
            "temperature_difference_limit_k": self.temperature_difference_limit_k(),
            "temperature_difference_limit_min_k": self.ranges.temperature_difference_limit_min_k,
            "temperature_difference_limit_max_k": self.ranges.temperature_difference_limit_max_k,
        }

    def _set_temperature_difference_limit(self, value_k: float) -> str:
        """Apply a ΔT_max [K] (rounded to the millikelvin) if the strategy takes it; the reason
        it does not ('' when applied)."""
        policy = self._policy()
        if policy is None:
            return f"strategy {self.controller.name!r} has no ΔT_max"
        value_k = round(value_k * MILLI) / MILLI
        try:
            new = PaperStrategyParams.model_validate(
                {**policy.params.model_dump(), "temperature_difference_limit_k": value_k}
            )
        except ValidationError as error:
            return "; ".join(e["msg"].removeprefix("Value error, ") for e in error.errors())
        policy.params = policy.params.model_copy(
            update={"temperature_difference_limit_k": new.temperature_difference_limit_k}
        )
        return ""

    def _restore_temperature_difference_limit(self) -> None:
        stored = self.outbox.get_meta(TEMPERATURE_DIFFERENCE_LIMIT_KEY, -1)
        if stored < 0:
            return
        value = stored / MILLI
        mission = self.temperature_difference_limit_k()
        problem = self.ranges.temperature_difference_limit_problem(value)
        problem = problem or self._set_temperature_difference_limit(value)
        if problem:
            log.warning(
                "robot %s: the ΔT_max of %g K an operator set before this start is not applied "
                "(%s); running with the mission's",
                self.robot_id,
                value,
                problem,
            )
            return
        log.warning(
            "robot %s: ΔT_max = %g K, set by an operator before this start, is in force (the "
            "mission says %s K) until another command changes it",
            self.robot_id,
            value,
            "no" if mission is None else f"{mission:g}",
        )

    def start_items(self, position_m: float | None) -> list[Item]:
        """The alarm of a stop restored from before this start (once, when the loop starts)."""
        if not self.restored_stop:
            return []
        self.restored_stop = False
        reason = (
            "held: an operator stop from before this start is in force until an "
            "authenticated resume"
        )
        return [alarm_item(EventKind.OPERATOR_STOP, reason, position_m, self.time_s())]

    # ------------------------------------------------------------ the MQTT thread
    def _persist(self, command: VerifiedCommand) -> None:
        """Make an accepted command durable before it is applied: the counter to keep (against
        replay) and, for stop/resume, whether the robot is held (one transaction)."""
        values = {}
        if command.kept_counter is not None:
            values[COMMAND_COUNTER_KEY] = command.kept_counter
        if command.name in ("stop", "resume"):
            values[OPERATOR_STOP_KEY] = int(command.name == "stop")
        if values:
            self.outbox.set_meta_many(values)

    def on_command(self, payload: bytes) -> None:
        if self.verifier is None:
            self.reject(CommandRejected("this robot has no command key: commands are off"))
            return
        try:
            command = self.verifier.verify(payload)
        except CommandRejected as error:
            self.reject(error)
            return
        if command.kept_counter is None:
            log.warning(
                "robot %s: stop (counter %d) honoured although its counter or issue time is "
                "not fresh (the counter is not kept)",
                self.robot_id,
                command.counter,
            )
        self._pending.put(command)

    def reject(self, error: CommandRejected) -> None:
        """Log and report a command refused before it reached the loop."""
        self.counts.rejected += 1
        log.warning(
            "robot %s: command %s (counter %d) rejected: %s",
            self.robot_id,
            error.command,
            error.counter,
            error.reason,
        )
        t = self.time_s()
        reason = error.reason or "rejected"
        self.outbox.append_many(
            [
                result_item(error.command, error.counter, reason, t),
                alarm_item(EventKind.COMMAND_REJECTED, f"{error.command}: {reason}", None, t),
            ]
        )
        self.notify()

    # ------------------------------------------------------------ the loop's thread
    def apply_pending(self, position_m: float) -> None:
        """Apply every command verified since the last period, in order."""
        changed = False
        while not self._pending.empty():
            changed |= self._apply(self._pending.get_nowait(), position_m)
        if changed and self.on_settings is not None:
            self.on_settings()

    def _apply(self, command: VerifiedCommand, position_m: float) -> bool:
        """Apply one command and record its result; whether a setting changed."""
        name, reason = command.name, ""
        alarm: tuple[EventKind, str] | None
        if name in ("stop", "resume"):
            self.gate.stopped = name == "stop"
            alarm = (
                (EventKind.OPERATOR_STOP, "stop commanded from the ground")
                if name == "stop"
                else (EventKind.OPERATOR_RESUME, "resume commanded from the ground")
            )
        else:
            value = float(command.body["temperature_difference_limit_k"])
            reason = self._set_temperature_difference_limit(value)
            if not reason:  # durable before the robot says it accepted it
                self.outbox.set_meta(TEMPERATURE_DIFFERENCE_LIMIT_KEY, round(value * MILLI))
            alarm = (EventKind.COMMAND_REJECTED, f"{name}: {reason}") if reason else None
        t = self.time_s()
        items = [result_item(name, command.counter, reason, t)]
        if alarm is not None:
            items.append(alarm_item(alarm[0], alarm[1], position_m, t))
        if reason:
            self.counts.rejected += 1
            log.warning(
                "robot %s: command %s (counter %d) rejected: %s",
                self.robot_id,
                name,
                command.counter,
                reason,
            )
        else:
            self.counts.accepted += 1
            log.info(
                "robot %s: command %s (counter %d) applied", self.robot_id, name, command.counter
            )
        self.outbox.append_many(items)
        return not reason
