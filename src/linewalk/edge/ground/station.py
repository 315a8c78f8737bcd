"""The ground station service: subscribe, validate, store, then acknowledge; send commands.

Messages arrive on the MQTT thread and are queued; one writer thread takes what has arrived
(up to ``batch_records`` or ``batch_wait_s``), validates it, commits it to the store in one
transaction and only then publishes, per (robot, boot), an ack naming every sequence now held
(new or duplicate), plus the highest contiguous sequence. A crash between commit and ack costs
only a retransmission (the duplicates are ignored and re-acknowledged).

Every message is checked on its own: one that fails, in any way (bad JSON, a schema error, a bug
its content triggers), is rejected alone (a row in the rejections, a log line) and the rest of
its batch is stored and acknowledged; if the batch's commit fails, each message is committed on
its own. A record the station refuses for good (it does not match the schema, e.g. a null where
none is allowed) is recorded once with its reason and acknowledged like a stored one, so that
the robot's outbox drops it instead of resending it forever. Warnings are rate-limited per robot
(:class:`LogLimiter`); the rejections table keeps every one.

The station's MQTT session is persistent (``clean_start=False``) so the broker queues records
while the station is down; the broker is not trusted to be durable: the robot's outbox is. Every
loss of the broker link is logged with the broker's reason (a taken-over session included) and
shown on the dashboard.

Commands: the station refuses, with a message, a command the robot would not or should not get
(unknown name, a ΔT_max outside the configured range, no key for the robot, no broker link);
otherwise it reserves a counter, writes the audit row (who, when, what) and publishes the signed
command. The robot's answer, a ``command_result`` record, completes the audit row.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import paho.mqtt.client as mqtt
from paho.mqtt.reasoncodes import ReasonCode

from linewalk.edge.ground.commanding import LOCAL_SENDER, checked_command, robot_ranges
from linewalk.edge.ground.commanding import CommandRefused as CommandRefused
from linewalk.edge.ground.commanding import Sender as Sender
from linewalk.edge.ground.config import CommandLimits
from linewalk.edge.ground.store import BatchResult, GroundStore
from linewalk.edge.telemetry.commands import sign_command
from linewalk.edge.telemetry.link import BrokerAddress, connect_properties, make_client
from linewalk.edge.telemetry.schema import (
    TOPIC_ROOT,
    SchemaError,
    decode_profile,
    decode_records,
    decode_status,
    encode_ack,
    parse_topic,
    topic,
)

log = logging.getLogger("linewalk.edge.ground")

#: sequences per ack message at most (keeps an ack well under MAX_ACK_MESSAGE_BYTES)
ACK_CHUNK = 2000


@dataclass(slots=True)
class CheckedMessage:
    """One message of a batch, checked: what it adds to the store."""

    topic: str
    robot_id: str  # "?" if the topic names none
    records: list[tuple[str, str, dict[str, Any]]] = field(default_factory=list)
    refused: list[tuple[str, str, int, str, str]] = field(default_factory=list)
    rejections: list[tuple[str, str]] = field(default_factory=list)
    status: dict[str, Any] | None = None
    profile: dict[str, Any] | None = None


def robot_of_topic(name: str) -> str:
    """The robot a topic names ("?" if it names none)."""
    try:
        return parse_topic(name)[0]
    except SchemaError:
        return "?"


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


class GroundStation:
    def __init__(
        self,
        store: GroundStore,
        address: BrokerAddress,
        keys: dict[str, bytes] | None = None,
        *,
        batch_records: int = 5000,
        batch_wait_s: float = 0.02,
        subscribe: bool = True,
        limits: CommandLimits | None = None,
    ) -> None:
        self.store = store
        self.address = address
        self.keys = keys or {}
        self.limits = limits or CommandLimits()
        self.batch_records = batch_records
        self.batch_wait_s = batch_wait_s
        #: False for a command-only client: it must never receive (and so acknowledge) records
        #: that the station's own store does not hold
        self.subscribe = subscribe
        self.stats = StationStats()
        self.status: dict[str, dict[str, Any]] = {}
        #: the broker link: up or down, since when [s since the epoch], and why it went down
        self.broker_since_unix_s = time.time()
        self.broker_reason = "not connected yet"
        self.version = 0  # bumped after every commit and link change (the live stream)
        self.changed = threading.Condition()
        self.listeners: list[Callable[[], None]] = []
        self._queue: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self._log_limit = LogLimiter()
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._client = make_client(address)
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_message = lambda c, u, m: self._queue.put((m.topic, bytes(m.payload)))
        self._writer = threading.Thread(target=self._run, name="ground-writer", daemon=True)

    def start(self) -> None:
        self._client.connect_async(
            self.address.host,
            self.address.port,
            keepalive=self.address.keepalive_s,
            clean_start=not self.subscribe,
            properties=connect_properties() if self.subscribe else None,
        )
        self._client.loop_start()
        self._writer.start()

    def stop(self) -> None:
        self._stop.set()
        self._writer.join(timeout=5)
        self._client.disconnect()
        self._client.loop_stop()

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def wait_connected(self, timeout_s: float) -> bool:
        return self._connected.wait(timeout_s)

    def _notify(self) -> None:
        with self.changed:
            self.version += 1
            self.changed.notify_all()
        for listener in list(self.listeners):
            listener()

    def _on_connect(
        self,
        client: mqtt.Client,
        userdata: object,
        flags: object,
        reason: ReasonCode,
        properties: object,
    ) -> None:
        if reason.is_failure:
            log.warning("ground: the broker refused the connection: %s", reason)
            self.broker_reason = f"refused: {reason}"
            return
        if self.subscribe:
            client.subscribe(
                [
                    (f"{TOPIC_ROOT}/+/records", 1),
                    (f"{TOPIC_ROOT}/+/status", 1),
                    (f"{TOPIC_ROOT}/+/profile", 1),
                ]
            )
        self._connected.set()
        self.stats.broker_connects += 1
        self.broker_since_unix_s = time.time()
        self.broker_reason = ""
        log.info("ground: connected to %s:%d (TLS)", self.address.host, self.address.port)
        self._notify()

    def _on_disconnect(
        self,
        client: mqtt.Client,
        userdata: object,
        flags: object,
        reason: ReasonCode,
        properties: object,
    ) -> None:
        was = self._connected.is_set()
        self._connected.clear()
        if was:
            self.stats.broker_disconnects += 1
            self.broker_since_unix_s = time.time()
            self.broker_reason = str(reason)
            if not self._stop.is_set():
                log.warning("ground: lost the broker link (%s); reconnecting", reason)
            self._notify()

    # ------------------------------------------------------------ writer
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                first = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            items = [first]
            deadline = time.monotonic() + self.batch_wait_s
            n = 0
            while n < self.batch_records:
                try:
                    items.append(self._queue.get(timeout=max(deadline - time.monotonic(), 0.0)))
                except queue.Empty:
                    break
                n += 1
            try:
                self._ingest(items)
            except Exception:  # _ingest isolates each message; this is a last resort
                log.exception("ground: ingest failed (the robots will retransmit)")
                time.sleep(0.5)

    def _decode(self, name: str, payload: bytes) -> CheckedMessage:
        """One message, checked: what to store, what to refuse; SchemaError if it is rejected
        as a whole. Changes nothing (a status is applied by the caller)."""
        robot_id, kind = parse_topic(name)
        msg = CheckedMessage(name, robot_id)
        if kind == "records":
            records = decode_records(payload, robot_id)
            msg.records = [(robot_id, records.boot_id, r) for r in records.records]
            for seq, reason in records.rejected:
                if seq is None:  # no sequence to acknowledge: a rejection of its own
                    msg.rejections.append((name, reason))
                else:  # refused for good: recorded once and acknowledged
                    msg.refused.append((robot_id, records.boot_id, seq, name, reason))
        elif kind == "status":
            status = decode_status(payload)
            if status["robot_id"] != robot_id:
                raise SchemaError("status: robot_id does not match the topic")
            msg.status = status
        elif kind == "profile":
            profile = decode_profile(payload)
            if profile["robot_id"] != robot_id:
                raise SchemaError("profile: robot_id does not match the topic")
            msg.profile = profile
        else:
            raise SchemaError(f"topic {name!r} is not one the ground station reads")
        return msg

    def _reject(self, name: str, reason: str) -> CheckedMessage:
        """A message rejected as a whole: one rejection row, one (rate-limited) log line."""
        self._warn(robot_of_topic(name), "ground: message on %s rejected: %s", name[:120], reason)
        msg = CheckedMessage(name, robot_of_topic(name))
        msg.rejections.append((name, reason))
        return msg

    def _warn(self, key: str, text: str, *args: object) -> None:
        if self._log_limit.allow(key):
            log.warning(text, *args)

    def _ingest(self, items: list[tuple[str, bytes]]) -> None:
        """Check each message on its own (a message that fails, in any way, is rejected alone),
        commit the batch, then acknowledge. If the batch's commit fails, each message is
        committed on its own, so one that cannot be stored holds back no other robot's."""
        messages = [self._checked(name, payload) for name, payload in items]
        try:
            results = [self._commit(messages)]
        except Exception:
            log.exception(
                "ground: a batch of %d messages failed; committing each alone", len(items)
            )
            results = [r for r in map(self._commit_alone, messages) if r is not None]
        for result in results:
            self._acknowledge(result)
        self._notify()

    def _checked(self, name: str, payload: bytes) -> CheckedMessage:
        """One message checked (a profile stored, a status applied), or its rejection."""
        self.stats.messages += 1
        try:
            msg = self._decode(name, payload)
            if msg.profile is not None:
                self.store.put_profile(msg.robot_id, msg.profile)
        except SchemaError as error:
            msg = self._reject(name, str(error))
        except Exception as error:  # a bug or a store failure: this message alone
            log.exception("ground: message on %s could not be processed", name[:120])
            msg = self._reject(name, f"not processed ({type(error).__name__}: {error})"[:500])
        if msg.status is not None:
            self.status[msg.robot_id] = {**msg.status, "received_unix_s": time.time()}
            if not msg.status["online"]:
                log.warning(
                    "ground: robot %s is offline (its last will or its goodbye)", msg.robot_id
                )
        return msg

    def _commit_alone(self, msg: CheckedMessage) -> BatchResult | None:
        """One message committed on its own (None if the store cannot hold it: not acked)."""
        try:
            return self._commit([msg])
        except Exception as error:
            self._warn(
                msg.robot_id,
                "ground: message on %s not stored (%s: %s); the robot will retransmit",
                msg.topic[:120],
                type(error).__name__,
                error,
            )
            self.stats.rejected += 1
            return None

    def _commit(self, messages: list[CheckedMessage]) -> BatchResult:
        rejections = [r for m in messages for r in m.rejections]
        result = self.store.commit_batch(
            [r for m in messages for r in m.records],
            rejections,
            [r for m in messages for r in m.refused],
        )
        self.stats.rejected += len(rejections) + len(result.new_refusals)
        self.stats.stored += result.stored
        self.stats.duplicates += result.duplicates
        for robot_id, _boot, seq, reason in result.new_refusals:
            self._warn(
                robot_id,
                "ground: record %s from %s refused (recorded and acknowledged): %s",
                seq,
                robot_id,
                reason,
            )
        for robot_id, command, counter in result.unknown_origin:
            log.warning(
                "ground: ALARM: robot %s accepted %s (counter %d), which this station never "
                "sent: a command of unknown origin (someone else holds its command key?)",
                robot_id,
                command,
                counter,
            )
        return result

    def _acknowledge(self, result: BatchResult) -> None:
        for (robot_id, boot_id), seqs in result.held.items():
            high = self.store.advance_contiguous(robot_id, boot_id)
            ordered = sorted(set(seqs))
            for start in range(0, len(ordered), ACK_CHUNK):  # bounded ack size
                self._client.publish(
                    topic(robot_id, "ack"),
                    encode_ack(robot_id, boot_id, ordered[start : start + ACK_CHUNK], high),
                    qos=1,
                )
                self.stats.acks += 1

    # ------------------------------------------------------------ commands
    def check_command(self, robot_id: str, command: str, value: Any) -> float | None:
        """The ΔT_max to send (None for stop/resume); CommandRefused with the reason."""
        robot = robot_ranges(self.status.get(robot_id))
        return checked_command(robot_id, command, value, self.keys, self.limits, robot)

    def send_command(
        self,
        robot_id: str,
        command: str,
        temperature_difference_limit_k: Any = None,
        sender: Sender = LOCAL_SENDER,
    ) -> int:
        """Check, audit, sign and publish a command; its counter. CommandRefused (audited as
        refused) if it is not sent."""
        try:
            value = self.check_command(robot_id, command, temperature_difference_limit_k)
            if not self.connected:
                raise CommandRefused("the ground station has no link to the broker right now")
        except CommandRefused as error:
            self.store.refuse_command(
                str(robot_id),
                str(command),
                temperature_difference_limit_k,
                user=sender.user,
                role=sender.role,
                source=sender.source,
                address=sender.address,
                reason=str(error),
            )
            log.warning(
                "ground: %s from %s (%s) not sent: %s",
                str(command)[:40],
                sender.user,
                sender.source,
                error,
            )
            self._notify()
            raise
        lifetime = self.limits.lifetime_s
        counter = self.store.issue_command(
            robot_id,
            command,
            value,
            user=sender.user,
            role=sender.role,
            source=sender.source,
            address=sender.address,
            lifetime_s=lifetime,
        )
        payload = sign_command(
            self.keys[robot_id],
            robot_id,
            command,
            counter,
            temperature_difference_limit_k=value,
            lifetime_s=lifetime,
        )
        self._client.publish(topic(robot_id, "command"), payload, qos=1)
        self.stats.commands_sent += 1
        log.info(
            "ground: %s sent to %s by %s (%s, counter %d)",
            command,
            robot_id,
            sender.user,
            sender.source,
            counter,
        )
        self._notify()
        return counter
