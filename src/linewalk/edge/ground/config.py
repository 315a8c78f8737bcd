"""The ground station's configuration file (TOML), a validated frozen record.

``linewalk ground init DIR`` writes ``DIR/ground.toml``; every path in it is relative to the
file's own folder. Unknown keys are refused with the closest valid one suggested, every value is
checked, and an error names the key, its value with unit and what was expected (exit code 2 at
the command line). Durations are in seconds (``_s``), as everywhere in linewalk.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path

from pydantic import Field, model_validator

from linewalk.core.params.base import ParameterError, Record, build, check
from linewalk.core.params.presets import read_toml
from linewalk.edge.telemetry.commands import MAX_LIFETIME_S, CommandRanges

DAY_S = 86_400.0


class BrokerSettings(Record):
    """Where the ground station finds Mosquitto (TLS; the server is verified against the CA)."""

    host: str = Field(default="127.0.0.1", min_length=1, max_length=253)
    port: int = Field(default=8883, ge=1, le=65535)
    ca_file: str = Field(default="tls/ca.crt", min_length=1)
    keepalive_s: int = Field(default=10, ge=2, le=600)


class HttpSettings(Record):
    """The dashboard's HTTPS server and its limits."""

    host: str = Field(default="127.0.0.1", min_length=1, max_length=253)
    port: int = Field(default=8443, ge=0, le=65535)
    certificate_file: str = Field(default="tls/https.crt", min_length=1)
    key_file: str = Field(default="tls/https.key", min_length=1)
    #: a connection must complete its TLS handshake, then its request line and headers, within
    #: this time (each)
    header_timeout_s: float = Field(default=10.0, gt=0.0, le=300.0, allow_inf_nan=False)
    #: and a request's body within this time once its headers are in
    body_timeout_s: float = Field(default=10.0, gt=0.0, le=300.0, allow_inf_nan=False)
    #: an idle keep-alive connection is closed after this time
    idle_timeout_s: int = Field(default=5, ge=1, le=300)
    #: connections at once (further requests are answered 503)
    max_connections: int = Field(default=200, ge=4, le=10_000)
    #: connections at once from one address (further ones are closed at once)
    max_connections_per_address: int = Field(default=32, ge=1, le=10_000)
    #: request bodies above this are refused (413) from the Content-Length, before reading
    max_body_bytes: int = Field(default=8192, ge=1024, le=1_048_576)
    #: live streams at once (each holds a connection: fewer than max_connections, so that
    #: logins, snapshots and commands always find one); further ones are refused (429)
    max_streams: int = Field(default=100, ge=2, le=10_000)
    #: of max_streams, those only operators and admins may open
    streams_reserved_for_operators: int = Field(default=20, ge=1, le=10_000)
    #: live streams at once per user, and per address (viewers' streams; operators are not kept
    #: off by viewers at their address)
    max_streams_per_user: int = Field(default=8, ge=1, le=10_000)
    max_streams_per_address: int = Field(default=8, ge=1, le=10_000)
    #: history queries (the charts' data) running at once per user (further ones: 429)
    max_history_queries_per_user: int = Field(default=2, ge=1, le=64)

    @model_validator(mode="after")
    def _per_address(self) -> HttpSettings:
        check(
            self.max_connections_per_address <= self.max_connections,
            "max_connections_per_address",
            self.max_connections_per_address,
            f"at most max_connections = {self.max_connections}",
        )
        check(
            self.max_streams <= self.max_connections // 2,
            "max_streams",
            self.max_streams,
            f"at most half of max_connections = {self.max_connections}",
        )
        check(
            self.streams_reserved_for_operators < self.max_streams,
            "streams_reserved_for_operators",
            self.streams_reserved_for_operators,
            f"below max_streams = {self.max_streams}",
        )
        return self


class LoginPolicy(Record):
    """Throttling of dashboard logins (:mod:`linewalk.edge.ground.throttle`): a source that
    reaches a limit of wrong passwords within the window waits before its next try, the wait
    doubling at each further wrong one; and the sessions."""

    #: wrong passwords for one user name from one address before further tries from there wait
    max_failures_per_user_address: int = Field(default=5, ge=1, le=1000)
    #: wrong passwords for one user name from addresses it has not logged in from correctly
    #: within ``trusted_for_s`` before further tries from such addresses wait
    max_failures_per_user: int = Field(default=10, ge=1, le=10_000)
    #: wrong passwords from one address, whatever the user name, before it waits
    max_failures_per_address: int = Field(default=20, ge=1, le=10_000)
    failure_window_s: float = Field(default=900.0, gt=0.0, allow_inf_nan=False)
    #: the first wait once a limit is reached (doubled at each further wrong password)
    first_delay_s: float = Field(default=1.0, gt=0.0, le=3600.0, allow_inf_nan=False)
    #: the longest wait
    lockout_s: float = Field(default=900.0, gt=0.0, allow_inf_nan=False)
    #: a correct login makes its address known for that user for this long
    trusted_for_s: float = Field(default=30 * DAY_S, ge=0.0, allow_inf_nan=False)
    #: password checks (scrypt) running at once; further logins wait
    concurrent_checks: int = Field(default=2, ge=1, le=64)
    session_lifetime_s: float = Field(default=12 * 3600.0, gt=60.0, allow_inf_nan=False)
    #: open sessions per user (a further login ends that user's oldest session only)
    max_sessions_per_user: int = Field(default=10, ge=1, le=1000)


