"""The robot runtime's backends, named so that they cannot be confused (issue 26): the names of
``linewalk robot --backend`` and the old ones kept as deprecated aliases."""

from __future__ import annotations

import argparse
import sys

from linewalk.core.params.base import unknown_name

#: backend → what it runs
BACKENDS = {
    "simulated-hardware": "the robot runtime's closed loop on the simulated plant",
    "linux": "the robot runtime on the Linux board's sysfs hardware (--board-config)",
    "mission-simulator": "the mission simulator's own run, published through the same link",
}
#: the old names, still accepted with a deprecation message: old → new
DEPRECATED_BACKENDS = {"sim": "simulated-hardware", "simulator": "mission-simulator"}


def backend_name(text: str) -> str:
    """``--backend``'s type: the backend's name, an old name translated (with a deprecation
    message on stderr), anything else refused with the closest name suggested."""
    if text in BACKENDS:
        return text
    if text in DEPRECATED_BACKENDS:
        new = DEPRECATED_BACKENDS[text]
        print(
            f"linewalk robot: --backend {text} is deprecated and will be removed: "
            f"use --backend {new}",
            file=sys.stderr,
        )
        return new
    raise argparse.ArgumentTypeError(unknown_name("backend", text, tuple(BACKENDS)))


def backends_help() -> str:
    """``--backend``'s help: each backend and what it runs, then the old names."""
    names = "; ".join(f"{name}: {what}" for name, what in BACKENDS.items())
    old = ", ".join(f"{o} = {n}" for o, n in DEPRECATED_BACKENDS.items())
    return f"{names} (deprecated: {old})"
