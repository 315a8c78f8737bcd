"""Telemetry, runtime and ground station tests (package, so helpers import from conftest)."""
