"""Shared fixtures: the reference mission and small custom missions built in tmp_path."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

from linewalk.core.mission import Mission, PlantRobot, load_mission, mission_from_dict
from linewalk.core.params.mismatch import scaled_motor
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "examples" / "reference-114-119.toml"


@pytest.fixture(scope="session")
def reference_mission() -> Mission:
    return load_mission(REFERENCE)


@pytest.fixture(scope="session")
def reference_runs(reference_mission: Mission) -> dict[str, SimulationResult]:
    """Each strategy over the reference mission at its default step (computed once)."""
    return {name: simulate(reference_mission, name) for name in ("servo", "baseline", "paper")}


def write_ledger(
    folder: Path, rows: list[tuple[str, float | None, float]], catenary_constant_m: float = 2668.0
) -> Path:
    """A ledger from (tower id, span length to the next tower or None, elevation) rows."""
    lines = ["tower_id,span_length_m,attachment_elevation_m,catenary_constant_m"]
    for tower, span, elevation in rows:
        c = "" if span is None else f"{catenary_constant_m}"
        lines.append(f"{tower},{'' if span is None else span},{elevation},{c}")
    path = folder / "towers.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def make_mission(
    folder: Path, rows: list[tuple[str, float | None, float]], **config: Any
) -> Mission:
    ledger = write_ledger(folder, rows, config.pop("catenary_constant_m", 2668.0))
    data: dict[str, Any] = {"name": "test", "ledger": ledger.name, "ambient_temperature_c": 25.0}
    data.update(config)
    return mission_from_dict(data, folder, "test mission")


# --------------------------------------------------------------------------- hypothesis profiles
# `make test`: a fixed (derandomised), fast profile; `make fuzz`: a long random one
# (HYPOTHESIS_PROFILE=fuzz). Deadlines are off: a case is a whole mission.
settings.register_profile(
    "ci",
    max_examples=6,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "fuzz", max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def with_plant_motors(mission: Mission, front: dict[str, float], rear: dict[str, float]) -> Mission:
    """``mission`` with a ``[plant]`` robot whose motors are the mission's scaled by the
    factors of :func:`linewalk.core.params.mismatch.scaled_motor` (the controller keeps the
    mission's)."""
    plant = PlantRobot(
        mission.robot,
        scaled_motor(mission.front_motor, front),
        scaled_motor(mission.rear_motor, rear),
        mission.gearhead,
    )
    return dataclasses.replace(mission, plant=plant)
