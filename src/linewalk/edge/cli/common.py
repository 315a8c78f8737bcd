"""What every command group shares: exit codes, bad input, the help formatter, the argument
types, an operating-system error in words, and the robot's and ground's secrets and logging.

The argument types (:func:`finite`, :func:`positive`, :func:`non_negative`, :func:`at_most`,
:func:`whole`, :data:`port`, :data:`count`) are argparse ``type=`` callables: a value that is not
what they expect is argparse's usage error (exit 2) naming the flag, the value and what was
expected.
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Callable
from pathlib import Path

EXIT_OK = 0
#: the robot or the ground station could not do what was asked (a broker out of reach)
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class BadInput(Exception):
    """A value from the command line, a config or a secrets file that parses but is not usable
    (reported like a ParameterError: one line, exit code 2)."""


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help ends with its default, unless it names one already or is required."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.required or "(default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


# ---------------------------------------------------------------- argument types


def finite(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def non_negative(text: str) -> float:
    """A finite number ≥ 0."""
    value = finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return value


def at_most(high: float, unit: str, why: str) -> Callable[[str], float]:
    """A non-negative number at most ``high`` [unit] (``why`` says why)."""

    def parse(text: str) -> float:
        value = non_negative(text)
        if value > high:
            raise argparse.ArgumentTypeError(
                f"{text!r} {unit}: expected at most {high:g} {unit} ({why})"
            )
        return value

    return parse


def whole(low: int, high: int | None = None) -> Callable[[str], int]:
    """A whole number from ``low`` (to ``high``)."""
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


#: a TCP port
port = whole(0, 65535)
#: a count of at least one
count = whole(1)


# ---------------------------------------------------------------- errors in words

#: what an operating-system error means for a path the command was given
_OS_ERRORS: tuple[tuple[type[OSError], str], ...] = (
    (FileNotFoundError, "not found (no such file or directory)"),
    (IsADirectoryError, "is a directory (expected a file)"),
    (NotADirectoryError, "a part of the path is a file, not a directory"),
    (FileExistsError, "a file is in the way (expected a directory, or a path to create one)"),
    (PermissionError, "permission denied"),
)


def os_error_message(error: OSError, args: argparse.Namespace) -> str:
    """One line for an OSError on a path: the path, what went wrong in words (not an
    ``[Errno …]``), and, for the output directory, the flag that named it."""
    path = error.filename if error.filename is not None else ""
    what = next(
        (text for kind, text in _OS_ERRORS if isinstance(error, kind)),
        (error.strerror or str(error)).lower(),
    )
    out = getattr(args, "out", None)
    if out is not None and path and str(path).startswith(str(out)):
        return f"--out {out}: cannot write the output there: {path}: {what}"
    if isinstance(error, FileNotFoundError):
        return f"file not found: {path or error}"
    return f"{path}: {what}" if path else what


# ---------------------------------------------------------------- the robot's and ground's


def read_secret(path: Path, what: str) -> str:
    """The text of a secrets file (stripped); ``what`` is the flag or key that named its
    folder."""
    try:
        text = path.read_text().strip()
    except OSError as error:
        raise BadInput(f"{what}: cannot read {path}: {error.strerror}") from None
    if not text:
        raise BadInput(f"{what}: {path} is empty")
    return text


def read_hex_key(path: Path, what: str) -> bytes:
    """A key of at least 16 bytes written as hex digits in a secrets file."""
    text = read_secret(path, what)
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise BadInput(f"{what}: {path} does not hold hex digits") from None
    if len(key) < 16:
        raise BadInput(f"{what}: {path} holds a key of {len(key)} bytes, expected at least 16")
    return key


def add_log_level(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--log-level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="log level",
    )


def start_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), format=LOG_FORMAT)


def ambient_flag(p: argparse.ArgumentParser) -> None:
    """``--ambient-c X`` (the mission's ambient if not given)."""
    p.add_argument(
        "--ambient-c",
        type=finite,
        metavar="X",
        help="ambient temperature [°C] (default: the mission's)",
    )


def mission_flags(p: argparse.ArgumentParser) -> None:
    """A mission command's ``MISSION.toml``, ``--out DIR`` and ``--ambient-c X``."""
    p.add_argument("mission", metavar="MISSION.toml", help="mission file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    ambient_flag(p)
