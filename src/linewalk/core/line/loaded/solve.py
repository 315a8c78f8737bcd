"""The loaded line's construction, direct solve and tables; :class:`LoadedLine` (in
:mod:`linewalk.core.line.loaded.line`) adds the table lookups. Split out of
:mod:`linewalk.core.line.loaded.line`."""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from linewalk.core.line.loaded import elastic, lookup
from linewalk.core.line.loaded.contact import (
    FIELDS,
    MAX_REFINEMENTS,
    TABLE_TOLERANCES,
    RobotOnWire,
    WheelContact,
    unit,
)
from linewalk.core.line.loaded.elastic import PointLoad, SpanSolution
from linewalk.core.line.loaded.span_wire import Piece, SpanWire, span_wires
from linewalk.core.line.section import LineSection
from linewalk.core.params.records import WireParams
from linewalk.core.units import GRAVITY_M_PER_S2


def lookup_table(
    line: LineSection, wires: tuple[SpanWire, ...], pieces: list[list[Piece]]
) -> list[float]:
    """The flat table of :mod:`linewalk.core.line.loaded.lookup` for the spans' wires and pieces."""
    spans: list[float] = []
    rows: list[float] = []
    knots: list[float] = []
    geometry: list[float] = []
    wheels: list[float] = []
    count = 0
    intervals = 0
    for s, w, span_pieces in zip(line.spans, wires, pieces, strict=True):
        spans += [
            s.start_arc_m,
            s.start_elevation_m,
            s.vertex_x_m,
            s.catenary_constant_m,
            s.start_horizontal_m,
            s.horizontal_length_m,
            s.arc_length_m,
            w.start_slope,
            count,
            len(span_pieces),
        ]
        for p in span_pieces:
            front = -1 if p.front_span is None else p.front_span
            rear = -1 if p.rear_span is None else p.rear_span
            rows += [p.start_m, p.inverse_step, p.count - 1, len(knots), intervals, front, rear]
            knots += p.knots_list
            geometry += p.fast
            wheels += p.fast_wheels
            intervals += p.count
            count += 1
    assert len(spans) == lookup.SPAN_STRIDE * len(line.spans)
    assert len(rows) == lookup.PIECE_STRIDE * count
    assert len(geometry) == lookup.GEOMETRY_STRIDE * intervals
    assert len(wheels) == lookup.WHEEL_STRIDE * intervals
    header = [0] * lookup.HEADER
    at = lookup.HEADER + len(spans)
    for name, part in (
        (lookup.H_PIECES, rows),
        (lookup.H_KNOTS, knots),
        (lookup.H_GEOMETRY, geometry),
        (lookup.H_WHEELS, wheels),
    ):
        header[name] = at
        at += len(part)
    header[lookup.H_END] = at
    return [*header, *spans, *rows, *knots, *geometry, *wheels]


