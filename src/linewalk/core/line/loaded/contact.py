"""What the loaded line reports: the tabulated fields and their tolerances, one wheel's contact
and the robot on the wire. Split out of :mod:`linewalk.core.line.loaded.line`."""

from __future__ import annotations

import math
from typing import NamedTuple

# Tabulated quantities (columns of a table node), all as changes the robot makes.
FIELDS = (
    "delta_elevation_m",  # reference point
    "delta_horizontal_m",
    "delta_slope_rad",  # effective slope − ledger slope at the reference point
    "delta_tension_n",  # horizontal tension of the reference point's span − unloaded
    "front_delta_elevation_m",
    "front_delta_horizontal_m",
    "front_delta_before_rad",
    "front_delta_after_rad",
    "rear_delta_elevation_m",
    "rear_delta_horizontal_m",
    "rear_delta_before_rad",
    "rear_delta_after_rad",
    "wire_gravity_energy_j",
    "wire_strain_energy_j",
)
COLUMN = {name: k for k, name in enumerate(FIELDS)}
FAST = ("delta_elevation_m", "delta_horizontal_m", "delta_slope_rad")

TABLE_TOLERANCES: dict[str, float] = {
    "m": 1e-4,  # elevations and horizontal positions [m]
    "rad": 1e-5,  # slopes [rad] (≈ 0.0006°)
    "n": 0.5,  # horizontal tension [N]
    "j": 0.5,  # wire energy [J]
}
"""Largest interpolation error the build accepts at any interval midpoint, by unit."""

MAX_REFINEMENTS = 6


def unit(name: str) -> str:
    return name.rsplit("_", 1)[1]


class WheelContact(NamedTuple):
    """One wheel on the loaded wire."""

    span_index: int | None
    """Span the wheel's load bends; None beyond the first or last tower (load on the tower)."""
    position_m: float
    """Arc-length position of the wheel [m] (unloaded scale, may lie outside the section)."""
    elevation_m: float
    """Elevation of the wire under the wheel [m]."""
    horizontal_m: float
    """Chainage of the wheel's contact point [m]."""
    slope_before_rad: float
    """Slope of the wire just behind the wheel [rad], > 0 rising in the travel direction."""
    slope_after_rad: float
    """Slope of the wire just ahead of the wheel [rad]."""
    contact_slope_rad: float
    """Mean of the two: the tangent the wheel rests on [rad]."""
    load_n: float
    """Weight the wheel carries [N]."""


class RobotOnWire(NamedTuple):
    """The loaded wire's answer for one robot position (`LoadedLine.solve_at`, `.state_at`)."""

    span_index: int
    """Span of the reference point (the `LineSection` convention at towers)."""
    elevation_m: float
    """Elevation of the reference point [m]."""
    slope_angle_rad: float
    """Effective slope [rad]: m·g·sinθ is the force along the wire the wheels must hold."""
    horizontal_m: float
    """Chainage of the reference point [m]."""
    horizontal_tension_n: float
    """Horizontal tension of the reference point's span [N]."""
    front: WheelContact
    rear: WheelContact
    wire_gravity_energy_j: float
    """Gravitational energy of the whole section's wire minus the unloaded line's [J]."""
    wire_strain_energy_j: float
    """Strain energy of the whole section's wire minus the unloaded line's [J]."""

    @property
    def wire_energy_j(self) -> float:
        """Energy stored in the wire by the robot [J]: gravitational + strain change."""
        return self.wire_gravity_energy_j + self.wire_strain_energy_j

    @property
    def body_pitch_rad(self) -> float:
        """Angle of the chord from the rear to the front wheel [rad] (the body's pitch)."""
        return math.atan2(
            self.front.elevation_m - self.rear.elevation_m,
            self.front.horizontal_m - self.rear.horizontal_m,
        )
