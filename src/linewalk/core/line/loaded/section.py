"""The line section as the robot rides it when the wire bends under it: one object for every
consumer of the slope.

`LoadedSection` is a `LineSection` (the same spans, towers, arc-length positions and span
lookups) whose `geometry_at`, `profile`, `wheel_slopes_at` and `wire_energy_at` come from one
`LoadedLine` table built once per mission (`LoadedLine`: cubic splines per span, every interval's
midpoint within `TABLE_TOLERANCES` of a direct solve: 0.1 mm, 10⁻⁵ rad, 0.5 N, 0.5 J; the
errors reached are in `table_errors`). The plant, the supervisor's preview, the speed envelope
of the check before departure and the planners' routes all receive the mission's `line` and so
ask this same table. The plain `LineSection` is the unloaded wire (a mission's
`line_model = "unloaded"`, the paper's reproduction); both answer the same four questions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

from numpy.typing import ArrayLike

from linewalk.core.line.loaded.line import LoadedLine
from linewalk.core.line.section import LineSection, Profile, Span
from linewalk.core.params.records import WireParams


@lru_cache(maxsize=16)
def _table(
    spans: tuple[Span, ...], mass_kg: float, wheelbase_m: float, wire: WireParams
) -> LoadedLine:
    """One table per (spans, robot, wire): a mission loaded again (a test, a benchmark's rows,
    a sweep) reuses it instead of building it again (0.1-0.4 s on the reference line)."""
    return LoadedLine(LineSection(spans), mass_kg, wheelbase_m, wire)


@dataclass(frozen=True)
class LoadedSection(LineSection):
    """The section's spans with the robot's weight bending the wire (see the module docstring).

    Build it with :meth:`build`. Positions are `LineSection`'s (arc length along the unloaded
    wire from the first tower); the slope `geometry_at` gives is the robot's effective slope
    (m·g·sinθ is the force along the wire its wheels must hold) and `wheel_slopes_at` each
    wheel's contact slope.
    """

    loaded: LoadedLine = field(compare=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        # the plant asks these every step: bound straight to the table's lookups (the methods
        # below say the same, one call deeper)
        for name in ("geometry_at", "wheel_slopes_at", "wire_energy_at"):
            object.__setattr__(self, name, getattr(self.loaded, name))

    @classmethod
    def build(
        cls, line: LineSection, robot_mass_kg: float, wheelbase_m: float, wire: WireParams
    ) -> LoadedSection:
        """`line` [the ledger's unloaded spans] with a robot of `robot_mass_kg` [kg] on two
        wheels `wheelbase_m` [m] apart, on `wire` (its weight and EA); ValueError as
        `LoadedLine`."""
        return cls(line.spans, _table(line.spans, robot_mass_kg, wheelbase_m, wire))

    @property
    def unloaded(self) -> LineSection:
        """The ledger's unloaded section (the same spans)."""
        return self.loaded.line

    @property
    def table_errors(self) -> dict[str, float]:
        """The table's largest midpoint error per field [unit of the field's name]."""
        return self.loaded.table_errors

    @property
    def slope_jumps_m(self) -> tuple[float, ...]:
        """Positions [m] where a wheel crosses a tower (tower ± wheelbase/2, inside the
        section): the robot's slope jumps there, and is steepest on one side of the jump."""
        half = 0.5 * self.loaded.wheelbase_m
        total = self.total_arc_length_m
        if half == 0.0:
            return ()
        return tuple(
            x for t in self.tower_arc_positions_m for x in (t - half, t + half) if 0.0 < x < total
        )

    def geometry_at(self, position_m: float) -> tuple[int, float, float, float]:
        """(span_index, elevation_m [m], slope_angle_rad [rad], horizontal_m [m]) of the
        robot's reference point on the loaded wire (`LoadedLine.geometry_at`)."""
        return self.loaded.geometry_at(position_m)

    def profile(self, positions_m: ArrayLike) -> Profile:
        """`geometry_at` over an array of positions [m] (`LoadedLine.profile`)."""
        return self.loaded.profile(positions_m)

    def wheel_slopes_at(self, position_m: float) -> tuple[float, float]:
        """(front, rear) contact slopes [rad] (`LoadedLine.wheel_slopes_at`)."""
        return self.loaded.wheel_slopes_at(position_m)

    def wire_energy_at(self, position_m: float) -> float:
        """Energy [J] the robot has stored in the wire (`LoadedLine.wire_energy_at`)."""
        return self.loaded.wire_energy_at(position_m)
