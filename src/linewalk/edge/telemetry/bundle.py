"""What a robot's bundle (``linewalk ground init DIR`` → ``DIR/robots/<robot>/``) says about its
broker, besides its secrets: ``broker.toml`` with the port ``ground init --broker-port`` gave
Mosquitto, so that ``linewalk robot --bundle …`` connects there without being told again."""

from __future__ import annotations

import tomllib
from pathlib import Path

#: the bundle's file naming its broker
BROKER_FILE = "broker.toml"
#: the port a robot uses when neither its bundle nor its command line names one
DEFAULT_BROKER_PORT = 8883


def render_broker_file(port: int) -> str:
    """``broker.toml``'s text for a broker on TLS port ``port``."""
    return (
        "# the broker this bundle was made for (linewalk ground init --broker-port);\n"
        "# linewalk robot --broker-port overrides it\n"
        f"port = {int(port)}\n"
    )


def read_broker_port(bundle: Path) -> int | None:
    """The broker port ``bundle``'s ``broker.toml`` names; None without the file (a bundle made
    before it existed). A file that cannot be read or names no valid port is a ValueError that
    names the file, the value and what was expected."""
    path = bundle / BROKER_FILE
    if not path.exists():
        return None
    try:
        port = tomllib.loads(path.read_text(encoding="utf-8")).get("port")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ValueError(f"{path}: cannot read it ({error})") from None
    if not isinstance(port, int) or isinstance(port, bool) or not 1 <= port <= 65535:
        raise ValueError(f"{path}: port = {port!r}: expected a TCP port, 1 … 65535")
    return port
