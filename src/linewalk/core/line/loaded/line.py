"""A line section whose wire bends under the robot: the loaded-span model, tabulated per span.

`LoadedLine(line, robot_mass_kg, wheelbase_m, wire)` binds a `LineSection` (the ledger's
unloaded catenaries), the robot's weight on its two wheels and the wire's preset, and answers
for any robot position what the wire does under it. Conventions:

* **Position** `position_m` [m] is what `LineSection` calls position: arc length along the
  *unloaded* wire from the first tower. It names a material point of the wire (the point that
  was at that arc length before the robot came), so the towers and the section's length stay
  where they are. The robot's rolled distance differs from it by the change of the wire's
  stretch between the first tower and the robot (≈ ΔT·s/EA, a few centimetres on a span).
* **The robot's reference point** is the material point at `position_m`, midway between the
  wheels: the rear wheel at `position_m − wheelbase/2`, the front wheel at
  `position_m + wheelbase/2` (same arc-length scale). Its elevation is the loaded wire's there
  (0.6 m of wire sags ≈ 0.02 mm below the chord between the wheels).
* **Each wheel** carries a fixed share of the weight as a vertical point load (front:
  `front_load_fraction`, the static share; the shift braking causes is not modelled). A wheel
  beyond the first or last tower rests on the tower (its load does not bend the wire) and is
  reported at that tower with the wire's slope there. A wheel exactly at a tower belongs, like
  a position in `LineSection`, to the span starting there.
* **Wheel slopes**: the wire kinks under each wheel, from `slope_before_rad` (the wire just
  behind the wheel, toward the first tower) to `slope_after_rad` (just ahead). The wheel's
  `contact_slope_rad` is their mean: the tangent the wheel rests on, the direction in which its
  load splits into normal load (P·cos) and traction (P·sin). `wheel_slopes_at` returns those.
* **The robot's slope** (`geometry_at`'s `slope_angle_rad`) is the effective slope θ for which
  m·g·sinθ is the force along the wire that the wheels must hold: the derivative, with respect
  to the position, of the potential energy of robot *and* wire (`elastic.load_travel_sine` per
  wheel). It equals the traction on the wheels' contact tangents, Σ P_k·sin(contact slope), and
  the pitch of the body within 2e-4 rad (tested). Because the wire stores and returns energy as the
  robot moves, sinθ ≠ d(elevation)/d(position): an energy audit must add the change of
  `wire_energy_at` (gravitational + strain energy of the wire relative to the unloaded line) to
  the robot's m·g·Δ(elevation). At a tower the reference point is at the attachment, so the
  robot's potential energy from tower to tower is unchanged by the bending; the work of the
  force differs from it only by what the wire holds with the wheels half a wheelbase either
  side of the towers (a few J). The baseline of the slope is the ledger's slope at the
  reference point, as for a point robot (so that a weightless robot is `LineSection`): the
  wheels' own slopes across a tower's kink are in `state_at`/`wheel_slopes_at`.

The shape itself comes from `elastic` (Irvine's elastic catenary, per span, towers fixed). The
ledger's catenary is the unloaded shape: the model's unloaded elastic wire (the ledger's length
unstretched by the ledger's tension, the ledger's weight) differs from it by < 0.1 mm on real
spans, < 1 mm at the generator's extremes (tested); every output is the ledger's value plus the
change the robot makes (loaded − unloaded elastic solution at the same material point), so
`robot_mass_kg = 0` reproduces `LineSection` exactly.

The table: per span three stretches of robot position (the rear wheel on the previous span,
both wheels on the span, the front wheel on the next span), a cubic spline through direct
solves on each; the build checks every interval's midpoint against a direct solve and refines
the stretch until the errors are below `TABLE_TOLERANCES`; the errors reached are kept in
`LoadedLine.table_errors`.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from linewalk.core.line.loaded import elastic, lookup
from linewalk.core.line.loaded.contact import (
    COLUMN,
    FAST,
    FIELDS,
    MAX_REFINEMENTS,
    TABLE_TOLERANCES,
    RobotOnWire,
    WheelContact,
    unit,
)
from linewalk.core.line.loaded.elastic import PointLoad
from linewalk.core.line.loaded.solve import LoadedLineSolve
from linewalk.core.line.loaded.span_wire import Piece, SpanWire, span_wires
from linewalk.core.line.section import Profile

# the names this module held before it was split, importable from here as before
__all__ = [
    "COLUMN",
    "FAST",
    "FIELDS",
    "MAX_REFINEMENTS",
    "TABLE_TOLERANCES",
    "LoadedLine",
    "Piece",
    "RobotOnWire",
    "SpanWire",
    "WheelContact",
    "span_wires",
    "unit",
]


class LoadedLine(LoadedLineSolve):
    """The line section with the robot's weight bending each span (see the module docstring).

    `robot_mass_kg` [kg] ≥ 0, `wheelbase_m` [m] ≥ 0 (0 puts both loads at the reference point:
    one point load) and at most a quarter of the shortest span, `front_load_fraction` in [0, 1].
    `wire` gives the weight per metre w (with the ledger's catenary constants: H0 = c·w) and EA.
    Building tabulates every span (≈ 0.1-0.3 s per span).
    """

    # ------------------------------------------------------------------ table lookups
    def geometry_at(self, position_m: float) -> tuple[int, float, float, float]:
        """(span_index, elevation_m [m], slope_angle_rad [rad], horizontal_m [m]) at a position.

        The same signature, conventions and range check as `LineSection.geometry_at`, for the
        robot's reference point on the loaded wire; the slope is the robot's effective slope
        (module docstring). Raises ValueError outside [0, total_arc_length_m].
        """
        if not 0.0 <= position_m <= self._total:  # NaN fails too
            self._check_range(position_m)
        i = bisect_right(self._starts, position_m) - 1
        return lookup.loaded_geometry(self.lookup_table, 0, i, position_m)

    def state_at(self, position_m: float) -> RobotOnWire:
        """Everything `solve_at` gives, from the table (within `table_errors`)."""
        self._check_range(position_m)
        i = self._span_of(position_m)
        w = self._wires[i]
        local = position_m - w.span.start_arc_m
        x, y, th = w.ledger_point(local)
        x = min(max(x, 0.0), w.span.horizontal_length_m)
        piece = self._piece_of(i, position_m)
        v = piece.values(position_m)
        col = COLUMN
        wheels = {}
        for name, span_j, arc, load in (
            ("front", piece.front_span, position_m + self._half, self._front_load_n),
            ("rear", piece.rear_span, position_m - self._half, self._rear_load_n),
        ):
            probe = WheelContact(span_j, arc, 0.0, 0.0, 0.0, 0.0, 0.0, load)
            ref_y, ref_x, ref_th = self._wheel_ledger(probe)
            before = ref_th + v[col[f"{name}_delta_before_rad"]]
            after = ref_th + v[col[f"{name}_delta_after_rad"]]
            wheels[name] = WheelContact(
                span_j,
                arc,
                ref_y + v[col[f"{name}_delta_elevation_m"]],
                ref_x + v[col[f"{name}_delta_horizontal_m"]],
                float(before),
                float(after),
                float(0.5 * (before + after)),
                load,
            )
        return RobotOnWire(
            span_index=i,
            elevation_m=float(y + v[col["delta_elevation_m"]]),
            slope_angle_rad=float(th + v[col["delta_slope_rad"]]),
            horizontal_m=float(
                w.span.start_horizontal_m
                + min(max(x + v[col["delta_horizontal_m"]], 0.0), w.span.horizontal_length_m)
            ),
            horizontal_tension_n=float(w.unloaded_tension_n + v[col["delta_tension_n"]]),
            front=wheels["front"],
            rear=wheels["rear"],
            wire_gravity_energy_j=float(v[col["wire_gravity_energy_j"]]),
            wire_strain_energy_j=float(v[col["wire_strain_energy_j"]]),
        )

    def _span_index(self, position_m: float) -> int:
        if not 0.0 <= position_m <= self._total:  # NaN fails too
            self._check_range(position_m)
        return bisect_right(self._starts, position_m) - 1

    def wheel_slopes_at(self, position_m: float) -> tuple[float, float]:
        """(front, rear) contact slopes [rad]: the mean of the wire's slope just behind and just
        ahead of each wheel, > 0 rising in the travel direction (from the table, ≈ 2 µs)."""
        return lookup.loaded_wheel_slopes(
            self.lookup_table,
            0,
            len(self._wires),
            self._span_index(position_m),
            position_m,
            self._half,
        )

    def horizontal_tension_at(self, position_m: float) -> float:
        """Horizontal tension [N] of the span the reference point is on (from the table)."""
        i = self._span_index(position_m)
        return self._wires[i].unloaded_tension_n + lookup.loaded_tension_change_n(
            self.lookup_table, 0, i, position_m
        )

    def wire_energy_at(self, position_m: float) -> float:
        """Gravitational + strain energy [J] the robot has stored in the wire (from the table,
        ≈ 1 µs); 0 with the robot's weight on the towers."""
        return lookup.loaded_wire_energy(
            self.lookup_table, 0, self._span_index(position_m), position_m
        )

    def profile(self, positions_m: ArrayLike) -> Profile:
        """`geometry_at` over an array of positions [m], as `LineSection.profile`."""
        pos = np.asarray(positions_m, dtype=float)
        rows = [self.geometry_at(float(p)) for p in pos.ravel()]
        if not rows:
            empty = np.empty(pos.shape)
            return Profile(empty, empty.copy(), empty.copy(), np.empty(pos.shape, dtype=np.intp))
        idx, y, th, x = (np.array(col) for col in zip(*rows, strict=False))
        return Profile(
            elevation_m=y.reshape(pos.shape),
            slope_angle_rad=th.reshape(pos.shape),
            horizontal_m=x.reshape(pos.shape),
            span_index=idx.astype(np.intp).reshape(pos.shape),
        )

    def wire_elevations_at(
        self, robot_position_m: float, positions_m: Sequence[float] | NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Elevation [m] of the loaded wire at `positions_m` [m] while the robot's reference
        point is at `robot_position_m` [m] (direct solve; for plots and tests)."""
        self._check_range(robot_position_m)
        i = self._span_of(robot_position_m)
        piece = self._piece_of(i, robot_position_m)
        loads: dict[int, list[PointLoad]] = {}
        for j, arc, load in (
            (piece.rear_span, robot_position_m - self._half, self._rear_load_n),
            (piece.front_span, robot_position_m + self._half, self._front_load_n),
        ):
            if j is None:
                continue
            wj = self._wires[j]
            local = min(max(arc - wj.span.start_arc_m, 0.0), wj.span.arc_length_m)
            p = min(wj.material_m(local), wj.elastic.unstretched_length_m)
            loads.setdefault(j, []).append(PointLoad(p, load))
        solutions = {}
        for j, span_loads in loads.items():
            span_loads.sort()
            w = self._wires[j]
            guess = elastic.lever_guess(w.elastic, span_loads, w.unloaded)
            solutions[j] = elastic.solve_span(w.elastic, span_loads, guess)
        out = []
        for s in np.asarray(positions_m, dtype=float):
            self._check_range(float(s))
            j = self._span_of(float(s))
            wj = self._wires[j]
            local = float(s) - wj.span.start_arc_m
            _, y, _ = wj.ledger_point(local)
            if j in loads:
                p = min(wj.material_m(local), wj.elastic.unstretched_length_m)
                y += (
                    elastic.point_at(wj.elastic, sorted(loads[j]), solutions[j], p).y_m
                    - elastic.point_at(wj.elastic, (), wj.unloaded, p).y_m
                )
            out.append(y)
        return np.array(out)
