"""Random, physically valid tower ledgers and robots, for property-based tests and fuzzing.

A generated line is a sequence of catenary spans (the same model as a ledger, `catenary`):
each span has a horizontal length, a height difference between its towers and a catenary
constant c = H/w. The ranges reach beyond real ground wires on purpose (those hang in spans
of about 260-600 m with c ≈ 2,600-4,300 m): spans of 100-1,200 m, c of 800-3,000 m, height
differences up to ±35 % of the span, and the wire's slope at either tower at most 35°. A span drawn outside the
slope bound is drawn again (rejection sampling), so every generated line is one a ledger could
describe.

Robots vary the default preset's mass (20-80 kg) and the figures that decide what a robot can
do on a line: its speeds, the brake resistor, the battery's capacity and charge at the start.
Every generated robot passes the same validation as a preset file.

Two interfaces: ``random_*`` functions draw from a :class:`numpy.random.Generator` (the fuzz
benchmark, with fixed seeds), and the plain-data constructors (:class:`SpanDraw`,
:func:`towers_from_spans`, :func:`robot_variant`) let a property-based test library build
the same objects from its own draws, so that a failure shrinks to a small ledger.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from linewalk.core.line import catenary
from linewalk.core.line.section import LineSection, TowerRecord
from linewalk.core.params.base import build
from linewalk.core.params.records import RobotParams

SPAN_LENGTH_RANGE_M = (100.0, 1200.0)
CATENARY_CONSTANT_RANGE_M = (800.0, 3000.0)
#: largest height difference between a span's towers, as a fraction of its length
MAX_HEIGHT_DIFFERENCE_RATIO = 0.35
#: largest slope of the wire at either tower of a span [°]
MAX_TOWER_SLOPE_DEG = 35.0
SPAN_COUNT_RANGE = (2, 30)
ROBOT_MASS_RANGE_KG = (20.0, 80.0)
AMBIENT_RANGE_C = (-20.0, 50.0)
WEATHER_WIND_RANGE_M_PER_S = (0.0, 10.0)
WEATHER_IRRADIANCE_RANGE_W_PER_M2 = (0.0, 1100.0)


@dataclass(frozen=True)
class SpanDraw:
    """One span as drawn: horizontal length [m], height difference B − A [m], c [m]."""

    length_m: float
    height_difference_m: float
    catenary_constant_m: float

    def tower_slopes_deg(self) -> tuple[float, float]:
        """The wire's slope angle at tower A and at tower B [°], > 0 rising toward B."""
        return catenary.tower_slopes_deg(
            self.length_m, self.height_difference_m, self.catenary_constant_m
        )

    def problems(self) -> list[str]:
        """Why this span is outside the generator's ranges (empty if it is inside)."""
        out = []
        lo, hi = SPAN_LENGTH_RANGE_M
        if not lo <= self.length_m <= hi:
            out.append(f"length_m = {self.length_m} m outside [{lo}, {hi}] m")
        lo, hi = CATENARY_CONSTANT_RANGE_M
        if not lo <= self.catenary_constant_m <= hi:
            out.append(f"catenary_constant_m = {self.catenary_constant_m} m outside [{lo}, {hi}] m")
        if abs(self.height_difference_m) > MAX_HEIGHT_DIFFERENCE_RATIO * self.length_m + 1e-9:
            out.append(
                f"height_difference_m = {self.height_difference_m} m beyond "
                f"±{MAX_HEIGHT_DIFFERENCE_RATIO:.0%} of the span"
            )
        if not out:
            steepest = max(abs(a) for a in self.tower_slopes_deg())
            if steepest > MAX_TOWER_SLOPE_DEG + 1e-9:
                out.append(f"slope at a tower {steepest:.1f}° beyond {MAX_TOWER_SLOPE_DEG}°")
        return out