class LoadedLineSolve:
    """The part of :class:`LoadedLine` that builds the tables and solves directly."""

    def __init__(
        self,
        line: LineSection,
        robot_mass_kg: float,
        wheelbase_m: float,
        wire: WireParams,
        *,
        front_load_fraction: float = 0.5,
        knot_spacing_m: float = 10.0,
    ) -> None:
        if not (math.isfinite(robot_mass_kg) and robot_mass_kg >= 0.0):
            raise ValueError(f"robot_mass_kg = {robot_mass_kg!r} kg: expected a finite number ≥ 0")
        shortest = min(s.arc_length_m for s in line.spans)
        if not (math.isfinite(wheelbase_m) and 0.0 <= wheelbase_m <= 0.25 * shortest):
            raise ValueError(
                f"wheelbase_m = {wheelbase_m!r} m: expected 0 to a quarter of the shortest "
                f"span ({0.25 * shortest:.6g} m)"
            )
        if not 0.0 <= front_load_fraction <= 1.0:
            raise ValueError(
                f"front_load_fraction = {front_load_fraction!r}: expected a value in [0, 1]"
            )
        if not knot_spacing_m > 0.0:
            raise ValueError(f"knot_spacing_m = {knot_spacing_m!r} m: expected > 0")
        self.line = line
        self.robot_mass_kg = robot_mass_kg
        self.wheelbase_m = wheelbase_m
        self.wire = wire
        self.front_load_fraction = front_load_fraction
        weight = robot_mass_kg * GRAVITY_M_PER_S2
        self._front_load_n = front_load_fraction * weight
        self._rear_load_n = weight - self._front_load_n
        self._half = 0.5 * wheelbase_m
        self._wires = span_wires(line, wire)
        self._starts = tuple(s.start_arc_m for s in line.spans)
        self._total = line.total_arc_length_m
        self._unloaded_energy = [
            elastic.wire_energy_j(w.elastic, (), w.unloaded) for w in self._wires
        ]
        errors = dict.fromkeys(FIELDS, 0.0)
        self._pieces: list[list[Piece]] = []
        for i, span in enumerate(line.spans):
            start, end = span.start_arc_m, span.start_arc_m + span.arc_length_m
            last = len(line.spans) - 1
            pieces = [
                Piece(start, start + self._half, i - 1 if i > 0 else None, i),
                Piece(start + self._half, end - self._half, i, i),
                Piece(end - self._half, end, i, i + 1 if i < last else None),
            ]
            pieces = [p for p in pieces if p.end_m > p.start_m]
            for piece in pieces:
                self._tabulate(i, piece, knot_spacing_m, errors)
            self._pieces.append(pieces)
        self.lookup_table = lookup_table(line, self._wires, self._pieces)
        """The table as :mod:`linewalk.core.line.loaded.lookup` reads it (the lookups and the batch
        kernel): one flat list of plain Python numbers (numpy scalars would make the lookup
        several times slower)."""
        self.table_errors: dict[str, float] = errors
        """Largest error [unit of the name] of the table at any interval midpoint, per field."""

    # ------------------------------------------------------------------ direct solve
    @property
    def total_arc_length_m(self) -> float:
        """Wire length [m] from the first to the last tower (as `LineSection`)."""
        return self._total

    @property
    def tower_arc_positions_m(self) -> tuple[float, ...]:
        """Arc-length position [m] of each tower (as `LineSection`)."""
        return self.line.tower_arc_positions_m

    def _check_range(self, position_m: float) -> None:
        if not 0.0 <= position_m <= self._total:  # NaN fails too
            raise ValueError(
                f"position_m = {position_m!r} m lies outside the section [0, {self._total!r}] m"
            )

    def _span_of(self, position_m: float) -> int:
        return bisect_right(self._starts, position_m) - 1

    def _piece_of(self, i: int, position_m: float) -> Piece:
        pieces = self._pieces[i]
        for piece in reversed(pieces):
            if position_m >= piece.start_m:
                return piece
        return pieces[0]

    def solve_at(self, position_m: float) -> RobotOnWire:
        """The loaded wire for the robot's reference point at `position_m` [m], solved directly
        (no table; ≈ 1 ms). Raises ValueError outside [0, total_arc_length_m]."""
        self._check_range(position_m)
        i = self._span_of(position_m)
        return self._evaluate(i, self._piece_of(i, position_m), position_m)

    def _evaluate(
        self,
        i: int,
        piece: Piece,
        position_m: float,
        guesses: dict[int, SpanSolution] | None = None,
    ) -> RobotOnWire:
        wires = self._wires
        wheels = (
            ("rear", piece.rear_span, position_m - self._half, self._rear_load_n),
            ("front", piece.front_span, position_m + self._half, self._front_load_n),
        )
        placed: dict[str, tuple[int | None, float, float]] = {}  # name -> (span, local, p)
        loads: dict[int, list[PointLoad]] = {i: []}
        for name, j, arc, load in wheels:
            if j is None:
                placed[name] = (None, 0.0, 0.0)
                continue
            wj = wires[j]
            local = min(max(arc - wj.span.start_arc_m, 0.0), wj.span.arc_length_m)
            p = min(wj.material_m(local), wj.elastic.unstretched_length_m)
            placed[name] = (j, local, p)
            loads.setdefault(j, []).append(PointLoad(p, load))
        solutions, gravity, strain = self._solve_spans(loads, guesses)
        # reference point on span i
        wi = wires[i]
        local_ref = min(max(position_m - wi.span.start_arc_m, 0.0), wi.span.arc_length_m)
        x_led, y_led, slope_led = wi.ledger_point(local_ref)
        p_ref = min(wi.material_m(local_ref), wi.elastic.unstretched_length_m)
        loaded_ref = elastic.point_at(wi.elastic, loads[i], solutions[i], p_ref)
        unloaded_ref = elastic.point_at(wi.elastic, (), wi.unloaded, p_ref)
        x_ref = min(
            max(x_led + loaded_ref.x_m - unloaded_ref.x_m, 0.0), wi.span.horizontal_length_m
        )
        contacts: dict[str, WheelContact] = {}
        sine = math.sin(slope_led)
        weight = self._front_load_n + self._rear_load_n
        for name, _, arc, load in wheels:
            span_j, local, p = placed[name]
            if span_j is None:  # on the tower beyond the section's end
                contacts[name] = self._tower_contact(name, arc, load, solutions, loads)
                continue
            contacts[name], moving, resting = self._wire_contact(
                span_j, arc, load, local, p, solutions[span_j], loads[span_j]
            )
            if weight > 0.0:
                sine += load / weight * (moving - resting) / wires[span_j].stretch_ratio(local)
        slope = math.asin(min(max(sine, -1.0), 1.0))
        # written as ledger + change so that a weightless robot gives the ledger's slope exactly
        return RobotOnWire(
            span_index=i,
            elevation_m=y_led + loaded_ref.y_m - unloaded_ref.y_m,
            slope_angle_rad=slope_led + (slope - math.asin(math.sin(slope_led))),
            horizontal_m=wi.span.start_horizontal_m + x_ref,
            horizontal_tension_n=wi.unloaded_tension_n
            + solutions[i].horizontal_tension_n
            - wi.unloaded.horizontal_tension_n,
            front=contacts["front"],
            rear=contacts["rear"],
            wire_gravity_energy_j=gravity,
            wire_strain_energy_j=strain,
        )

    def _solve_spans(
        self, loads: dict[int, list[PointLoad]], guesses: dict[int, SpanSolution] | None
    ) -> tuple[dict[int, SpanSolution], float, float]:
        """Each loaded span's solution (from ``guesses`` where given, updated in place), and the
        wire's gravity and strain energy [J] against the unloaded wire."""
        solutions: dict[int, SpanSolution] = {}
        gravity = strain = 0.0
        for j, span_loads in loads.items():
            span_loads.sort()
            wj = self._wires[j]
            guess = (guesses or {}).get(j)
            if guess is None:
                guess = elastic.lever_guess(wj.elastic, span_loads, wj.unloaded)
            sol = elastic.solve_span(wj.elastic, span_loads, guess)
            solutions[j] = sol
            g_l, s_l = elastic.wire_energy_j(wj.elastic, span_loads, sol)
            g_u, s_u = self._unloaded_energy[j]
            gravity += g_l - g_u
            strain += s_l - s_u
        if guesses is not None:
            guesses.update(solutions)
        return solutions, gravity, strain

    def _tower_contact(
        self,
        name: str,
        arc: float,
        load: float,
        solutions: dict[int, SpanSolution],
        loads: dict[int, list[PointLoad]],
    ) -> WheelContact:
        """A wheel on the tower beyond the section's end: at the end span's tower, its slope
        the wire's there (turned by the loaded span's change of tension)."""
        wires = self._wires
        k = 0 if name == "rear" else len(wires) - 1
        wk = wires[k]
        at = 0.0 if name == "rear" else wk.elastic.unstretched_length_m
        local_t = 0.0 if name == "rear" else wk.span.arc_length_m
        x_t, y_t, th_t = wk.ledger_point(local_t)
        sol_k = solutions.get(k, wk.unloaded)
        lp = elastic.point_at(wk.elastic, loads.get(k, []), sol_k, at)
        up = elastic.point_at(wk.elastic, (), wk.unloaded, at)
        v_l = lp.vertical_tension_after_n if name == "rear" else lp.vertical_tension_before_n
        v_u = up.vertical_tension_after_n if name == "rear" else up.vertical_tension_before_n
        th = (
            th_t
            + math.atan(v_l / sol_k.horizontal_tension_n)
            - math.atan(v_u / wk.unloaded.horizontal_tension_n)
        )
        x_t = min(max(x_t, 0.0), wk.span.horizontal_length_m)
        return WheelContact(None, arc, y_t, wk.span.start_horizontal_m + x_t, th, th, th, load)

    def _wire_contact(
        self,
        span_j: int,
        arc: float,
        load: float,
        local: float,
        p: float,
        sol: SpanSolution,
        span_loads: list[PointLoad],
    ) -> tuple[WheelContact, float, float]:
        """A wheel on span ``span_j`` at ``local`` [m] of arc (material position ``p``): its
        contact (the wire's slope before and after the load), and the sines of the load's
        travel on the loaded and the resting wire."""
        wj = self._wires[span_j]
        x_w, y_w, th_w = wj.ledger_point(local)
        lp = elastic.point_at(wj.elastic, span_loads, sol, p)
        up = elastic.point_at(wj.elastic, (), wj.unloaded, p)
        h_l, h_u = sol.horizontal_tension_n, wj.unloaded.horizontal_tension_n
        th_u = math.atan(up.vertical_tension_before_n / h_u)
        before = th_w + math.atan(lp.vertical_tension_before_n / h_l) - th_u
        after = th_w + math.atan(lp.vertical_tension_after_n / h_l) - th_u
        x_c = min(max(x_w + lp.x_m - up.x_m, 0.0), wj.span.horizontal_length_m)
        contact = WheelContact(
            span_j,
            arc,
            y_w + lp.y_m - up.y_m,
            wj.span.start_horizontal_m + x_c,
            before,
            after,
            0.5 * (before + after),
            load,
        )
        moving = elastic.load_travel_sine(
            h_l, lp.vertical_tension_before_n, lp.vertical_tension_after_n, wj.stiffness_n
        )
        resting = elastic.material_slope_sine(h_u, up.vertical_tension_before_n, wj.stiffness_n)
        return contact, moving, resting

    def _row(self, state: RobotOnWire, position_m: float, i: int) -> list[float]:
        wi = self._wires[i]
        local = min(max(position_m - wi.span.start_arc_m, 0.0), wi.span.arc_length_m)
        x_led, y_led, slope_led = wi.ledger_point(local)
        x_led = min(max(x_led, 0.0), wi.span.horizontal_length_m)
        row = [
            state.elevation_m - y_led,
            state.horizontal_m - (wi.span.start_horizontal_m + x_led),
            state.slope_angle_rad - slope_led,
            state.horizontal_tension_n - wi.unloaded_tension_n,
        ]
        for wheel in (state.front, state.rear):
            ref_y, ref_x, ref_th = self._wheel_ledger(wheel)
            row += [
                wheel.elevation_m - ref_y,
                wheel.horizontal_m - ref_x,
                wheel.slope_before_rad - ref_th,
                wheel.slope_after_rad - ref_th,
            ]
        row += [state.wire_gravity_energy_j, state.wire_strain_energy_j]
        return row

    def _wheel_ledger(self, wheel: WheelContact) -> tuple[float, float, float]:
        """(elevation, chainage, slope) of the unloaded ledger where `wheel` is reported."""
        if wheel.span_index is None:
            first = wheel.position_m < 0.5 * self._total
            w = self._wires[0 if first else -1]
            local = 0.0 if first else w.span.arc_length_m
        else:
            w = self._wires[wheel.span_index]
            local = min(max(wheel.position_m - w.span.start_arc_m, 0.0), w.span.arc_length_m)
        x, y, th = w.ledger_point(local)
        x = min(max(x, 0.0), w.span.horizontal_length_m)
        return y, w.span.start_horizontal_m + x, th

    def _tabulate(self, i: int, piece: Piece, spacing_m: float, errors: dict[str, float]) -> None:
        length = piece.end_m - piece.start_m
        count = max(3, math.ceil(length / spacing_m))
        for _ in range(MAX_REFINEMENTS + 1):
            knots = np.linspace(piece.start_m, piece.end_m, count + 1)
            mids = 0.5 * (knots[:-1] + knots[1:])
            guesses: dict[int, SpanSolution] = {}
            rows = [
                self._row(self._evaluate(i, piece, float(s), guesses), float(s), i) for s in knots
            ]
            piece.set_spline(knots, np.array(rows))
            exact = np.array(
                [self._row(self._evaluate(i, piece, float(s), guesses), float(s), i) for s in mids]
            )
            approx = np.array([piece.values(float(s)) for s in mids])
            worst = np.max(np.abs(approx - exact), axis=0)
            ok = all(worst[k] <= TABLE_TOLERANCES[unit(n)] for k, n in enumerate(FIELDS))
            if ok:
                break
            count *= 2
        else:
            bad = [n for k, n in enumerate(FIELDS) if worst[k] > TABLE_TOLERANCES[unit(n)]]
            raise ValueError(f"span {i}: the table does not reach its tolerances for {bad}")
        for k, name in enumerate(FIELDS):
            errors[name] = max(errors[name], float(worst[k]))
