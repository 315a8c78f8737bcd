"""The station's side of operator commands: who sends one (for the audit log), the check of
what an operator asks for against the station's and the robot's ranges, and the refusal with its
reason (:meth:`linewalk.edge.ground.station.GroundStation.send_command` signs and sends)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from linewalk.edge.telemetry.commands import CommandRanges
from linewalk.edge.telemetry.fields import finite_float
from linewalk.edge.telemetry.schema import COMMANDS


class CommandRefused(ValueError):
    """A command the ground station did not send; the message says why (shown to the user)."""


@dataclass(frozen=True, slots=True)
class Sender:
    """Who sends a command, for the audit log."""

    user: str
    role: str
    source: str  # "dashboard" or "cli"
    address: str


#: the sender of a command the station's own API sends (no user behind it)
LOCAL_SENDER = Sender("station", "admin", "api", "local")


def robot_ranges(status: Mapping[str, Any] | None) -> CommandRanges | None:
    """The ranges a robot announced in its status (None if it announced none, or nonsense)."""
    if not status or "temperature_difference_limit_min_k" not in status:
        return None
    try:
        return CommandRanges(
            temperature_difference_limit_min_k=status["temperature_difference_limit_min_k"],
            temperature_difference_limit_max_k=status["temperature_difference_limit_max_k"],
        )
    except (KeyError, ValidationError):
        return None


def checked_command(
    robot_id: str,
    command: str,
    value: Any,
    keys: Mapping[str, Any],
    limits: CommandRanges,
    robot: CommandRanges | None = None,
) -> float | None:
    """The ΔT_max a command sends (None for stop/resume), or CommandRefused with the reason:
    an unknown command, a robot without a key, a value for a command that takes none, a ΔT_max
    that is not a finite number within ``limits`` and the ``robot``'s own range (the value shown
    as given: ``'10'`` is text)."""
    if command not in COMMANDS:
        raise CommandRefused(
            f"command {str(command)[:40]!r}: expected one of {', '.join(COMMANDS)}"
        )
    if robot_id not in keys:
        raise CommandRefused(
            f"no command key for robot {str(robot_id)[:40]!r} (known: "
            f"{', '.join(sorted(keys)) or 'none'})"
        )
    if command != "set_temperature_difference_limit":
        if value is not None:
            raise CommandRefused(f"{command} takes no temperature_difference_limit_k")
        return None
    allowed = limits.narrowed(robot)
    lo = allowed.temperature_difference_limit_min_k
    hi = allowed.temperature_difference_limit_max_k
    number = finite_float(value)
    if number is None or not lo <= number <= hi:
        shown = repr(value)[:40] if isinstance(value, str) else str(value)[:40]
        whose = " (this station's and the robot's range)" if allowed is not limits else ""
        raise CommandRefused(
            f"temperature_difference_limit_k = {shown} K: expected a number from {lo:g} to "
            f"{hi:g} K{whose}"
        )
    return number
