"""Signed operator commands (ground → robot): HMAC-SHA256 over a canonical encoding, with a
strictly increasing counter and an expiry time against replay.

Canonical encoding: the command object without ``hmac_sha256``, as UTF-8 JSON with sorted keys,
no whitespace (separators ``,`` and ``:``), ASCII escapes and no NaN, prefixed by the domain
string ``linewalk-command-v1\\n``. The MAC key is per robot (32 random bytes, hex in a file).

The robot accepts a command only if, in this order: it parses and matches the schema; it is for
this robot; its MAC verifies (constant-time compare); it has not expired and its lifetime is at
most :data:`MAX_LIFETIME_S`; ``issued_unix_s`` is not in the future beyond the clock skew; its
counter is above the last accepted one (kept durably by the robot, so a replay after a restart is
still refused). Every rejection carries its reason for the log.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from linewalk.edge.telemetry.schema import (
    COMMAND_FIELDS,
    MAX_CONTROL_MESSAGE_BYTES,
    SCHEMA_VERSION,
    SchemaError,
    check_fields,
    check_robot_id,
    decode_json,
)

DOMAIN = b"linewalk-command-v1\n"
MAX_LIFETIME_S = 120.0
CLOCK_SKEW_S = 30.0
DEFAULT_LIFETIME_S = 30.0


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


@dataclass
class CommandVerifier:
    """The robot side. ``last_counter`` is loaded from the robot's durable store; ``persist``
    gets every accepted command and must make it (its counter at least) durable before it
    returns, i.e. before the command is applied."""

    robot_id: str
    key: bytes
    last_counter: int
    persist: Callable[[dict[str, Any]], None]
    clock: Callable[[], float] = time.time

    def verify(self, payload: bytes) -> dict[str, Any]:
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
        if obj["expires_unix_s"] - obj["issued_unix_s"] > MAX_LIFETIME_S:
            raise CommandRejected(
                f"lifetime {obj['expires_unix_s'] - obj['issued_unix_s']:.0f} s "
                f"exceeds {MAX_LIFETIME_S:.0f} s",
                name,
                counter,
            )
        if obj["issued_unix_s"] > now + CLOCK_SKEW_S:
            raise CommandRejected(
                f"issued {obj['issued_unix_s'] - now:.0f} s in the future", name, counter
            )
        if counter <= self.last_counter:
            raise CommandRejected(
                f"replay: counter {counter} <= last accepted {self.last_counter}", name, counter
            )
        value = obj["temperature_difference_limit_k"]
        if (name == "set_temperature_difference_limit") != (value is not None):
            raise CommandRejected(
                "temperature_difference_limit_k must be given with, and only "
                "with, set_temperature_difference_limit",
                name,
                counter,
            )
        self.persist(obj)
        self.last_counter = counter
        accepted: dict[str, Any] = obj
        return accepted
