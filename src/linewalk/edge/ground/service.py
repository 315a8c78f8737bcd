"""Running the ground station: the ingest service, the HTTPS dashboard (uvicorn) and the
maintenance thread (retention once an hour, online backups at the configured interval).

``linewalk ground serve --config ground.toml`` calls :func:`serve`; the tests and the benchmark
use :class:`DashboardServer` to run the dashboard in a thread of their own process.
"""

from __future__ import annotations

import asyncio
import logging
import signal
import socket
import threading
import time
from pathlib import Path
from typing import Any

import uvicorn

from linewalk.edge.ground.auth import UserDirectory, UsersFile
from linewalk.edge.ground.config import (
    BackupSettings,
    HttpSettings,
    LoadedConfig,
    LoginPolicy,
    RetentionSettings,
)
from linewalk.edge.ground.station import GroundStation
from linewalk.edge.ground.store import BACKUP_PAUSE_S, BACKUP_STEP_PAGES, GroundStore
from linewalk.edge.ground.web import Dashboard, build_app, guarded_protocol
from linewalk.edge.telemetry.link import BrokerAddress

log = logging.getLogger("linewalk.edge.ground")

PRUNE_EVERY_S = 3600.0
#: an SSE stream still open at shutdown is cut after this long [s]
GRACEFUL_SHUTDOWN_S = 2


class _Server(uvicorn.Server):
    """uvicorn's server with a deadline for the TLS handshake (asyncio's default is 60 s and
    uvicorn does not pass one): the listening socket is created by uvicorn, with this
    ``ssl_handshake_timeout`` added to its ``create_server`` call."""

    handshake_timeout_s = 10.0

    async def startup(self, sockets: list[socket.socket] | None = None) -> None:
        loop = asyncio.get_running_loop()
        create_server = loop.create_server

        async def with_deadline(*args: Any, **kwargs: Any) -> asyncio.Server:
            if kwargs.get("ssl") is not None:
                kwargs.setdefault("ssl_handshake_timeout", self.handshake_timeout_s)
            return await create_server(*args, **kwargs)

        loop.create_server = with_deadline  # type: ignore[method-assign]
        try:
            await super().startup(sockets)
        finally:
            del loop.create_server  # the loop's own method again


class DashboardServer:
    """The dashboard on uvicorn (HTTPS), in a thread: ``start()``, ``port``, ``stop()``."""

    def __init__(
        self,
        station: GroundStation,
        users: UserDirectory,
        http: HttpSettings,
        login: LoginPolicy,
        certificate_file: Path,
        key_file: Path,
    ) -> None:
        self.dashboard = Dashboard(station, users, http, login)
        self._socket = socket.create_server(
            (http.host, http.port), reuse_port=False, backlog=min(http.max_connections, 1024)
        )
        self.port = int(self._socket.getsockname()[1])
        self.config = uvicorn.Config(
            build_app(self.dashboard),
            ssl_certfile=str(certificate_file),
            ssl_keyfile=str(key_file),
            http=guarded_protocol(http),
            ws="none",
            lifespan="on",
            limit_concurrency=http.max_connections,
            timeout_keep_alive=http.idle_timeout_s,
            timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
            log_config=None,
            access_log=False,
            server_header=False,
            proxy_headers=False,
        )
        self.server = _Server(self.config)
        self.server.handshake_timeout_s = http.header_timeout_s
        self._thread = threading.Thread(target=self.run, name="dashboard", daemon=True)

    def run(self) -> None:
        """Serve until :meth:`stop` (or SIGINT/SIGTERM when run on the main thread)."""
        self.server.run(sockets=[self._socket])

    def start(self) -> None:
        self._thread.start()
        deadline = time.monotonic() + 10
        while not self.server.started and time.monotonic() < deadline:
            if not self._thread.is_alive():
                raise RuntimeError("the dashboard server did not start")
            time.sleep(0.02)

    def stop(self) -> None:
        self.server.should_exit = True
        self._thread.join(timeout=10)
        self._socket.close()


class Maintenance:
    """Retention and backups on a thread of their own."""

    def __init__(
        self,
        store: GroundStore,
        retention: RetentionSettings,
        backup: BackupSettings,
        backup_dir: Path,
    ) -> None:
        self.store = store
        self.retention = retention
        self.backup = backup
        self.backup_dir = backup_dir
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ground-maintenance", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=30)

    def prune(self) -> None:
        deleted = self.store.prune(self.retention.telemetry_s, self.retention.events_s)
        if any(deleted.values()):
            log.info("ground: retention deleted %s", deleted)

    def back_up(self) -> Path:
        self.backup_dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        path = self.store.backup(  # in steps, so ingest commits between them
            self.backup_dir / f"ground-{stamp}.db", BACKUP_STEP_PAGES, BACKUP_PAUSE_S
        )
        kept = sorted(self.backup_dir.glob("ground-*.db"))
        for old in kept[: -self.backup.keep]:
            old.unlink()
        log.info("ground: backup written to %s", path)
        return path

    def _run(self) -> None:
        next_prune = time.monotonic()
        interval = self.backup.interval_s
        next_backup = time.monotonic() + interval if interval > 0 else float("inf")
        while not self._stop.wait(1.0):
            now = time.monotonic()
            try:
                if now >= next_prune:
                    self.prune()
                    next_prune = now + PRUNE_EVERY_S
                if now >= next_backup:
                    self.back_up()
                    next_backup = now + interval
            except Exception:  # a full disk must not stop the station
                log.exception("ground: maintenance failed (retried later)")
                next_prune = max(next_prune, now + 60.0)
                next_backup = max(next_backup, now + 60.0) if interval > 0 else next_backup


def serve(loaded: LoadedConfig, keys: dict[str, bytes], address: BrokerAddress) -> int:
    """Run the station until SIGINT/SIGTERM; exit code 0."""
    cfg = loaded.config
    users = UserDirectory(UsersFile(loaded.path(cfg.users_file)))
    if users.error:
        log.warning("ground: %s", users.error)
    store = GroundStore(loaded.path(cfg.database))
    station = GroundStation(store, address, keys, limits=cfg.commands)
    maintenance = Maintenance(store, cfg.retention, cfg.backup, loaded.path(cfg.backup.directory))
    web = DashboardServer(
        station,
        users,
        cfg.http,
        cfg.login,
        loaded.path(cfg.http.certificate_file),
        loaded.path(cfg.http.key_file),
    )
    station.start()
    maintenance.start()
    log.info(
        "ground: dashboard on https://%s:%d/ (robots with a key: %s)",
        cfg.http.host,
        web.port,
        ", ".join(sorted(keys)) or "none",
    )
    for sig in (signal.SIGINT, signal.SIGTERM):  # uvicorn re-raises them after its shutdown
        signal.signal(sig, lambda signum, frame: None)
    try:
        web.run()  # on the main thread: uvicorn handles SIGINT/SIGTERM
    finally:
        maintenance.stop()
        station.stop()
        store.close()
    return 0
