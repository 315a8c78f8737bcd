"""The ground store's tables, the columns of its exports, the outcomes of a command in the audit
log and the station's own alarms."""

from __future__ import annotations

from linewalk.edge.telemetry.schema import COMMON_RECORD_FIELDS, FIELDS

SCHEMA = """
CREATE TABLE IF NOT EXISTS records (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    robot_id TEXT NOT NULL,
    boot_id TEXT NOT NULL,
    sequence INTEGER NOT NULL,
    kind TEXT NOT NULL,
    time_s REAL NOT NULL,
    received_unix_s REAL NOT NULL,
    body TEXT NOT NULL,
    UNIQUE (robot_id, boot_id, sequence)
);
CREATE INDEX IF NOT EXISTS records_robot_kind ON records (robot_id, kind, id);
CREATE INDEX IF NOT EXISTS records_received ON records (received_unix_s);
CREATE TABLE IF NOT EXISTS boots (
    robot_id TEXT NOT NULL, boot_id TEXT NOT NULL, first_seen_unix_s REAL NOT NULL,
    highest_contiguous INTEGER NOT NULL DEFAULT -1, PRIMARY KEY (robot_id, boot_id));
CREATE TABLE IF NOT EXISTS refused_records (
    robot_id TEXT NOT NULL, boot_id TEXT NOT NULL, sequence INTEGER NOT NULL,
    received_unix_s REAL NOT NULL, reason TEXT NOT NULL,
    PRIMARY KEY (robot_id, boot_id, sequence));
CREATE INDEX IF NOT EXISTS refused_received ON refused_records (received_unix_s);
CREATE TABLE IF NOT EXISTS profiles (robot_id TEXT PRIMARY KEY, body TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS command_counters (robot_id TEXT PRIMARY KEY, counter INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS rejections (
    id INTEGER PRIMARY KEY AUTOINCREMENT, received_unix_s REAL NOT NULL, topic TEXT NOT NULL,
    reason TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS commands (
    id INTEGER PRIMARY KEY AUTOINCREMENT, robot_id TEXT NOT NULL, command TEXT NOT NULL,
    temperature_difference_limit_k REAL, counter INTEGER, user TEXT NOT NULL,
    role TEXT NOT NULL, source TEXT NOT NULL, address TEXT NOT NULL,
    sent_unix_s REAL NOT NULL, expires_unix_s REAL,
    outcome TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '', answered_unix_s REAL);
CREATE INDEX IF NOT EXISTS commands_robot ON commands (robot_id, counter);
CREATE TABLE IF NOT EXISTS station_alarms (
    id INTEGER PRIMARY KEY AUTOINCREMENT, robot_id TEXT NOT NULL, time_unix_s REAL NOT NULL,
    alarm TEXT NOT NULL, reason TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS station_alarms_robot ON station_alarms (robot_id, id);
CREATE TABLE IF NOT EXISTS logins (
    id INTEGER PRIMARY KEY AUTOINCREMENT, time_unix_s REAL NOT NULL, user TEXT NOT NULL,
    address TEXT NOT NULL, outcome TEXT NOT NULL);
"""

TELEMETRY_COLUMNS = ["robot_id", "boot_id", *COMMON_RECORD_FIELDS, *FIELDS["telemetry"]]
ALARM_COLUMNS = ["robot_id", "boot_id", *COMMON_RECORD_FIELDS, *FIELDS["alarm"]]
#: the audit log's columns (and its CSV header)
COMMAND_COLUMNS = [
    "id",
    "robot_id",
    "command",
    "temperature_difference_limit_k",
    "counter",
    "user",
    "role",
    "source",
    "address",
    "sent_unix_s",
    "expires_unix_s",
    "outcome",
    "reason",
    "answered_unix_s",
]
#: outcomes of a command in the audit log
SENT, ACCEPTED, REJECTED, REFUSED = "sent", "accepted", "rejected", "refused_at_ground"
#: who sent a command the robot answered but this station never issued (its audit row's user,
#: role, source and address)
UNKNOWN_ORIGIN = "unknown origin"
#: the station's own alarm when a robot accepted such a command
UNKNOWN_ORIGIN_ALARM = "command_of_unknown_origin"
STATION_ALARM_COLUMNS = ["id", "robot_id", "time_unix_s", "alarm", "reason"]
