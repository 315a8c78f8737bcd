"""The dashboard web server (standard library only): login, live view over Server-Sent Events,
history with CSV export, and signed commands. Bind it to loopback or put it behind TLS.

Routes (all but /login need a session cookie): ``GET /`` live dashboard, ``GET /history``,
``GET /api/snapshot`` and ``GET /api/stream`` (SSE; one event per committed ingest batch,
at most :data:`STREAM_MAX_HZ` a second), ``GET /api/history.csv``, ``POST /api/command``
(JSON, needs the ``X-Linewalk-Csrf`` header), ``POST /login``, ``POST /logout``.
"""

from __future__ import annotations

import html
import json
import logging
import threading
import time
from http import HTTPStatus
from http.cookies import SimpleCookie
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlparse

from linewalk.ground import pages
from linewalk.ground.auth import COOKIE, Session, Sessions
from linewalk.ground.station import GroundStation
from linewalk.telemetry.schema import COMMANDS

log = logging.getLogger("linewalk.ground.web")

STREAM_MAX_HZ = 20.0
STREAM_KEEPALIVE_S = 10.0
MAX_BODY_BYTES = 4096
HISTORY_COLUMNS = ("time_s", "position_m", "speed_m_per_s", "mode", "safety",
                   "estimated_winding_temperature_front_c", "estimated_winding_temperature_rear_c",
                   "measured_flange_temperature_front_c", "measured_flange_temperature_rear_c",
                   "winding_temperature_difference_k", "front_share", "rear_duty", "servo_front_share",
                   "state_of_charge")


def snapshot(station: GroundStation, robot_id: str, with_profile: bool = True) -> dict[str, Any]:
    store = station.store
    latest = store.latest(robot_id, "telemetry", 1)
    status = station.status.get(robot_id)
    stats = station.stats
    return {
        "robot_id": robot_id,
        "online": None if status is None else status["online"],
        "telemetry": latest[0] if latest else None,
        "alarms": store.latest(robot_id, "alarm", 20),
        "profile": store.profile(robot_id) if with_profile else None,
        "stats": {"stored": stats.stored, "duplicates": stats.duplicates,
                  "rejected": stats.rejected},
        "server_unix_s": time.time(),
    }


class DashboardServer:
    def __init__(self, station: GroundStation, sessions: Sessions, host: str = "127.0.0.1",
                 port: int = 8080) -> None:
        self.station = station
        self.sessions = sessions
        handler = type("Handler", (_Handler,), {"app": self})
        self.httpd = ThreadingHTTPServer((host, port), handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="web", daemon=True)
        self.stopping = threading.Event()

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self.stopping.set()
        with self.station.changed:
            self.station.changed.notify_all()
        self.httpd.shutdown()
        self.httpd.server_close()


