"""The ground station's records: a checked message of a batch, the log limiter, a command's
sender, the refusal of a command and the station's counters (:mod:`linewalk.edge.ground.station`,
whose docstring describes what the station does)."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from linewalk.edge.ground.config import CommandLimits
from linewalk.edge.telemetry.fields import finite_float
from linewalk.edge.telemetry.schema import COMMANDS, SchemaError, parse_topic

log = logging.getLogger("linewalk.edge.ground")


@dataclass(slots=True)
class _Message:
    """One message of a batch, checked: what it adds to the store."""

    topic: str
    robot_id: str  # "?" if the topic names none
    records: list[tuple[str, str, dict[str, Any]]] = field(default_factory=list)
    refused: list[tuple[str, str, int, str, str]] = field(default_factory=list)
    rejections: list[tuple[str, str]] = field(default_factory=list)
    status: dict[str, Any] | None = None
    profile: dict[str, Any] | None = None


def _robot_of(name: str) -> str:
    try:
        return parse_topic(name)[0]
    except SchemaError:
        return "?"


class LogLimiter:
    """At most ``per_window`` log lines per key (a robot) in ``window_s``; the number held back
    is logged when the key's next window opens. Bounded: at most ``max_keys`` keys."""

    def __init__(
        self,
        per_window: int = 10,
        window_s: float = 60.0,
        clock: Callable[[], float] = time.monotonic,
        max_keys: int = 1000,
    ) -> None:
        self.per_window = per_window
        self.window_s = window_s
        self.clock = clock
        self.max_keys = max_keys
        self._windows: dict[str, list[float]] = {}  # key -> [start, logged, held back]
        self.suppressed = 0

    def allow(self, key: str) -> bool:
        now = self.clock()
        window = self._windows.get(key)
        if window is None or now - window[0] >= self.window_s:
            if window is not None and window[2]:
                log.warning(
                    "ground: %d more warnings about %s in %g s were not logged one by one "
                    "(see the rejections on the admin page)",
                    int(window[2]),
                    key,
                    self.window_s,
                )
            if window is None and len(self._windows) >= self.max_keys:
                self._windows.clear()
            window = self._windows[key] = [now, 0, 0]
        if window[1] < self.per_window:
            window[1] += 1
            return True
        window[2] += 1
        self.suppressed += 1
        return False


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


@dataclass(slots=True)
class StationStats:
    messages: int = 0
    stored: int = 0
    duplicates: int = 0
    rejected: int = 0
    acks: int = 0
    commands_sent: int = 0
    broker_connects: int = 0
    broker_disconnects: int = 0


def checked_command(
    robot_id: str, command: str, value: Any, keys: Mapping[str, Any], limits: CommandLimits
) -> float | None:
    """The ΔT_max a command sends (None for stop/resume), or CommandRefused with the reason:
    an unknown command, a robot without a key, a value for a command that takes none, a ΔT_max
    that is not a finite number within ``limits`` (the value shown as given: ``'10'`` is text)."""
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
    lo = limits.temperature_difference_limit_min_k
    hi = limits.temperature_difference_limit_max_k
    number = finite_float(value)
    if number is None or not lo <= number <= hi:
        shown = repr(value)[:40] if isinstance(value, str) else str(value)[:40]
        raise CommandRefused(
            f"temperature_difference_limit_k = {shown} K: expected a number from {lo:g} to {hi:g} K"
        )
    return number
