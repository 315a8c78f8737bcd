"""A line section: consecutive catenary spans between towers, addressed by arc length.

Positions along the section are arc lengths [m] along the wire from the first tower; the robot
travels toward increasing position (from tower to tower in ledger order). See `catenary` for the
span model and its limits (the robot's own weight is ignored here; `line.loaded.LoadedSection`
is the same section with the wire bending under the robot, and a mission's `line_model` picks
which one the robot rides).
"""

from __future__ import annotations

import itertools
import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from linewalk.core.line import catenary

#: the shortest span a line may have [m]: below any distance between towers (substation
#: gantries and line entries are some 20 m and more); on a shorter one the loaded wire's table
#: cannot resolve the robot's wheelbase against the span
MIN_SPAN_LENGTH_M = 10.0
#: the longest span a line may have [m]: the longest in service, the Ameralik fjord crossing
#: in Greenland, is 5,376 m (the long river and strait crossings are some 2.7-3 km)
MAX_SPAN_LENGTH_M = 6000.0
#: the largest attachment elevation, up or down [m], as telemetry bounds elevations: beyond
#: the highest lines (about 5,400 m, Tibet) and the lowest ground (the Dead Sea shore, −430 m)
MAX_ABS_ELEVATION_M = 10_000.0
#: the steepest the wire may hang at a tower [°]: the steepest mountain spans' ground wires
#: reach some 40-45° at their upper tower; a catenary constant far too small for its span
#: hangs the wire near vertical there (c = 20 m on a 520 m span: an 8,848 km wire)
MAX_WIRE_SLOPE_DEG = 60.0


def span_problems(a: TowerRecord, b: TowerRecord) -> list[str]:
    """Why the span from tower ``a`` to tower ``b`` is not one a real line has (empty if it
    is): its length, its towers' elevations and the wire's slope at them, each with the value,
    its unit and the bound. ``a`` carries the span's catenary constant (positive, finite)."""
    out = []
    for t in (a, b):
        if not abs(t.attachment_elevation_m) <= MAX_ABS_ELEVATION_M:
            out.append(
                f"tower {t.tower_id!r}: attachment_elevation_m = {t.attachment_elevation_m!r} m; "
                f"expected within ±{MAX_ABS_ELEVATION_M:g} m"
            )
    length = b.chainage_m - a.chainage_m
    if not MIN_SPAN_LENGTH_M <= length <= MAX_SPAN_LENGTH_M:
        out.append(
            f"span {a.tower_id!r}-{b.tower_id!r}: span length {length!r} m; expected "
            f"{MIN_SPAN_LENGTH_M:g}-{MAX_SPAN_LENGTH_M:g} m (the longest span in service is "
            "5,376 m)"
        )
    c = a.catenary_constant_m
    if out or c is None:
        return out
    rise = b.attachment_elevation_m - a.attachment_elevation_m
    ok, steepest = catenary.slopes_within(length, rise, c, MAX_WIRE_SLOPE_DEG)
    if not ok:
        shown = "vertical" if math.isinf(steepest) else f"{steepest:.1f}°"
        out.append(
            f"span {a.tower_id!r}-{b.tower_id!r}: the wire hangs {shown} at a tower with "
            f"catenary_constant_m = {c!r} m over a span of {length:g} m rising {rise:g} m; "
            f"expected at most {MAX_WIRE_SLOPE_DEG:g}° (a catenary constant of some hundreds "
            "to thousands of metres, c = H/w, and a height difference the span can hang)"
        )
    return out


@dataclass(frozen=True)
class TowerRecord:
    """One tower as plain data; the span quantities describe the span starting at this tower."""

    tower_id: str
    chainage_m: float
    """Horizontal position of the tower along the line [m]."""
    attachment_elevation_m: float
    """Elevation of the ground-wire attachment point [m]."""
    catenary_constant_m: float | None = None
    """Catenary constant c = H/w [m] of the span to the next tower; None on the last tower."""


