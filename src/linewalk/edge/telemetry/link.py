"""The robot's MQTT 5 link (paho-mqtt): drains the outbox at QoS 1, applies acks, takes commands.

At-least-once: every row stays in the outbox until an ack names it. Rows are published in order
in batches; at most ``window_records`` may be in flight (sent, not acknowledged). On a reconnect
sending restarts from the oldest unacknowledged row; a batch still unacknowledged
``retransmit_s`` after it was sent (the broker or the ground station may have lost it) is sent
again, with the wait doubling at each attempt up to :data:`MAX_RETRANSMIT_S` (so a ground station
down for hours does not fill the broker's queue with copies). Duplicates this makes are dropped
by the ground station.
"""

from __future__ import annotations

import contextlib
import logging
import ssl
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from itertools import groupby

import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties
from paho.mqtt.reasoncodes import ReasonCode

from linewalk.edge.telemetry.outbox import Outbox, PendingRow
from linewalk.edge.telemetry.schema import (
    SCHEMA_VERSION,
    SchemaError,
    decode_ack,
    dumps,
    parse_topic,
    topic,
)

log = logging.getLogger("linewalk.edge.telemetry.link")

SESSION_EXPIRY_S = 600
MAX_RETRANSMIT_S = 60.0


@dataclass(frozen=True, slots=True)
class BrokerAddress:
    """A broker reached over TLS: its certificate must chain to ``ca_file`` and name ``host``."""

    host: str
    port: int
    username: str
    password: str
    ca_file: str
    keepalive_s: int = 10


@dataclass(slots=True)
class LinkStats:
    published_records: int = 0
    published_messages: int = 0
    acked_records: int = 0
    retransmits: int = 0
    connects: int = 0
    rejected_acks: int = 0
    last_ack_unix_s: float = field(default_factory=time.time)


def make_client(address: BrokerAddress, clean_session_id: str = "") -> mqtt.Client:
    """An MQTT 5 client over TLS (server certificate and host name verified). Its client id is
    its user name, which the broker enforces anyway (``use_username_as_clientid``)."""
    client = mqtt.Client(
        CallbackAPIVersion.VERSION2,
        client_id=clean_session_id or address.username,
        protocol=mqtt.MQTTv5,
    )
    client.username_pw_set(address.username, address.password)
    context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=address.ca_file)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    client.tls_set_context(context)
    client.reconnect_delay_set(min_delay=1, max_delay=2)
    client.max_inflight_messages_set(100)
    return client


def connect_properties() -> Properties:
    props = Properties(PacketTypes.CONNECT)
    props.SessionExpiryInterval = SESSION_EXPIRY_S
    return props


