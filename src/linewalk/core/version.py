"""The installed version of linewalk (``linewalk.__version__``, ``linewalk --version``):
the distribution's metadata, so that pyproject.toml's ``version`` is the one source."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version


def installed_version() -> str:
    """The installed distribution's version; ``0+unknown`` from a source tree never installed."""
    try:
        return version("linewalk")
    except PackageNotFoundError:
        return "0+unknown"


VERSION = installed_version()
