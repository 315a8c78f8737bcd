"""What the runtime's commands share: exit codes, bad input, reading secrets, argument types and
logging. Split out of :mod:`linewalk.edge.cli.runtime`."""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Callable
from pathlib import Path

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
#: how long a robot stopped by SIGTERM/SIGINT waits for its outbox to be acknowledged [s]
SIGNAL_FLUSH_S = 2.0
LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class BadInput(Exception):
    """A value from the command line, a config or a secrets file that is not usable."""


def _secret(path: Path, what: str) -> str:
    try:
        text = path.read_text().strip()
    except OSError as error:
        raise BadInput(f"{what}: cannot read {path}: {error.strerror}") from None
    if not text:
        raise BadInput(f"{what}: {path} is empty")
    return text


def _hex_key(path: Path, what: str) -> bytes:
    text = _secret(path, what)
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise BadInput(f"{what}: {path} does not hold hex digits") from None
    if len(key) < 16:
        raise BadInput(f"{what}: {path} holds a key of {len(key)} bytes, expected at least 16")
    return key


def _whole(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number from ``low`` (to ``high``)."""
    expected = f"expected {low} to {high}" if high is not None else f"expected at least {low}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text!r}: {expected}")
        return value

    return parse


def _number(positive: bool) -> Callable[[str], float]:
    """An argparse type: a finite number, > 0 or >= 0."""
    expected = "a finite number > 0" if positive else "a finite number >= 0"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
        return value

    return parse


_port = _whole(0, 65535)
_count = _whole(1)
_non_negative = _number(positive=False)
_positive = _number(positive=True)


def _logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), format=LOG_FORMAT)


def _log_level(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--log-level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="log level",
    )


def _help() -> type[argparse.HelpFormatter]:
    from linewalk.edge.cli.main import DefaultsHelpFormatter

    return DefaultsHelpFormatter