class RobotLink:
    """Owns the robot's MQTT client and a sender thread. ``on_command(payload)`` is called on the
    MQTT thread for every message on the robot's command topic."""

    def __init__(
        self,
        robot_id: str,
        outbox: Outbox,
        address: BrokerAddress,
        on_command: Callable[[bytes], None] | None = None,
        *,
        batch_records: int = 100,
        window_records: int = 2000,
        retransmit_s: float = 5.0,
        profile: dict[str, object] | None = None,
        telemetry_period_s: float | None = None,
    ) -> None:
        self.robot_id = robot_id
        self.outbox = outbox
        self.address = address
        self.on_command = on_command
        self.batch_records = batch_records
        self.window_records = window_records
        self.retransmit_s = retransmit_s
        self.profile = profile
        #: wall-clock seconds between telemetry records, announced in the status (stale marks)
        self.telemetry_period_s = telemetry_period_s
        #: the robot's active settings, announced in its (online) status
        #: (:meth:`linewalk.edge.runtime.operator.OperatorCommands.settings`)
        self.settings: Callable[[], Mapping[str, object]] | None = None
        self.stats = LinkStats()
        self._cursor = 0  # highest row id published since the last (re)start of sending
        self._generation = 0  # bumped at every (re)connect: a stale cursor is not written back
        #: first row id of a published batch -> (its last row id, when to resend it
        #: [monotonic s], the wait before that [s])
        self._in_flight: dict[int, tuple[int, float, float]] = {}
        self._cursor_lock = threading.Lock()
        self._connected = threading.Event()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._client = make_client(address)
        status = topic(robot_id, "status")
        self._client.will_set(status, self._status(False), qos=1, retain=True)
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_message = self._on_message
        self._thread = threading.Thread(target=self._run, name=f"link-{robot_id}", daemon=True)

    def _status(self, online: bool) -> bytes:
        status: dict[str, object] = {
            "schema_version": SCHEMA_VERSION,
            "robot_id": self.robot_id,
            "boot_id": self.outbox.boot_id,
            "online": online,
        }
        if self.telemetry_period_s is not None:
            status["telemetry_period_s"] = self.telemetry_period_s
        if online and self.settings is not None:
            status.update(self.settings())
        return dumps(status)

    def announce_status(self) -> None:
        """Publish the (online) status again: a setting changed."""
        if self._connected.is_set():
            self._client.publish(
                topic(self.robot_id, "status"), self._status(True), qos=1, retain=True
            )

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self._client.connect_async(
            self.address.host,
            self.address.port,
            keepalive=self.address.keepalive_s,
            clean_start=False,
            properties=connect_properties(),
        )
        self._client.loop_start()
        self._thread.start()

    def stop(self, flush_timeout_s: float = 0.0) -> None:
        """Stop sending; wait up to ``flush_timeout_s`` for the outbox to be acknowledged."""
        deadline = time.monotonic() + flush_timeout_s
        while len(self.outbox) and time.monotonic() < deadline:
            self._wake.set()
            time.sleep(0.05)
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5)
        if self._connected.is_set():
            info = self._client.publish(
                topic(self.robot_id, "status"), self._status(False), qos=1, retain=True
            )
            with contextlib.suppress(RuntimeError):
                info.wait_for_publish(timeout=2)
        self._client.disconnect()
        self._client.loop_stop()

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def wake(self) -> None:
        """Tell the sender that new rows are in the outbox."""
        self._wake.set()

    # ------------------------------------------------------------ MQTT callbacks
    def _on_connect(
        self,
        client: mqtt.Client,
        userdata: object,
        flags: object,
        reason: ReasonCode,
        properties: object,
    ) -> None:
        if reason.is_failure:
            log.warning("robot %s: connection refused: %s", self.robot_id, reason)
            return
        self.stats.connects += 1
        client.subscribe([(topic(self.robot_id, "ack"), 1), (topic(self.robot_id, "command"), 1)])
        client.publish(topic(self.robot_id, "status"), self._status(True), qos=1, retain=True)
        if self.profile is not None:
            client.publish(topic(self.robot_id, "profile"), dumps(self.profile), qos=1, retain=True)
        with self._cursor_lock:
            self._cursor = 0  # resend everything not yet acknowledged
            self._generation += 1
            self._in_flight.clear()
        self.stats.last_ack_unix_s = time.time()
        self._connected.set()
        self._wake.set()
        log.info(
            "robot %s: connected to %s:%d", self.robot_id, self.address.host, self.address.port
        )

    def _on_disconnect(
        self,
        client: mqtt.Client,
        userdata: object,
        flags: object,
        reason: ReasonCode,
        properties: object,
    ) -> None:
        self._connected.clear()
        log.log(
            logging.WARNING if reason.is_failure else logging.INFO,
            "robot %s: disconnected from the broker (%s)",
            self.robot_id,
            reason,
        )

    def _on_message(self, client: mqtt.Client, userdata: object, message: mqtt.MQTTMessage) -> None:
        try:
            self._dispatch(message)
        except Exception:
            log.exception(
                "robot %s: error handling a message on %s", self.robot_id, message.topic[:120]
            )

    def _dispatch(self, message: mqtt.MQTTMessage) -> None:
        try:
            _, name = parse_topic(message.topic)
        except SchemaError as error:
            log.warning(
                "robot %s: message on an unexpected topic ignored: %s", self.robot_id, error
            )
            return
        if name == "ack":
            self._on_ack(bytes(message.payload))
        elif name == "command" and self.on_command is not None:
            self.on_command(bytes(message.payload))

    def _on_ack(self, payload: bytes) -> None:
        try:
            ack = decode_ack(payload)
            if ack["robot_id"] != self.robot_id:
                raise SchemaError(f"ack for robot {ack['robot_id']!r}")
        except SchemaError as error:
            self.stats.rejected_acks += 1
            log.warning("robot %s: ack rejected: %s", self.robot_id, error)
            return
        n = self.outbox.acknowledge(
            ack["boot_id"], ack["stored_sequence_ranges"], ack["highest_contiguous_sequence"]
        )
        self.stats.acked_records += n
        self.stats.last_ack_unix_s = time.time()
        self._wake.set()

    # ------------------------------------------------------------ sender
    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(timeout=0.2)
            self._wake.clear()
            if not self._connected.is_set():
                continue
            try:
                self._send_some()
            except Exception:  # never let the sender thread die
                log.exception("robot %s: sender error", self.robot_id)
                time.sleep(0.5)

    def _publish(
        self, rows: list[PendingRow], generation: int, wait_s: float | None = None
    ) -> bool:
        """Publish rows (grouped by boot) and start their retransmission timers; False if the
        link went down or reconnected meanwhile."""
        for boot_id, group in groupby(rows, key=lambda r: r.boot_id):
            batch = list(group)
            # the rows are stored as JSON already: splice them, do not re-encode
            body = ",".join(r.body for r in batch)
            payload = (
                f'{{"schema_version":{SCHEMA_VERSION},"robot_id":"{self.robot_id}",'
                f'"boot_id":"{boot_id}","records":[{body}]}}'
            ).encode()
            info = self._client.publish(topic(self.robot_id, "records"), payload, qos=1)
            if info.rc != mqtt.MQTT_ERR_SUCCESS:
                return False  # disconnected meanwhile: all is resent on reconnect
            with self._cursor_lock:
                if self._generation != generation:
                    return False
                wait = self.retransmit_s if wait_s is None else wait_s
                self._in_flight[batch[0].row_id] = (batch[-1].row_id, time.monotonic() + wait, wait)
            self.stats.published_records += len(batch)
            self.stats.published_messages += 1
        return True

    def _retransmit_stale(self, generation: int) -> None:
        """Resend what is still unacknowledged of every batch whose timer has expired (the
        broker or the ground station may have lost it while acks for later ones came)."""
        now = time.monotonic()
        with self._cursor_lock:
            due = sorted(
                (item for item in self._in_flight.items() if item[1][1] <= now),
                key=lambda item: item[0],
            )
        for first, (last, _, wait) in due:
            with self._cursor_lock:
                self._in_flight.pop(first, None)
            rows = [r for r in self.outbox.pending(first - 1, last - first + 1) if r.row_id <= last]
            if rows:
                self.stats.retransmits += 1
                log.info(
                    "robot %s: %d records unacknowledged after %.1f s: resending",
                    self.robot_id,
                    len(rows),
                    wait,
                )
                if not self._publish(rows, generation, min(2.0 * wait, MAX_RETRANSMIT_S)):
                    return

    def _prune_acked(self) -> None:
        """Forget the batches wholly below the oldest row still held (acks come in order,
        mostly); a batch acknowledged out of order is forgotten when its timer expires."""
        oldest = self.outbox.oldest_row_id()
        with self._cursor_lock:
            for first, (last, _, _) in list(self._in_flight.items()):
                if oldest is None or last < oldest:
                    del self._in_flight[first]

    def _send_some(self) -> None:
        with self._cursor_lock:
            cursor = self._cursor
            generation = self._generation
        self._prune_acked()
        self._retransmit_stale(generation)
        in_flight = self.outbox.count_upto(cursor) if cursor else 0
        while (
            in_flight < self.window_records and self._connected.is_set() and not self._stop.is_set()
        ):
            rows = self.outbox.pending(
                cursor, min(self.batch_records, self.window_records - in_flight)
            )
            if not rows or not self._publish(rows, generation):
                return
            cursor = rows[-1].row_id
            in_flight += len(rows)
            with self._cursor_lock:
                if self._generation != generation:
                    return
                self._cursor = cursor