@dataclass(frozen=True)
class Span:
    """One catenary span from tower A (`from_tower_id`) to tower B (`to_tower_id`)."""

    from_tower_id: str
    to_tower_id: str
    start_horizontal_m: float
    """Chainage of tower A [m]."""
    horizontal_length_m: float
    """Horizontal distance L from tower A to tower B [m]."""
    start_elevation_m: float
    """Attachment elevation h_A at tower A [m]."""
    end_elevation_m: float
    """Attachment elevation h_B at tower B [m]."""
    catenary_constant_m: float
    """c = H/w [m]."""
    vertex_x_m: float
    """Vertex position x_0 [m] from tower A; outside [0, L] for a monotonic span."""
    start_arc_m: float
    """Arc-length position [m] along the section where this span begins."""
    arc_length_m: float
    """Wire length of the span [m]."""

    @classmethod
    def between(
        cls,
        a: TowerRecord,
        b: TowerRecord,
        catenary_constant_m: float,
        start_arc_m: float,
    ) -> Span:
        """Span from tower record `a` to `b` with catenary constant [m], starting at arc [m]."""
        length = b.chainage_m - a.chainage_m
        x0 = catenary.span_vertex_x_m(
            length, a.attachment_elevation_m, b.attachment_elevation_m, catenary_constant_m
        )
        return cls(
            from_tower_id=a.tower_id,
            to_tower_id=b.tower_id,
            start_horizontal_m=a.chainage_m,
            horizontal_length_m=length,
            start_elevation_m=a.attachment_elevation_m,
            end_elevation_m=b.attachment_elevation_m,
            catenary_constant_m=catenary_constant_m,
            vertex_x_m=x0,
            start_arc_m=start_arc_m,
            arc_length_m=catenary.arc_length_m(length, x0, catenary_constant_m),
        )

    def downhill_uphill_arc_m(self) -> tuple[float, float]:
        """(downhill, uphill) arc lengths [m] of this span travelled from A to B."""
        return catenary.downhill_uphill_arc_m(
            self.horizontal_length_m, self.vertex_x_m, self.catenary_constant_m
        )


class Profile(NamedTuple):
    """Section geometry sampled at an array of arc-length positions."""

    elevation_m: NDArray[np.float64]
    slope_angle_rad: NDArray[np.float64]
    horizontal_m: NDArray[np.float64]
    span_index: NDArray[np.intp]


