"""The dashboard's API: the snapshot, the live stream, the history's data, the CSV exports and
commands. Split out of :mod:`linewalk.edge.ground.web`."""

from __future__ import annotations

import asyncio
import json
import secrets
from collections.abc import AsyncIterator
from typing import Any

import anyio
from starlette.requests import Request
from starlette.responses import (
    Response,
    StreamingResponse,
)

from linewalk.edge.ground.auth import (
    COOKIE,
    Session,
)
from linewalk.edge.ground.station import CommandRefused, Sender
from linewalk.edge.ground.web_dashboard import Dashboard, Handler, client_address
from linewalk.edge.ground.web_live import (
    HISTORY_DEFAULT_POINTS,
    HISTORY_MAX_POINTS,
    STREAM_KEEPALIVE_S,
    STREAM_MAX_HZ,
    SafeJSONResponse,
    history_columns,
    snapshot,
    web_json,
)
from linewalk.edge.ground.web_shares import CountedStreamingResponse
from linewalk.edge.telemetry.fields import SchemaError, check_json_depth
from linewalk.edge.telemetry.schema import COMMANDS


async def snapshot_api(dash: Dashboard, request: Request, session: Session) -> Response:
    data = await anyio.to_thread.run_sync(snapshot, dash.station, dash.robot(request))
    return SafeJSONResponse(data, headers={"Cache-Control": "no-store"})


async def stream_api(dash: Dashboard, request: Request, session: Session) -> Response:
    """The live view as Server-Sent Events, within the user's, the address's and the station's
    share of streams (429 beyond)."""
    robot = dash.robot(request)
    token = request.cookies.get(COOKIE)
    address = client_address(request)
    refused = dash.shares.open_stream(session.user, address, session.role)
    if refused:
        # the connection closed too: a refused client holds no idle keep-alive connection
        return SafeJSONResponse(
            {"message": f"no live stream: {refused}"}, 429, headers={"Connection": "close"}
        )

    async def events() -> AsyncIterator[str]:
        seen = -1
        first = True
        sent_profile: Any = None  # the stream carries the line profile when it is new to it
        while dash.stopping is None or not dash.stopping.is_set():
            if dash.sessions.get(token) is None:  # logged out, removed, password changed
                yield "event: ended\ndata: {}\n\n"
                return
            if not await dash.hub.wait(seen, STREAM_KEEPALIVE_S) and not first:
                yield ": keepalive\n\n"
                continue
            seen = dash.hub.version
            data = await dash.snapshots.get(robot, seen)
            first = False
            if data["profile"] == sent_profile:
                data["profile"] = None
            else:  # the first one, one the robot sent after the page opened, or a new mission's
                sent_profile = data["profile"]
            yield f"data: {web_json(data)}\n\n"
            await asyncio.sleep(1.0 / STREAM_MAX_HZ)

    return CountedStreamingResponse(
        events(),
        lambda: dash.shares.close_stream(session.user, address, session.role),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"},
    )


def history_points(request: Request) -> int:
    try:
        points = int(request.query_params.get("points", HISTORY_DEFAULT_POINTS))
    except ValueError:
        points = HISTORY_DEFAULT_POINTS
    return min(max(points, 1), HISTORY_MAX_POINTS)


async def history_api(dash: Dashboard, request: Request, session: Session) -> Response:
    """The charts' data, at most :data:`HISTORY_MAX_POINTS` points a series, within the user's
    share of history queries running at once (429 beyond)."""
    robot = dash.robot(request)
    boot = request.query_params.get("boot") or None
    if not dash.shares.begin_query(session.user):
        limit = dash.http.max_history_queries_per_user
        return SafeJSONResponse(
            {"message": f"{session.user} has {limit} history queries running already (at most)"},
            429,
            headers={"Connection": "close"},
        )
    try:
        data = await dash.heavy.run(
            history_columns, dash.station, robot, boot, history_points(request)
        )
    finally:
        dash.shares.end_query(session.user)
    return SafeJSONResponse(data, headers={"Cache-Control": "no-store"})


def export_handler(kind: str) -> Handler:
    async def export(dash: Dashboard, request: Request, session: Session) -> Response:
        store = dash.station.store
        robot = dash.robot(request)
        boot = request.query_params.get("boot") or None
        if kind == "telemetry":
            chunks = store.history_csv(robot, boot)
        elif kind == "alarms":
            chunks = store.alarms_csv(robot, boot)
        else:
            chunks = store.commands_csv(robot)
        # a page at a time on the heavy queries' threads (below ingest's priority)
        return StreamingResponse(
            dash.heavy.iterate(chunks),
            media_type="text/csv; charset=utf-8",
            headers={
                "Content-Disposition": f'attachment; filename="linewalk-{robot}-{kind}.csv"',
                "Cache-Control": "no-store",
            },
        )

    return export


async def command_api(dash: Dashboard, request: Request, session: Session) -> Response:
    if not secrets.compare_digest(request.headers.get("x-linewalk-csrf", ""), session.csrf):
        return SafeJSONResponse({"message": "missing or wrong CSRF token"}, 403)
    body = await request.body()  # bounded in size by the Guard
    try:  # and in depth before it is parsed (NaN is let through: refused and audited below)
        check_json_depth(body, "the request")
        req = json.loads(body)
    except SchemaError as error:
        return SafeJSONResponse({"message": f"not sent: {error}"}, 400)
    except ValueError as error:
        return SafeJSONResponse({"message": f"not sent: the request is not JSON ({error})"}, 400)
    if not isinstance(req, dict):
        return SafeJSONResponse({"message": "not sent: expected a JSON object"}, 400)
    robot, name = str(req.get("robot_id", ""))[:64], str(req.get("command", ""))[:64]
    value = req.get("temperature_difference_limit_k")
    sender = Sender(session.user, session.role.value, "dashboard", client_address(request))
    if name in COMMANDS and name != "stop" and req.get("confirmed") is not True:
        return SafeJSONResponse({"message": f"not sent: {name} must be confirmed"}, 400)
    try:
        counter = await anyio.to_thread.run_sync(
            dash.station.send_command, robot, name, value, sender
        )
    except CommandRefused as error:
        return SafeJSONResponse({"message": f"not sent: {error}"}, 400)
    shown = f" ΔT_max = {value:g} K" if name == "set_temperature_difference_limit" else ""
    return SafeJSONResponse(
        {
            "message": f"{name}{shown} sent to {robot} (counter {counter}); "
            "waiting for the robot's answer",
            "counter": counter,
        }
    )
