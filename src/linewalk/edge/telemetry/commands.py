"""Signed operator commands (ground → robot): HMAC-SHA256 over a canonical encoding, a counter
bound to the signed time and an expiry time against replay, and the ranges a command's values
must lie in (:class:`CommandRanges`, the one home of them: the robot checks against it, the
ground station's ``[commands]`` section is one, and the dashboard shows it).

Canonical encoding: the command object without ``hmac_sha256``, as UTF-8 JSON with sorted keys,
no whitespace (separators ``,`` and ``:``), ASCII escapes and no NaN, prefixed by the domain
string ``linewalk-command-v1\\n``. The MAC key is per robot (32 random bytes, hex in a file).

The robot accepts a command only if, in this order: it parses and matches the schema; it is for
this robot; its MAC verifies (constant-time compare); it has not expired and its lifetime is at
most :data:`MAX_LIFETIME_S`; then, for every command but ``stop``: ``issued_unix_s`` is not in
the future beyond the clock skew; its counter is above the last accepted one (kept durably by the
robot, so a replay after a restart is still refused) and bound to time: a counter stands for the
ground's clock in milliseconds (:data:`COUNTER_PER_S`), and one beyond its own issue time plus
:data:`CLOCK_SKEW_S`, or more than :data:`COUNTER_WINDOW_S` ahead of the robot's clock, is refused
(so one leaked key cannot push the durable counter out of reach); its value lies in the robot's
:class:`CommandRanges`.

A correctly signed, unexpired ``stop`` for this robot is honoured whatever its counter and issue
time: replaying a stop can only stop the robot again, and no counter, clock or earlier command
can keep the operator's stop from the robot. Its counter is kept only if it passes the checks
above (a stop can never jam the counter). Every rejection carries its reason for the log.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pydantic import Field, model_validator

from linewalk.core.params.base import Record, check
from linewalk.edge.telemetry.schema import (
    COMMAND_FIELDS,
    MAX_CONTROL_MESSAGE_BYTES,
    SCHEMA_VERSION,
    TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K,
    SchemaError,
    check_fields,
    check_robot_id,
    decode_json,
)

log = logging.getLogger("linewalk.edge.telemetry")

DOMAIN = b"linewalk-command-v1\n"
MAX_LIFETIME_S = 120.0
CLOCK_SKEW_S = 30.0
DEFAULT_LIFETIME_S = 30.0
#: a counter is (at least) the ground's wall clock in milliseconds when it was issued
COUNTER_PER_S = 1000
#: the most a counter may be ahead of the robot's own clock [s]: the durable counter can never be
#: pushed further ahead than this (a counter stored beyond it, before this rule, is lowered)
COUNTER_WINDOW_S = CLOCK_SKEW_S


class CommandRanges(Record):
    """The values an operator command may set: the robot refuses a command outside its own
    ranges, the ground station's ``[commands]`` section is one (it refuses outside it and
    outside the range the robot announces in its status), and the dashboard shows them.

    The defaults bracket the paper's ΔT_max of 8 K (Fig. 16, released at 6 K) from a quarter to
    two and a half times it: below 2 K the strategy would steer on the estimator's noise, above
    20 K it no longer protects the windings' shared life; both are the project's choice."""

    temperature_difference_limit_min_k: float = Field(
        default=2.0, gt=0.0, le=TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K[1], allow_inf_nan=False
    )
    temperature_difference_limit_max_k: float = Field(
        default=20.0, gt=0.0, le=TEMPERATURE_DIFFERENCE_LIMIT_WIRE_K[1], allow_inf_nan=False
    )

    @model_validator(mode="after")
    def _ordered(self) -> CommandRanges:
        check(
            self.temperature_difference_limit_min_k < self.temperature_difference_limit_max_k,
            "temperature_difference_limit_max_k",
            self.temperature_difference_limit_max_k,
            f"above temperature_difference_limit_min_k = "
            f"{self.temperature_difference_limit_min_k} K",
        )
        return self

    def temperature_difference_limit_problem(self, value_k: float) -> str:
        """Why ``value_k`` [K] is outside the range ('' if it is within)."""
        lo, hi = self.temperature_difference_limit_min_k, self.temperature_difference_limit_max_k
        if lo <= value_k <= hi:
            return ""
        return f"temperature_difference_limit_k = {value_k:g} K: expected {lo:g} to {hi:g} K"

    def narrowed(self, other: CommandRanges | None) -> CommandRanges:
        """The values both ranges allow (``self`` if ``other`` is None or they do not overlap:
        then every value is refused by one side, which says why)."""
        if other is None:
            return self
        lo = max(self.temperature_difference_limit_min_k, other.temperature_difference_limit_min_k)
        hi = min(self.temperature_difference_limit_max_k, other.temperature_difference_limit_max_k)
        if lo >= hi:
            return self
        return CommandRanges(
            temperature_difference_limit_min_k=lo, temperature_difference_limit_max_k=hi
        )


class CommandRejected(Exception):
    """Why a command was refused; ``command``/``counter`` are what could be read (for the log)."""

    def __init__(self, reason: str, command: str = "unknown", counter: int = -1) -> None:
        super().__init__(reason)
        self.reason = reason
        self.command = command
        self.counter = counter


def canonical(obj: dict[str, Any]) -> bytes:
    body = {k: v for k, v in obj.items() if k != "hmac_sha256"}
    return DOMAIN + json.dumps(
        body, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    ).encode("ascii")


def mac(key: bytes, obj: dict[str, Any]) -> str:
    return hmac.new(key, canonical(obj), hashlib.sha256).hexdigest()


def load_key(path: str) -> bytes:
    """A per-robot key file: 64 hex digits (32 bytes)."""
    with open(path, encoding="ascii") as handle:
        text = handle.read().strip()
    key = bytes.fromhex(text)
    if len(key) < 16:
        raise ValueError(f"{path}: key of {len(key)} bytes, expected at least 16")
    return key


def counter_at(unix_s: float) -> int:
    """The counter that stands for a wall-clock time [s since the epoch]."""
    return int(unix_s * COUNTER_PER_S)


def sign_command(
    key: bytes,
    robot_id: str,
    command: str,
    counter: int,
    *,
    temperature_difference_limit_k: float | None = None,
    lifetime_s: float = DEFAULT_LIFETIME_S,
    now_unix_s: float | None = None,
) -> bytes:
    """Encode and sign one command (the ground side)."""
    check_robot_id(robot_id)
    now = time.time() if now_unix_s is None else now_unix_s
    obj: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "robot_id": robot_id,
        "command": command,
        "counter": counter,
        "issued_unix_s": round(now, 3),
        "expires_unix_s": round(now + lifetime_s, 3),
        "temperature_difference_limit_k": temperature_difference_limit_k,
    }
    obj["hmac_sha256"] = mac(key, obj)
    return json.dumps(obj, separators=(",", ":")).encode()


@dataclass(frozen=True, slots=True)
class VerifiedCommand:
    """A command that passed every check: what to apply, and the counter to keep (None: the
    last accepted one stays, for a stop honoured with a counter that is stale or out of
    bounds)."""

    body: dict[str, Any]
    kept_counter: int | None

    @property
    def name(self) -> str:
        name: str = self.body["command"]
        return name

    @property
    def counter(self) -> int:
        counter: int = self.body["counter"]
        return counter


@dataclass
class CommandVerifier:
    """The robot side. ``last_counter`` is loaded from the robot's durable store (lowered to the
    robot's clock if it is beyond :data:`COUNTER_WINDOW_S` of it); ``persist`` gets every
    accepted command and must make it durable (the counter to keep, when there is one) before
    it returns, i.e. before the command is applied."""

    robot_id: str
    key: bytes
    last_counter: int
    persist: Callable[[VerifiedCommand], None]
    clock: Callable[[], float] = time.time
    ranges: CommandRanges = field(default_factory=CommandRanges)

    def __post_init__(self) -> None:
        now = self.clock()
        if self.last_counter > counter_at(now + COUNTER_WINDOW_S):
            log.warning(
                "robot %s: the stored command counter %d is beyond this robot's clock + %.0f s "
                "(a jammed counter): lowered to the clock's %d",
                self.robot_id,
                self.last_counter,
                COUNTER_WINDOW_S,
                counter_at(now),
            )
            self.last_counter = counter_at(now)

    def verify(self, payload: bytes) -> VerifiedCommand:
        obj, name, counter = self._authentic(payload)
        now = self.clock()
        try:
            self._check_fresh(obj, counter, now)
            fresh = True
        except CommandRejected:
            if name != "stop":
                raise
            fresh = False  # a stop is honoured whatever its counter; the counter is not kept
        if name == "set_temperature_difference_limit":
            problem = self.ranges.temperature_difference_limit_problem(
                obj["temperature_difference_limit_k"]
            )
            if problem:
                raise CommandRejected(f"{problem} (this robot's range)", name, counter)
        verified = VerifiedCommand(obj, counter if fresh else None)
        self.persist(verified)
        if fresh:
            self.last_counter = counter
        return verified

    def _authentic(self, payload: bytes) -> tuple[dict[str, Any], str, int]:
        """The command if it is well formed, for this robot, authentic and unexpired; its name
        and counter (as far as they could be read)."""
        try:
            obj = decode_json(payload, MAX_CONTROL_MESSAGE_BYTES, "command")
        except SchemaError as error:
            raise CommandRejected(str(error)) from None
        name = obj.get("command") if isinstance(obj, dict) else None
        counter = obj.get("counter") if isinstance(obj, dict) else None
        name = name if isinstance(name, str) and len(name) <= 40 else "unknown"
        counter = counter if isinstance(counter, int) and not isinstance(counter, bool) else -1
        try:
            check_fields(obj, COMMAND_FIELDS, "command")
        except SchemaError as error:
            raise CommandRejected(str(error), name, counter) from None
        if obj["robot_id"] != self.robot_id:
            raise CommandRejected(
                f"for robot {obj['robot_id']!r}, this is {self.robot_id!r}", name, counter
            )
        given = obj["hmac_sha256"]
        if not hmac.compare_digest(
            given.encode("ascii", "replace"), mac(self.key, obj).encode("ascii")
        ):
            raise CommandRejected("bad signature (hmac_sha256 does not verify)", name, counter)
        now = self.clock()
        if now > obj["expires_unix_s"]:
            raise CommandRejected(f"expired {now - obj['expires_unix_s']:.1f} s ago", name, counter)
        lifetime = obj["expires_unix_s"] - obj["issued_unix_s"]
        if lifetime > MAX_LIFETIME_S:
            raise CommandRejected(
                f"lifetime {lifetime:.0f} s exceeds {MAX_LIFETIME_S:.0f} s", name, counter
            )
        value = obj["temperature_difference_limit_k"]
        if (name == "set_temperature_difference_limit") != (value is not None):
            raise CommandRejected(
                "temperature_difference_limit_k must be given with, and only "
                "with, set_temperature_difference_limit",
                name,
                counter,
            )
        return obj, name, counter

    def _check_fresh(self, obj: dict[str, Any], counter: int, now: float) -> None:
        """CommandRejected unless the command was issued now (within the skew) and its counter
        is new and bound to time."""
        name, issued = obj["command"], obj["issued_unix_s"]
        if issued > now + CLOCK_SKEW_S:
            raise CommandRejected(f"issued {issued - now:.0f} s in the future", name, counter)
        if counter <= self.last_counter:
            raise CommandRejected(
                f"replay: counter {counter} <= last accepted {self.last_counter}", name, counter
            )
        if counter > counter_at(issued + CLOCK_SKEW_S):
            raise CommandRejected(
                f"counter {counter} is beyond its issue time + {CLOCK_SKEW_S:.0f} s "
                f"(at most {counter_at(issued + CLOCK_SKEW_S)}: {COUNTER_PER_S} a second of "
                "the ground's clock)",
                name,
                counter,
            )
        if counter > counter_at(now + COUNTER_WINDOW_S):
            raise CommandRejected(
                f"counter {counter} jumps more than {COUNTER_WINDOW_S:.0f} s ahead of this "
                f"robot's clock (at most {counter_at(now + COUNTER_WINDOW_S)})",
                name,
                counter,
            )