def towers_from_spans(
    spans: Sequence[SpanDraw], first_elevation_m: float = 500.0, prefix: str = "G"
) -> list[TowerRecord]:
    """Tower records for consecutive spans, ids ``G1, G2, …``, the first tower at chainage 0."""
    towers = []
    chainage, elevation = 0.0, first_elevation_m
    for i, span in enumerate(spans):
        towers.append(
            TowerRecord(f"{prefix}{i + 1}", chainage, elevation, span.catenary_constant_m)
        )
        chainage += span.length_m
        elevation += span.height_difference_m
    towers.append(TowerRecord(f"{prefix}{len(spans) + 1}", chainage, elevation, None))
    return towers


def line_from_spans(spans: Sequence[SpanDraw], first_elevation_m: float = 500.0) -> LineSection:
    return LineSection.from_towers(towers_from_spans(spans, first_elevation_m))


def ledger_text(towers: Sequence[TowerRecord], comment: str = "generated line") -> str:
    """The towers as a tower-ledger CSV (``linewalk.core.line.ledger`` reads it back exactly)."""
    rows = [f"# {line}" for line in comment.splitlines()]
    rows.append("tower_id,chainage_m,attachment_elevation_m,catenary_constant_m")
    for t in towers:
        c = "" if t.catenary_constant_m is None else repr(float(t.catenary_constant_m))
        rows.append(f"{t.tower_id},{float(t.chainage_m)!r},{float(t.attachment_elevation_m)!r},{c}")
    return "\n".join(rows) + "\n"


def random_span(
    rng: np.random.Generator, max_tower_slope_deg: float = MAX_TOWER_SLOPE_DEG
) -> SpanDraw:
    """One span inside every range (rejection sampling on the tower slopes, which may be
    bounded tighter than :data:`MAX_TOWER_SLOPE_DEG` for a gentler line)."""
    while True:
        length = float(rng.uniform(*SPAN_LENGTH_RANGE_M))
        c = float(rng.uniform(*CATENARY_CONSTANT_RANGE_M))
        dh = float(rng.uniform(-1.0, 1.0)) * MAX_HEIGHT_DIFFERENCE_RATIO * length
        span = SpanDraw(length, dh, c)
        if not span.problems() and max(map(abs, span.tower_slopes_deg())) <= max_tower_slope_deg:
            return span


def random_spans(
    rng: np.random.Generator,
    n_spans: int | None = None,
    max_tower_slope_deg: float = MAX_TOWER_SLOPE_DEG,
) -> list[SpanDraw]:
    n = (
        int(rng.integers(SPAN_COUNT_RANGE[0], SPAN_COUNT_RANGE[1] + 1))
        if n_spans is None
        else n_spans
    )
    return [random_span(rng, max_tower_slope_deg) for _ in range(n)]


#: what :func:`robot_variant` may change, with the range :func:`random_robot` draws from
ROBOT_RANGES: dict[str, tuple[float, float]] = {
    "mass_kg": ROBOT_MASS_RANGE_KG,
    "descent_speed_m_per_s": (0.2, 0.6),
    "servo_speed_m_per_s": (0.3, 0.8),
    "brake_resistance_ohm": (0.3, 1.5),
    "battery_capacity_ah": (4.0, 20.0),
    "initial_state_of_charge": (0.3, 0.95),
}