class _Handler(BaseHTTPRequestHandler):
    app: DashboardServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("%s %s", self.address_string(), format % args)

    # ------------------------------------------------------------ helpers
    def _session(self) -> tuple[str | None, Session | None]:
        cookie = SimpleCookie(self.headers.get("Cookie", ""))
        token = cookie[COOKIE].value if COOKIE in cookie else None
        return token, self.app.sessions.get(token)

    def _send(self, status: int, body: bytes, ctype: str = "text/html; charset=utf-8",
              headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy",
                         "default-src 'self'; script-src 'unsafe-inline'; "
                         "style-src 'unsafe-inline'")
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, obj: Any) -> None:
        self._send(status, json.dumps(obj).encode(), "application/json")

    def _redirect(self, where: str, headers: dict[str, str] | None = None) -> None:
        self._send(HTTPStatus.SEE_OTHER, b"", headers={"Location": where, **(headers or {})})

    def _body(self) -> bytes:
        length = int(self.headers.get("Content-Length", "0") or 0)
        if length > MAX_BODY_BYTES:
            raise ValueError("request body too large")
        return self.rfile.read(length)

    def _robot(self, query: dict[str, list[str]]) -> str:
        robots = self.app.station.store.robots()
        wanted = query.get("robot", [""])[0]
        if wanted in robots:
            return wanted
        return robots[0] if robots else ""

    # ------------------------------------------------------------ routes
    def do_GET(self) -> None:
        url = urlparse(self.path)
        query = parse_qs(url.query)
        if url.path == "/login":
            self._send(200, pages.LOGIN.format(style=pages.STYLE, message="").encode())
            return
        _, session = self._session()
        if session is None:
            if url.path.startswith("/api/"):
                self._json(HTTPStatus.UNAUTHORIZED, {"message": "log in first"})
            else:
                self._redirect("/login")
            return
        robot = self._robot(query)
        if url.path == "/":
            options = "".join(f'<option{" selected" if r == robot else ""}>{html.escape(r)}'
                              f"</option>" for r in self.app.station.store.robots())
            page = pages.DASHBOARD.format(style=pages.STYLE, robot=html.escape(robot),
                                          options=options, robot_json=json.dumps(robot),
                                          csrf_json=json.dumps(session.csrf))
            self._send(200, page.encode())
        elif url.path == "/api/snapshot":
            self._json(200, snapshot(self.app.station, robot))
        elif url.path == "/api/stream":
            self._stream(robot)
        elif url.path == "/history":
            self._history(robot, query)
        elif url.path == "/api/history.csv":
            boot = query.get("boot", [None])[0]
            body = "".join(self.app.station.store.history_csv(robot, boot)).encode()
            self._send(200, body, "text/csv; charset=utf-8", {
                "Content-Disposition": f'attachment; filename="linewalk-{robot}.csv"'})
        else:
            self._send(404, b"not found", "text/plain")

    def do_POST(self) -> None:
        url = urlparse(self.path)
        try:
            body = self._body()
        except ValueError:
            self._send(413, b"too large", "text/plain")
            return
        if url.path == "/login":
            form = parse_qs(body.decode("utf-8", "replace"))
            user = form.get("user", [""])[0]
            token = self.app.sessions.login(user, form.get("password", [""])[0])
            if token is None:
                log.warning("dashboard: failed login for %r from %s", user[:40],
                            self.client_address[0])
                time.sleep(0.5)
                page = pages.LOGIN.format(style=pages.STYLE,
                                          message='<p class="bad">Wrong user or password.</p>')
                self._send(HTTPStatus.UNAUTHORIZED, page.encode())
                return
            log.info("dashboard: %s logged in", user)
            self._redirect("/", {"Set-Cookie": f"{COOKIE}={token}; HttpOnly; SameSite=Strict; "
                                               "Path=/"})
            return
        token, session = self._session()
        if session is None:
            self._json(HTTPStatus.UNAUTHORIZED, {"message": "log in first"})
            return
        if url.path == "/logout":
            self.app.sessions.logout(token)
            self._redirect("/login", {"Set-Cookie": f"{COOKIE}=; Max-Age=0; Path=/"})
        elif url.path == "/api/command":
            if self.headers.get("X-Linewalk-Csrf") != session.csrf:
                self._json(HTTPStatus.FORBIDDEN, {"message": "missing or wrong CSRF token"})
                return
            self._command(body, session.user)
        else:
            self._send(404, b"not found", "text/plain")

    def _command(self, body: bytes, user: str) -> None:
        try:
            req = json.loads(body)
            robot, name = str(req["robot_id"]), str(req["command"])
            value = req.get("temperature_difference_limit_k")
            if name not in COMMANDS:
                raise ValueError(f"command {name!r}: expected one of {', '.join(COMMANDS)}")
            value = float(value) if name == "set_temperature_difference_limit" else None
            counter = self.app.station.send_command(robot, name, value)
        except (ValueError, KeyError, TypeError) as error:
            self._json(HTTPStatus.BAD_REQUEST, {"message": f"not sent: {error}"})
            return
        log.info("dashboard: %s sent %s to %s", user, name, robot)
        self._json(200, {"message": f"{name} sent to {robot} (counter {counter})",
                         "counter": counter})

    def _stream(self, robot: str) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        station = self.app.station
        seen = -1
        first = True
        try:
            while not self.app.stopping.is_set():
                with station.changed:
                    if station.version == seen:
                        station.changed.wait(STREAM_KEEPALIVE_S)
                    version = station.version
                if version == seen:
                    self.wfile.write(b": keepalive\n\n")
                    self.wfile.flush()
                    continue
                seen = version
                data = json.dumps(snapshot(station, robot, with_profile=first))
                first = False
                self.wfile.write(f"data: {data}\n\n".encode())
                self.wfile.flush()
                time.sleep(1.0 / STREAM_MAX_HZ)
        except (BrokenPipeError, ConnectionResetError, OSError):
            return
        finally:
            self.close_connection = True

    def _history(self, robot: str, query: dict[str, list[str]]) -> None:
        store = self.app.station.store
        boot = query.get("boot", [None])[0]
        try:
            limit = min(max(int(query.get("limit", ["500"])[0]), 1), 100_000)
        except ValueError:
            limit = 500
        rows = store.history(robot, "telemetry", boot, limit)
        alarms = store.history(robot, "alarm", boot, 200)

        def cell(v: Any) -> str:
            if isinstance(v, float):
                return f"{v:.2f}"
            return html.escape("" if v is None else str(v))

        body_rows = "".join("<tr>" + "".join(f"<td>{cell(r.get(c))}</td>" for c in HISTORY_COLUMNS)
                            + "</tr>" for r in rows)
        alarm_rows = "".join(f"<tr><td>{cell(a['time_s'])}</td><td>{cell(a['alarm'])}</td>"
                             f"<td>{cell(a['reason'])}</td><td>{cell(a['position_m'])}</td></tr>"
                             for a in alarms)
        boots = store.boots(robot)
        boot_links = " · ".join(f'<a href="/history?robot={html.escape(robot)}&boot={b}">{b[:8]}</a>'
                                for b in boots) or "none"
        page = pages.HISTORY.format(
            style=pages.STYLE, robot=html.escape(robot), boot_q=f"&boot={html.escape(boot)}"
            if boot else "", boots=boot_links, alarms=alarm_rows, limit=limit,
            head="".join(f"<th>{c}</th>" for c in HISTORY_COLUMNS), rows=body_rows)
        self._send(200, page.encode())
