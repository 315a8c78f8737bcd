"""The dashboard's live state: the snapshot and history data the pages and the API serve, and
the :class:`Hub` that wakes the live streams. Split out of :mod:`linewalk.edge.ground.web`."""

from __future__ import annotations

import asyncio
import contextlib
import time
from typing import Any

import anyio
from starlette.responses import JSONResponse

from linewalk.edge.ground.station import GroundStation
from linewalk.edge.telemetry.fields import dumps
from linewalk.edge.telemetry.schema import SETTINGS_FIELDS


def web_json(obj: Any) -> str:
    """The JSON the web layer sends (API answers, the live stream): a non-finite float (a value
    stored before it was refused, or any other) is written as null, never as the NaN/Infinity
    a browser's JSON.parse refuses, and the encoding never fails on one."""
    return dumps(obj).decode()


class SafeJSONResponse(JSONResponse):
    """A JSONResponse encoded with :func:`web_json`."""

    def render(self, content: Any) -> bytes:
        return web_json(content).encode()


STREAM_MAX_HZ = 20.0
STREAM_KEEPALIVE_S = 10.0
#: data is marked stale after this many telemetry periods without a record, at least
#: STALE_MIN_S (the station batches for up to 20 ms, the page updates at most 20 times a second)
STALE_PERIODS = 3
STALE_MIN_S = 1.0
#: the period assumed for a robot whose status does not announce one [s]
DEFAULT_TELEMETRY_PERIOD_S = 1.0
#: points per chart series: the records are sampled evenly over the whole history; at most
#: what a screen shows (a 4K screen is 3,840 pixels wide)
HISTORY_DEFAULT_POINTS = 2_000
HISTORY_MAX_POINTS = 4_000
#: the history page lists the last this many alarms
HISTORY_MAX_ALARMS = 2_000
#: the charts' series: telemetry field -> (label, chart)
CHART_SERIES: dict[str, tuple[str, str]] = {
    "estimated_winding_temperature_front_c": ("winding front (est.) [°C]", "temperatures"),
    "estimated_winding_temperature_rear_c": ("winding rear (est.) [°C]", "temperatures"),
    "measured_flange_temperature_front_c": ("flange front [°C]", "temperatures"),
    "measured_flange_temperature_rear_c": ("flange rear [°C]", "temperatures"),
    "winding_temperature_difference_k": ("ΔT front − rear [K]", "difference"),
    "temperature_difference_limit_k": ("ΔT_max [K]", "difference"),
    "front_share": ("λ front share", "controls"),
    "rear_duty": ("u rear duty", "controls"),
    "speed_m_per_s": ("speed [m/s]", "speed"),
    "state_of_charge": ("state of charge", "charge"),
}


# ---------------------------------------------------------------- the live state


def snapshot(station: GroundStation, robot_id: str) -> dict[str, Any]:
    """What the live view shows of one robot, as JSON-ready data."""
    store = station.store
    latest = store.latest(robot_id, "telemetry", 1)
    status = station.status.get(robot_id)
    stats = station.stats
    period = (status or {}).get("telemetry_period_s") or DEFAULT_TELEMETRY_PERIOD_S
    return {
        "robot_id": robot_id,
        "server_unix_s": time.time(),
        "broker": {
            "connected": station.connected,
            "since_unix_s": station.broker_since_unix_s,
            "reason": station.broker_reason,
        },
        "robot_link": None
        if status is None
        else {
            "online": status["online"],
            "received_unix_s": status["received_unix_s"],
            "boot_id": status["boot_id"],
            # the settings in force on the robot as its status announced them (absent: none)
            "settings": {k: status[k] for k in SETTINGS_FIELDS if k in status},
        },
        "telemetry_period_s": period,
        "stale_after_s": max(STALE_PERIODS * period, STALE_MIN_S),
        "telemetry": latest[0] if latest else None,
        "alarms": store.latest(robot_id, "alarm", 20),
        "station_alarms": store.station_alarms(robot_id, 20),
        "commands": store.commands(robot_id, 12),
        "profile": store.profile(robot_id),
        "stats": {
            "stored": stats.stored,
            "duplicates": stats.duplicates,
            "rejected": stats.rejected,
        },
    }


def history_columns(
    station: GroundStation, robot_id: str, boot_id: str | None, points: int
) -> dict[str, Any]:
    """The charts' data: wall-clock time and each series as columns (null where unknown), the
    alarms to mark (the last :data:`HISTORY_MAX_ALARMS`), and how many records of each the
    store holds (``telemetry_stored``, ``alarms_stored``): the charts show at most ``points``
    of them, sampled evenly."""
    store = station.store
    columns = store.sampled_columns(
        robot_id, "telemetry", boot_id, ["wall_time_unix_s", *CHART_SERIES], points
    )
    alarms = store.history(robot_id, "alarm", boot_id, HISTORY_MAX_ALARMS)
    return {
        "robot_id": robot_id,
        "telemetry_stored": store.records_of(robot_id, "telemetry", boot_id),
        "alarms_stored": store.records_of(robot_id, "alarm", boot_id),
        "time_unix_s": columns["wall_time_unix_s"],
        "series": {name: columns[name] for name in CHART_SERIES},
        "labels": {name: label for name, (label, _) in CHART_SERIES.items()},
        "charts": {name: chart for name, (_, chart) in CHART_SERIES.items()},
        "alarms": [
            {
                "time_unix_s": a["wall_time_unix_s"],
                "alarm": a["alarm"],
                "reason": a["reason"],
                "position_m": a["position_m"],
            }
            for a in alarms
        ],
    }


class SharedSnapshots:
    """One snapshot per robot and change, shared by every live stream of that robot (30
    streams woken by one commit query the store once, not 30 times), computed in a worker
    thread; reused for at most ``max_age_s`` (the snapshot carries the station's clock)."""

    def __init__(self, station: GroundStation, max_age_s: float = 1.0 / STREAM_MAX_HZ) -> None:
        self.station = station
        self.max_age_s = max_age_s
        self._cache: dict[str, tuple[int, float, asyncio.Future[dict[str, Any]]]] = {}
        self.computed = 0

    async def get(self, robot_id: str, version: int) -> dict[str, Any]:
        """The snapshot of ``robot_id`` at ``version`` of the hub (a copy the caller may change
        at its top level)."""
        now = time.monotonic()
        entry = self._cache.get(robot_id)
        if entry is None or entry[0] != version or now - entry[1] > self.max_age_s:
            future = asyncio.ensure_future(
                anyio.to_thread.run_sync(snapshot, self.station, robot_id)
            )
            self.computed += 1
            entry = self._cache[robot_id] = (version, now, future)
        return dict(await asyncio.shield(entry[2]))


class Hub:
    """Wakes the live streams (on the event loop) when the station changes (on its threads)."""

    def __init__(self) -> None:
        self.version = 0
        self._event = asyncio.Event()
        self._loop: asyncio.AbstractEventLoop | None = None

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def bump_threadsafe(self) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(self._bump)

    def _bump(self) -> None:
        self.version += 1
        self._event.set()
        self._event = asyncio.Event()

    async def wait(self, seen: int, timeout_s: float) -> bool:
        """True if something changed after ``seen`` (now or within the timeout)."""
        if self.version != seen:
            return True
        with contextlib.suppress(TimeoutError):
            with anyio.fail_after(timeout_s):
                await self._event.wait()
        return self.version != seen