class CommandLimits(CommandRanges):
    """What the ground station lets an operator send (refused with a message otherwise): the
    ranges of :class:`~linewalk.edge.telemetry.commands.CommandRanges` (the robot's own are
    announced in its status, and the station refuses outside either), and a command's
    lifetime."""

    lifetime_s: float = Field(default=30.0, gt=1.0, le=MAX_LIFETIME_S, allow_inf_nan=False)


class RetentionSettings(Record):
    """How long the store keeps what it received (deleted once an hour; 0 keeps forever)."""

    telemetry_s: float = Field(default=90 * DAY_S, ge=0.0, allow_inf_nan=False)
    #: alarms, command results, rejected messages, logins and the command audit log
    events_s: float = Field(default=730 * DAY_S, ge=0.0, allow_inf_nan=False)


class BackupSettings(Record):
    """Online backups of the store (SQLite's backup API) while the station runs."""

    directory: str = Field(default="backups", min_length=1)
    interval_s: float = Field(default=DAY_S, ge=0.0, allow_inf_nan=False)  # 0: none
    keep: int = Field(default=7, ge=1, le=1000)


class GroundConfig(Record):
    """``ground.toml``: paths are relative to the file's folder."""

    database: str = Field(default="ground.db", min_length=1)
    users_file: str = Field(default="users", min_length=1)
    #: ground.password, ground-cli.password and every robot's <robot>.key
    secrets_dir: str = Field(default="secrets", min_length=1)
    broker: BrokerSettings = BrokerSettings()
    http: HttpSettings = HttpSettings()
    login: LoginPolicy = LoginPolicy()
    commands: CommandLimits = CommandLimits()
    retention: RetentionSettings = RetentionSettings()
    backup: BackupSettings = BackupSettings()


class LoadedConfig:
    """A config with its folder: :meth:`path` resolves its relative paths."""

    def __init__(self, config: GroundConfig, base_dir: Path, source: Path | None = None) -> None:
        self.config = config
        self.base_dir = base_dir
        self.source = source

    def path(self, relative: str) -> Path:
        p = Path(relative)
        return p if p.is_absolute() else self.base_dir / p


def load_config(path: str | Path) -> LoadedConfig:
    """Read and validate ``ground.toml``; ParameterError naming the key otherwise."""
    p = Path(path)
    if p.is_dir():
        raise ParameterError(f"--config {p}: is a folder; expected its ground.toml")
    config = build(GroundConfig, read_toml(p), str(p))
    return LoadedConfig(config, p.resolve().parent, p)


def is_loopback(host: str) -> bool:
    """Whether a host name or address is this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def render_config(
    broker_port: int, http_port: int, broker_host: str = "127.0.0.1", http_host: str = "127.0.0.1"
) -> str:
    """The ground.toml that ``ground init`` writes: every setting with its default, commented."""
    d = GroundConfig()
    return f"""# linewalk ground station (written by `linewalk ground init`). Paths are relative to this
# file's folder; durations in seconds. Every key and its meaning: docs/ground-station.md.
database = "{d.database}"
users_file = "{d.users_file}"          # dashboard users: `linewalk ground user ...`
secrets_dir = "{d.secrets_dir}"        # ground.password, ground-cli.password, <robot>.key

[broker]                     # Mosquitto over TLS, verified against the station's CA
host = "{broker_host}"
port = {broker_port}
ca_file = "{d.broker.ca_file}"

[http]                       # the dashboard, HTTPS only
host = "{http_host}"
port = {http_port}
certificate_file = "{d.http.certificate_file}"   # replace by your own in production
key_file = "{d.http.key_file}"
header_timeout_s = {d.http.header_timeout_s:g}
body_timeout_s = {d.http.body_timeout_s:g}
idle_timeout_s = {d.http.idle_timeout_s}
max_connections = {d.http.max_connections}
max_connections_per_address = {d.http.max_connections_per_address}
max_body_bytes = {d.http.max_body_bytes}
max_streams = {d.http.max_streams}                # live streams at once
streams_reserved_for_operators = {d.http.streams_reserved_for_operators}
max_streams_per_user = {d.http.max_streams_per_user}
max_streams_per_address = {d.http.max_streams_per_address}
max_history_queries_per_user = {d.http.max_history_queries_per_user}

[login]                      # wrong passwords before a source waits (doubling each time)
max_failures_per_user_address = {d.login.max_failures_per_user_address}
max_failures_per_user = {d.login.max_failures_per_user}   # from addresses the user is not known at
max_failures_per_address = {d.login.max_failures_per_address}
failure_window_s = {d.login.failure_window_s:g}
first_delay_s = {d.login.first_delay_s:g}
lockout_s = {d.login.lockout_s:g}             # the longest wait
trusted_for_s = {d.login.trusted_for_s:.0f}   # 30 days
concurrent_checks = {d.login.concurrent_checks}
session_lifetime_s = {d.login.session_lifetime_s:g}
max_sessions_per_user = {d.login.max_sessions_per_user}

[commands]                   # refused at the ground outside these
temperature_difference_limit_min_k = {d.commands.temperature_difference_limit_min_k:g}
temperature_difference_limit_max_k = {d.commands.temperature_difference_limit_max_k:g}
lifetime_s = {d.commands.lifetime_s:g}

[retention]                  # 0 keeps forever
telemetry_s = {d.retention.telemetry_s:.0f}      # 90 days
events_s = {d.retention.events_s:.0f}        # 730 days: alarms, command audit, logins

[backup]                     # online backups (SQLite backup API); interval 0: none
directory = "{d.backup.directory}"
interval_s = {d.backup.interval_s:.0f}
keep = {d.backup.keep}
"""