@dataclass(frozen=True)
class LineSection:
    """Consecutive spans; build it with `LineSection.from_towers` (or `ledger.load_ledger`)."""

    spans: tuple[Span, ...]
    _span_starts_m: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.spans:
            raise ValueError("a line section needs at least one span (two towers)")
        for prev, nxt in itertools.pairwise(self.spans):
            if prev.to_tower_id != nxt.from_tower_id:
                raise ValueError(
                    f"spans are not consecutive: span to tower {prev.to_tower_id!r} is followed "
                    f"by a span from tower {nxt.from_tower_id!r}"
                )
        object.__setattr__(self, "_span_starts_m", tuple(s.start_arc_m for s in self.spans))

    @classmethod
    def from_towers(cls, towers: Sequence[TowerRecord]) -> LineSection:
        """Section through `towers` in travel order (chainage strictly increasing [m]).

        Every tower but the last needs a positive finite `catenary_constant_m` [m], and every
        span must be one a real line has (:func:`span_problems`); raises ValueError naming the
        towers otherwise.
        """
        if len(towers) < 2:
            raise ValueError(f"a line section needs at least 2 towers, got {len(towers)}")
        seen: set[str] = set()
        for t in towers:
            if t.tower_id in seen:
                raise ValueError(f"duplicate tower_id {t.tower_id!r}")
            seen.add(t.tower_id)
            if not (math.isfinite(t.chainage_m) and math.isfinite(t.attachment_elevation_m)):
                raise ValueError(
                    f"tower {t.tower_id!r}: chainage_m and attachment_elevation_m "
                    f"must be finite [m], got {t.chainage_m!r}, "
                    f"{t.attachment_elevation_m!r}"
                )
        spans: list[Span] = []
        start_arc = 0.0
        for a, b in itertools.pairwise(towers):
            c = a.catenary_constant_m
            if c is None or not (math.isfinite(c) and c > 0.0):
                raise ValueError(
                    f"tower {a.tower_id!r}: catenary_constant_m = {c!r} [m]; "
                    f"expected a positive finite number for the span to {b.tower_id!r}"
                )
            if not b.chainage_m > a.chainage_m:
                raise ValueError(
                    f"tower {b.tower_id!r}: chainage_m = {b.chainage_m!r} [m] must "
                    f"exceed {a.chainage_m!r} [m] of tower {a.tower_id!r}"
                )
            problems = span_problems(a, b)
            if problems:
                raise ValueError("; ".join(problems))
            span = Span.between(a, b, c, start_arc)
            spans.append(span)
            start_arc = span.start_arc_m + span.arc_length_m
        return cls(tuple(spans))

    @property
    def total_arc_length_m(self) -> float:
        """Wire length [m] from the first to the last tower."""
        last = self.spans[-1]
        return last.start_arc_m + last.arc_length_m

    @property
    def tower_ids(self) -> tuple[str, ...]:
        """Tower ids in travel order."""
        return (self.spans[0].from_tower_id, *(s.to_tower_id for s in self.spans))

    @property
    def tower_arc_positions_m(self) -> tuple[float, ...]:
        """Arc-length position [m] of each tower along the section (first is 0)."""
        return (*self._span_starts_m, self.total_arc_length_m)

    def _check_range(self, position_m: float) -> None:
        total = self.total_arc_length_m
        if not 0.0 <= position_m <= total:  # NaN fails too
            raise ValueError(
                f"position_m = {position_m!r} m lies outside the section [0, {total!r}] m"
            )

    def geometry_at(self, position_m: float) -> tuple[int, float, float, float]:
        """(span_index, elevation_m [m], slope_angle_rad [rad], horizontal_m [m]) at a position.

        `position_m` [m] is arc length from the first tower. The slope angle is positive where the
        wire rises in the direction of travel. Exactly at a tower the span starting there is used
        (at the last tower, the last span). Raises ValueError outside [0, total_arc_length_m].
        """
        self._check_range(position_m)
        i = bisect_right(self._span_starts_m, position_m) - 1
        s = self.spans[i]
        x, elevation, angle = catenary.point_at_arc(
            position_m - s.start_arc_m, s.start_elevation_m, s.vertex_x_m, s.catenary_constant_m
        )
        # x = x_0 + c·asinh(...) rounds to a hair outside the span at its towers
        x = min(max(x, 0.0), s.horizontal_length_m)
        return i, elevation, angle, s.start_horizontal_m + x

    @property
    def slope_jumps_m(self) -> tuple[float, ...]:
        """Positions [m] between the towers where the slope jumps: none on the unloaded wire
        (it jumps only at the towers); a loaded line's where a wheel crosses a tower."""
        return ()

    def wheel_slopes_at(self, position_m: float) -> tuple[float, float]:
        """(front, rear) slope [rad] each wheel rests on: on the unloaded wire both are the
        slope at the position (`geometry_at`); a loaded line's differ (`line.loaded`)."""
        slope = self.geometry_at(position_m)[2]
        return slope, slope

    def wire_energy_at(self, position_m: float) -> float:
        """Energy [J] the robot's weight has stored in the wire at a position: 0 on the
        unloaded wire (a loaded line's is `LoadedLine.wire_energy_at`)."""
        self._check_range(position_m)
        return 0.0

    def profile(self, positions_m: ArrayLike) -> Profile:
        """Vectorised geometry at arc-length positions [m] (for plotting and tests).

        Returns `Profile(elevation_m, slope_angle_rad, horizontal_m, span_index)` arrays; the same
        tower convention and range check as `geometry_at`.
        """
        pos = np.asarray(positions_m, dtype=float)
        if pos.size:
            bad = pos[~((pos >= 0.0) & (pos <= self.total_arc_length_m))]
            if bad.size:
                self._check_range(float(bad.flat[0]))
        idx = np.searchsorted(np.asarray(self._span_starts_m), pos, side="right") - 1
        idx = np.clip(idx, 0, len(self.spans) - 1)

        def gather(name: str) -> NDArray[np.float64]:
            return np.array([getattr(s, name) for s in self.spans], dtype=float)[idx]

        x0, c = gather("vertex_x_m"), gather("catenary_constant_m")
        x = catenary.horizontals_at_arc_m(pos - gather("start_arc_m"), x0, c)
        return Profile(
            elevation_m=catenary.elevations_m(x, gather("start_elevation_m"), x0, c),
            slope_angle_rad=catenary.slope_angles_rad(x, x0, c),
            horizontal_m=gather("start_horizontal_m") + x,
            span_index=idx,
        )

    def downhill_arc_m(self, span_index: int) -> float:
        """Arc length [m] of span `span_index` on which the wire falls in the travel direction."""
        return self.spans[span_index].downhill_uphill_arc_m()[0]

    def uphill_arc_m(self, span_index: int) -> float:
        """Arc length [m] of span `span_index` on which the wire rises in the travel direction."""
        return self.spans[span_index].downhill_uphill_arc_m()[1]