def robot_variant(
    base: RobotParams,
    *,
    mass_kg: float,
    descent_speed_m_per_s: float | None = None,
    servo_speed_m_per_s: float | None = None,
    brake_resistance_ohm: float | None = None,
    battery_capacity_ah: float | None = None,
    initial_state_of_charge: float | None = None,
) -> RobotParams:
    """``base`` with these figures changed (None keeps the base's), validated as a preset is.

    The maximum speed is kept at least 20 % above the faster of the two working speeds."""
    data: dict[str, Any] = base.model_dump()
    data["name"] = f"{base.name} (generated, {mass_kg:.1f} kg)"
    data["mass_kg"] = mass_kg
    if descent_speed_m_per_s is not None:
        data["descent_speed_m_per_s"] = descent_speed_m_per_s
    if servo_speed_m_per_s is not None:
        data["servo_speed_m_per_s"] = servo_speed_m_per_s
    fastest = max(data["descent_speed_m_per_s"], data["servo_speed_m_per_s"])
    data["max_speed_m_per_s"] = max(data["max_speed_m_per_s"], 1.2 * fastest)
    if brake_resistance_ohm is not None:
        data["brake_chopper"]["resistance_ohm"] = brake_resistance_ohm
    if battery_capacity_ah is not None:
        data["battery"]["capacity_ah"] = battery_capacity_ah
    if initial_state_of_charge is not None:
        b = data["battery"]
        b["initial_state_of_charge"] = min(
            max(initial_state_of_charge, b["min_state_of_charge"]), b["max_state_of_charge"]
        )
    return build(RobotParams, data, f"generated robot ({mass_kg:.1f} kg)")


def random_robot(rng: np.random.Generator, base: RobotParams) -> RobotParams:
    draws = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in ROBOT_RANGES.items()}
    return robot_variant(base, **draws)


def random_ambient_c(rng: np.random.Generator) -> float:
    return float(rng.uniform(*AMBIENT_RANGE_C))


def random_case(
    seed: int,
    max_spans: int = SPAN_COUNT_RANGE[1],
    max_tower_slope_deg: float = MAX_TOWER_SLOPE_DEG,
) -> tuple[list[SpanDraw], RobotParams, float]:
    """One generated (line, robot, ambient) from ``seed`` (the fuzz benchmark's cases)."""
    from linewalk.core.params import presets

    rng = np.random.default_rng(seed)
    spans = random_spans(
        rng, int(rng.integers(SPAN_COUNT_RANGE[0], max_spans + 1)), max_tower_slope_deg
    )
    return spans, random_robot(rng, presets.load("robot", "default")), random_ambient_c(rng)


def random_weather(rng: np.random.Generator, ambient_c: float) -> dict[str, float]:
    """A constant ``[weather]`` table at ``ambient_c``: wind of 0-10 m/s from any direction on
    a line of any azimuth, sunshine of 0-1,100 W/m² (the fuzz benchmark's ``--weather``)."""
    return {
        "line_azimuth_deg": float(rng.uniform(0.0, 360.0)),
        "ambient_temperature_c": float(ambient_c),
        "wind_speed_m_per_s": float(rng.uniform(*WEATHER_WIND_RANGE_M_PER_S)),
        "wind_direction_deg": float(rng.uniform(0.0, 360.0)),
        "irradiance_w_per_m2": float(rng.uniform(*WEATHER_IRRADIANCE_RANGE_W_PER_M2)),
    }


def write_case(
    folder: Any,
    stem: str,
    spans: Sequence[SpanDraw],
    robot: RobotParams,
    ambient_c: float,
    strategy: str,
    note: str,
    weather: Mapping[str, float] | None = None,
) -> Any:
    """Write a generated case as a mission (``stem.toml``), its ledger and its robot (and its
    constant ``[weather]``), so that ``linewalk simulate`` (and the regression tests) run it
    again."""
    from pathlib import Path

    from linewalk.core.params.presets import dump_toml

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{stem}-towers.csv").write_text(
        ledger_text(towers_from_spans(spans), note), encoding="utf-8"
    )
    (folder / f"{stem}-robot.toml").write_text(
        dump_toml(robot.model_dump(), f"generated robot: {note}"), encoding="utf-8"
    )
    mission = (
        f'# {note}\nname = "{stem}"\nledger = "{stem}-towers.csv"\n'
        f'robot = "{stem}-robot.toml"\nambient_temperature_c = {ambient_c!r}\n'
        f'strategy = "{strategy}"\n'
    )
    if weather is not None:
        mission += "\n[weather]\n" + "".join(f"{k} = {v!r}\n" for k, v in weather.items())
    path = folder / f"{stem}.toml"
    path.write_text(mission, encoding="utf-8")
    return path
