"""The loaded-span model (linewalk.core.line.loaded), in layers with stated tolerances:

1. the wire preset and published data: the elastic wire reproduces the vendor's sag-tension
   table (EA and α together);
2. hand-computed values: the inextensible unloaded limit is `linewalk.core.line.catenary`, the kink
   under a load is P/H, ΔH and the deflection of a mid-span load match shallow-cable theory
   (Irvine, Cable Structures, ch. 2), tension rises with load, a level span is symmetric, one
   load vs two;
3. an independent solver: a discretised chain (linewalk.core.line.loaded.chain, Newton on the total
   potential energy) agrees within 1 cm and 0.05° on level, inclined and monotonic spans;
4. the unloaded limit: a weightless robot gives `LineSection` to 1e-9 relative;
5. energy: the force slope is the derivative of robot + wire potential energy, the potential
   energy released from tower to tower is unchanged, the wire's energy bounds;
6. the table: its measured errors, and a property test over generated lines.
"""

from __future__ import annotations

import math
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq
from strategies import lines

from linewalk.core.line import LineSection, TowerRecord, catenary, load_ledger
from linewalk.core.line import generate as gen
from linewalk.core.line.loaded import TABLE_TOLERANCES, LoadedLine, elastic
from linewalk.core.line.loaded.chain import chain_for_span
from linewalk.core.line.loaded.elastic import ElasticSpan, PointLoad
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError, build
from linewalk.core.params.records import WireParams
from linewalk.core.units import GRAVITY_M_PER_S2 as G

ROOT = Path(__file__).resolve().parents[2]
KGF = G  # N per kgf
WIRE = presets.load("wire", "gs-7x3.15")
REFERENCE_C_M = 1142.0 * KGF / WIRE.weight_n_per_m  # the reference line's everyday tension


def single_span(length_m: float, rise_m: float, c_m: float = REFERENCE_C_M) -> LineSection:
    return LineSection.from_towers(
        [TowerRecord("A", 0.0, 100.0, c_m), TowerRecord("B", length_m, 100.0 + rise_m, None)]
    )


@pytest.fixture(scope="module")
def reference_line() -> LineSection:
    return load_ledger(ROOT / "examples" / "reference-114-119-towers.csv")


@pytest.fixture(scope="module")
def reference_loaded(reference_line: LineSection) -> LoadedLine:
    robot = presets.load("robot", "default")
    return LoadedLine(reference_line, robot.mass_kg, robot.wheelbase_m, WIRE)


# --- 1. the wire preset and the vendor's sag-tension table ---------------------------------------


def test_wire_preset_matches_the_vendor_table() -> None:
    assert WIRE.cross_section_area_m2 == pytest.approx(54.55e-6, abs=0.005e-6)  # table: 54.55 mm²
    assert WIRE.elastic_modulus_pa == pytest.approx(1.933e6 * KGF * 1e4, rel=1e-4)
    assert WIRE.axial_stiffness_n == pytest.approx(10.34e6, rel=1e-3)
    assert WIRE.rated_strength_n == pytest.approx(5710 * KGF, rel=2e-3)
    # the ledger's catenary constant of the reference line follows from the same wire
    assert pytest.approx(2668.3, abs=0.1) == REFERENCE_C_M


def test_wire_record_rejects_a_diameter_in_millimetres() -> None:
    data = WIRE.model_dump()
    data["strand_diameter_m"] = 3.15
    with pytest.raises(ParameterError, match="mass_kg_per_m"):
        build(WireParams, data, "test")


# Janta Cables' table, 7/3.15 (docs/parameters.md): level span [m], 1142 kgf at 32 °C with sag
# [m], then at 53 °C tension [kgf] and sag [m]. Printed to 1 kgf and 0.01 m.
VENDOR_ROWS = [
    (260.0, 3.17, 1007.0, 3.59),
    (275.0, 3.54, 1013.0, 3.99),
    (320.0, 4.80, 1031.0, 5.31),
    (350.0, 5.74, 1041.0, 6.30),
    (380.0, 6.76, 1050.0, 7.36),
    (400.0, 7.50, 1056.0, 8.11),
]


@pytest.mark.parametrize("row", VENDOR_ROWS)
def test_elastic_wire_reproduces_the_vendor_sag_tension_table(
    row: tuple[float, float, float, float],
) -> None:
    length, sag_32, tension_53_kgf, sag_53 = row
    line = single_span(length, 0.0)
    span = line.spans[0]
    sag = 100.0 - line.geometry_at(0.5 * span.arc_length_m)[1]
    assert sag == pytest.approx(sag_32, abs=0.01)  # one unit of the table's last digit
    wires = _span_models(line)
    model = wires[0].elastic
    # 21 K warmer: the unstretched wire is longer by α·ΔT
    hot = model._replace(
        unstretched_length_m=model.unstretched_length_m
        * (1.0 + WIRE.thermal_expansion_coefficient_per_k * 21.0)
    )
    solution = elastic.solve_span(hot)
    mid = elastic.point_at(hot, (), solution, 0.5 * hot.unstretched_length_m)
    assert solution.horizontal_tension_n / KGF == pytest.approx(tension_53_kgf, abs=0.6)
    assert -mid.y_m == pytest.approx(sag_53, abs=0.01)


def _span_models(line: LineSection):
    from linewalk.core.line.loaded.line import span_wires

    return span_wires(line, WIRE)


# --- 2. hand-computed values ----------------------------------------------------------------------


@pytest.mark.parametrize("length, rise", [(520.0, 0.0), (600.0, -55.0), (500.0, 150.0)])
def test_inextensible_unloaded_span_is_the_catenary(length: float, rise: float) -> None:
    line = single_span(length, rise)
    span = line.spans[0]
    c = span.catenary_constant_m
    h0 = c * WIRE.weight_n_per_m
    start_slope = -math.sinh(span.vertex_x_m / c)
    assert elastic.unstretched_arc_m(span.arc_length_m, start_slope, c, 0.0) == span.arc_length_m
    model = ElasticSpan(length, rise, span.arc_length_m, WIRE.weight_n_per_m, math.inf)
    solution = elastic.solve_span(model)
    assert solution.horizontal_tension_n == pytest.approx(h0, rel=1e-9)
    assert solution.start_vertical_tension_n == pytest.approx(h0 * start_slope, rel=1e-9)
    for s in np.linspace(0.0, span.arc_length_m, 9):
        x, y, slope = catenary.point_at_arc(float(s), 0.0, span.vertex_x_m, c)
        point = elastic.point_at(model, (), solution, float(s))
        assert point.x_m == pytest.approx(x, rel=1e-9, abs=1e-9)
        assert point.y_m == pytest.approx(y, rel=1e-9, abs=1e-9)
        assert math.atan(point.vertical_tension_before_n / solution.horizontal_tension_n) == (
            pytest.approx(slope, rel=1e-9, abs=1e-12)
        )


def test_unstretched_length_against_quad() -> None:
    line = single_span(600.0, -55.0)
    span = line.spans[0]
    c, x0 = span.catenary_constant_m, span.vertex_x_m
    k = c * WIRE.weight_n_per_m / WIRE.axial_stiffness_n
    for x_end in (0.3, 150.0, 600.0):
        reference, _ = quad(
            lambda x: math.cosh((x - x0) / c) / (1.0 + k * math.cosh((x - x0) / c)),
            0.0,
            x_end,
            epsabs=0.0,
            epsrel=1e-13,
        )
        arc = catenary.arc_length_m(x_end, x0, c)
        got = elastic.unstretched_arc_m(arc, -math.sinh(x0 / c), c, k)
        assert got == pytest.approx(reference, rel=1e-12)


@pytest.mark.parametrize(
    "length, rise, c, tolerance_m",
    [
        (520.0, -35.0, REFERENCE_C_M, 1e-4),  # the reference line's spans
        (600.0, -55.0, REFERENCE_C_M, 1e-4),
        (100.0, 0.0, 3000.0, 1e-4),
        (1200.0, 400.0, 3000.0, 1e-3),  # the generator's longest, steepest, slackest
        (1200.0, -420.0, 3000.0, 1e-3),
        (1200.0, 0.0, 800.0, 1e-3),
    ],
)
def test_unloaded_elastic_wire_is_the_ledger_catenary(
    length: float, rise: float, c: float, tolerance_m: float
) -> None:
    # The ledger's length unstretched and its weight, as one uniform elastic wire: the same
    # shape within 0.1 mm on real spans (1 mm on the generator's extremes: 0.7 mm at most) and
    # the same tension within 2e-5; the ledger's catenary ignores that the weight per stretched
    # metre varies with the tension along the span. The outputs of LoadedLine add only the
    # robot's change to the ledger, so this offset never reaches them.
    line = single_span(length, rise, c)
    model = _span_models(line)[0]
    span = line.spans[0]
    h0 = c * WIRE.weight_n_per_m
    assert model.unloaded.horizontal_tension_n == pytest.approx(h0, rel=2e-5)
    for s in np.linspace(0.0, span.arc_length_m, 41):
        p = model.material_m(float(s))
        point = elastic.point_at(model.elastic, (), model.unloaded, p)
        x, y, _ = catenary.point_at_arc(float(s), 0.0, span.vertex_x_m, c)
        assert point.x_m == pytest.approx(x, abs=tolerance_m)
        assert point.y_m == pytest.approx(y, abs=tolerance_m)
        # and the stretched length back to the ledger's arc length
        assert elastic.stretched_arc_m(model.elastic, (), model.unloaded, p) == pytest.approx(
            float(s), abs=tolerance_m
        )


def _level_span_model(length: float = 400.0) -> tuple[ElasticSpan, float]:
    line = single_span(length, 0.0)
    return _span_models(line)[0].elastic, line.spans[0].catenary_constant_m


@pytest.mark.parametrize("load_n", [1.0, 50.0, 392.3, 1000.0])
def test_mid_span_load_matches_shallow_cable_theory(load_n: float) -> None:
    # Irvine ch. 2 for a level shallow cable: the extra deflection v under a point load P at
    # mid-span with v'' = (h·w/H − P·δ)/(H + h), and compatibility ∫z'v' + ½∫v'² = h·L_e/EA.
    length = 400.0
    model, c = _level_span_model(length)
    w, ea = WIRE.weight_n_per_m, WIRE.axial_stiffness_n
    h0 = c * w
    sag = w * length**2 / (8 * h0)
    effective_length = length * (1 + 8 * (sag / length) ** 2)

    def compatibility(h: float) -> float:
        mean = (load_n * length**2 / 8 - h * w * length**3 / (12 * h0)) / (h0 + h)
        square = (
            load_n**2 * length / 4
            - load_n * h * w * length**2 / (4 * h0)
            + h**2 * w**2 * length**3 / (12 * h0**2)
        ) / (h0 + h) ** 2
        return w / h0 * mean + 0.5 * square - h * effective_length / ea

    rise = brentq(compatibility, 0.0, 1e5)
    deflection = (load_n * length / 4 - rise * w * length**2 / (8 * h0)) / (h0 + rise)
    unloaded = elastic.solve_span(model)
    mid = 0.5 * model.unstretched_length_m
    loads = [PointLoad(mid, load_n)]
    solution = elastic.solve_span(model, loads)
    got = elastic.point_at(model, loads, solution, mid).y_m
    before = elastic.point_at(model, (), unloaded, mid).y_m
    assert solution.horizontal_tension_n - unloaded.horizontal_tension_n == pytest.approx(
        rise, rel=5e-3
    )
    assert before - got == pytest.approx(deflection, rel=5e-3)


@pytest.mark.parametrize("where", [0.1, 0.37, 0.5, 0.9])
def test_kink_angle_is_load_over_tension(where: float) -> None:
    # measured from the shape, not from V: chords over 0.01 mm on each side of the load
    model, _ = _level_span_model()
    p = where * model.unstretched_length_m
    for load_n in (0.5, 196.0):
        loads = [PointLoad(p, load_n)]
        solution = elastic.solve_span(model, loads)
        h = solution.horizontal_tension_n
        at, back, ahead = (
            elastic.point_at(model, loads, solution, q) for q in (p, p - 1e-5, p + 1e-5)
        )
        before = math.atan2(at.y_m - back.y_m, at.x_m - back.x_m)
        after = math.atan2(ahead.y_m - at.y_m, ahead.x_m - at.x_m)
        mean = 0.5 * (before + after)
        # tanθ_a − tanθ_b = P/H, so the kink is ≈ P·cos²θ/H
        assert after - before == pytest.approx(load_n * math.cos(mean) ** 2 / h, rel=2e-3)
        if load_n < 1.0:
            assert after - before == pytest.approx(load_n / h, rel=1e-2)


def test_horizontal_tension_rises_with_load_and_falls_toward_the_towers(
    reference_line: LineSection,
) -> None:
    mid = reference_line.spans[0].arc_length_m / 2
    tensions = [
        LoadedLine(reference_line, mass, 0.6, WIRE).solve_at(mid).horizontal_tension_n
        for mass in (0.0, 10.0, 40.0, 58.0, 100.0)
    ]
    assert tensions[0] == pytest.approx(
        reference_line.spans[0].catenary_constant_m * WIRE.weight_n_per_m, rel=1e-12
    )
    assert all(b > a for a, b in pairwise(tensions))
    # less than linear: the deflection grows with the load and carries part of it
    rises = np.diff(tensions) / np.diff([0.0, 10.0, 40.0, 58.0, 100.0])
    assert all(b < a for a, b in pairwise(rises))
    loaded = LoadedLine(reference_line, 40.0, 0.6, WIRE)
    along = [loaded.solve_at(s).horizontal_tension_n for s in (1.0, 50.0, 150.0, mid)]
    assert all(b > a for a, b in pairwise(along))


def test_level_span_is_symmetric_with_the_robot_mid_span() -> None:
    line = single_span(520.0, 0.0)
    loaded = LoadedLine(line, 40.0, 0.6, WIRE)
    mid = line.spans[0].arc_length_m / 2
    state = loaded.solve_at(mid)
    assert state.slope_angle_rad == pytest.approx(0.0, abs=1e-12)
    assert state.front.elevation_m == pytest.approx(state.rear.elevation_m, abs=1e-9)
    assert state.front.slope_after_rad == pytest.approx(-state.rear.slope_before_rad, abs=1e-12)
    assert state.front.slope_before_rad == pytest.approx(-state.rear.slope_after_rad, abs=1e-12)
    # the wire between the wheels is a short catenary of its own, flat at mid-span
    h = state.horizontal_tension_n
    assert state.front.slope_before_rad == pytest.approx(0.3 * WIRE.weight_n_per_m / h, rel=0.01)
    assert state.horizontal_m == pytest.approx(260.0, abs=1e-9)
    offsets = np.array([1.0, 37.0, 150.0, 259.0])
    ahead = loaded.wire_elevations_at(mid, mid + offsets)
    behind = loaded.wire_elevations_at(mid, mid - offsets)
    assert ahead == pytest.approx(behind, abs=1e-9)
    # the robot sits at the lowest point of the loaded wire
    assert np.all(ahead > state.elevation_m)


def test_one_load_or_two() -> None:
    # The same weight on one point instead of two wheels 0.6 m apart: the kink is one of
    # P/H instead of two of P/(2H), so the reference point sits lower by ≈ P·a/(4H) and the
    # tension barely changes; the wheels' own slopes are what one load cannot give. (The flat
    # bottom between two wheels saves ≈ a·θ²/2 of wire, which lowers the whole span by ≈ 0.4 mm:
    # hence 15 %.)
    line = single_span(520.0, 0.0)
    mid = line.spans[0].arc_length_m / 2
    two = LoadedLine(line, 40.0, 0.6, WIRE).solve_at(mid)
    one = LoadedLine(line, 40.0, 0.0, WIRE).solve_at(mid)
    weight = 40.0 * G
    expected = weight * 0.6 / (4 * two.horizontal_tension_n)
    assert two.elevation_m - one.elevation_m == pytest.approx(expected, rel=0.15)
    assert one.horizontal_tension_n == pytest.approx(two.horizontal_tension_n, rel=1e-3)
    assert two.front.contact_slope_rad == pytest.approx(
        weight / (4 * two.horizontal_tension_n), rel=0.02
    )


# --- 3. the independent solution: a discretised chain ---------------------------------------------


def _chain(line: LineSection, i: int, loads_at_position: list[tuple[float, float]]):
    """Span i's chain with loads at (section position [m], load [N]), the node of each load
    (in the order given) and the unloaded chain."""
    span = line.spans[i]
    w, ea = WIRE.weight_n_per_m, WIRE.axial_stiffness_n
    shape, _ = chain_for_span(
        span, w, ea, [(s - span.start_arc_m, p) for s, p in loads_at_position]
    )
    unloaded, _ = chain_for_span(span, w, ea)
    return shape, list(shape.load_nodes), unloaded


CHAIN_SPANS = {
    "level": (520.0, 0.0),
    "inclined": (600.0, -55.0),
    "monotonic": (500.0, 150.0),
}


@pytest.mark.parametrize("name", list(CHAIN_SPANS))
def test_chain_agrees_with_the_loaded_span(name: str) -> None:
    length, rise = CHAIN_SPANS[name]
    line = single_span(length, rise)
    span = line.spans[0]
    if name == "monotonic":
        assert span.vertex_x_m < 0.0  # the wire rises all the way
    elif name == "inclined":
        assert 0.0 < span.vertex_x_m < length
    robot = presets.load("robot", "default")
    loaded = LoadedLine(line, robot.mass_kg, robot.wheelbase_m, WIRE)
    half = 0.5 * robot.wheelbase_m
    weight = robot.mass_kg * G
    total = span.arc_length_m
    for position in (0.1, 3.0, 0.25 * total, 0.5 * total, total - 0.2):
        table = loaded.state_at(position)
        direct = loaded.solve_at(position)
        wheels = [w for w in (table.front, table.rear) if w.span_index is not None]
        chain, nodes, unloaded = _chain(
            line, 0, [(position, 0.0), *((w.position_m, w.load_n) for w in wheels)]
        )
        assert sum(w.load_n for w in wheels) == pytest.approx(
            weight * (1.0 if half < position < total - half else 0.5), rel=1e-12
        )
        slopes = chain.link_slopes_rad()
        stored = (chain.energy_gravity_j + chain.energy_strain_j) - (
            unloaded.energy_gravity_j + unloaded.energy_strain_j
        )
        for state in (table, direct):
            ref = nodes[0]
            assert state.elevation_m == pytest.approx(100.0 + chain.y_m[ref], abs=0.01)
            assert state.horizontal_m == pytest.approx(chain.x_m[ref], abs=0.01)
            on_span = [w for w in (state.front, state.rear) if w.span_index is not None]
            for wheel, k in zip(on_span, nodes[1:], strict=True):
                assert wheel.elevation_m == pytest.approx(100.0 + chain.y_m[k], abs=0.01)
                assert math.degrees(wheel.slope_before_rad) == pytest.approx(
                    math.degrees(slopes[k - 1]), abs=0.05
                )
                assert math.degrees(wheel.slope_after_rad) == pytest.approx(
                    math.degrees(slopes[k]), abs=0.05
                )
            assert state.horizontal_tension_n == pytest.approx(
                float(np.median(chain.horizontal_tension_n)), rel=1e-3
            )
            assert state.wire_energy_j == pytest.approx(stored, abs=0.5)
            assert state.wire_strain_energy_j == pytest.approx(
                chain.energy_strain_j - unloaded.energy_strain_j, abs=0.5
            )


def test_chain_agrees_with_a_robot_straddling_a_tower() -> None:
    line = LineSection.from_towers(
        [
            TowerRecord("A", 0.0, 100.0, REFERENCE_C_M),
            TowerRecord("B", 500.0, 130.0, REFERENCE_C_M),
            TowerRecord("C", 1050.0, 80.0, None),
        ]
    )
    loaded = LoadedLine(line, 58.0, 0.6, WIRE)
    tower = line.tower_arc_positions_m[1]
    for position in (tower - 0.1, tower, tower + 0.2):
        state = loaded.state_at(position)
        assert state.rear.span_index == (0 if position - 0.3 < tower else 1)
        assert state.front.span_index == 1
        for i, span in enumerate(line.spans):
            wheels = [w for w in (state.rear, state.front) if w.span_index == i]
            chain, nodes, _ = _chain(line, i, [(w.position_m, w.load_n) for w in wheels])
            slopes = chain.link_slopes_rad()
            for wheel, k in zip(wheels, nodes, strict=True):
                assert wheel.elevation_m == pytest.approx(
                    span.start_elevation_m + chain.y_m[k], abs=0.01
                )
                if k > 0:
                    assert math.degrees(wheel.slope_before_rad) == pytest.approx(
                        math.degrees(slopes[k - 1]), abs=0.05
                    )
                assert math.degrees(wheel.slope_after_rad) == pytest.approx(
                    math.degrees(slopes[k]), abs=0.05
                )


# --- 4. the unloaded limit ------------------------------------------------------------------------


def test_weightless_robot_reproduces_the_line_section(reference_line: LineSection) -> None:
    loaded = LoadedLine(reference_line, 0.0, 0.6, WIRE)
    positions = np.concatenate(
        [
            np.linspace(0.0, reference_line.total_arc_length_m, 1501),
            np.array(reference_line.tower_arc_positions_m),
            np.array(reference_line.tower_arc_positions_m[1:-1]) - 1e-9,
        ]
    )
    for s in positions:
        got = loaded.geometry_at(float(s))
        want = reference_line.geometry_at(float(s))
        assert got[0] == want[0]
        for a, b in zip(got[1:], want[1:], strict=True):
            assert a == pytest.approx(b, rel=1e-9, abs=1e-12)
        state = loaded.solve_at(float(s))
        assert state.wire_energy_j == pytest.approx(0.0, abs=1e-6)
        assert state.horizontal_tension_n == pytest.approx(
            reference_line.spans[want[0]].catenary_constant_m * WIRE.weight_n_per_m, rel=1e-9
        )
    profile = loaded.profile(positions[:50])
    assert profile.elevation_m == pytest.approx(
        reference_line.profile(positions[:50]).elevation_m, rel=1e-9
    )


def test_the_bending_vanishes_in_proportion_to_the_mass(reference_line: LineSection) -> None:
    s = 300.0
    want = reference_line.geometry_at(s)
    dips = [
        want[1] - LoadedLine(reference_line, m, 0.6, WIRE).solve_at(s).elevation_m
        for m in (1e-4, 1e-3)
    ]
    assert dips[0] > 0.0
    assert dips[1] / dips[0] == pytest.approx(10.0, rel=1e-3)


# --- 5. energy ------------------------------------------------------------------------------------


def _gauss_integral(f, a: float, b: float, n: int = 40) -> float:
    nodes, weights = np.polynomial.legendre.leggauss(n)
    xs = 0.5 * (b - a) * nodes + 0.5 * (a + b)
    return 0.5 * (b - a) * float(np.dot(weights, [f(float(x)) for x in xs]))


def _smooth_stretches(line: LineSection, half: float, a: float, b: float) -> list[float]:
    cuts = {a, b}
    for t in line.tower_arc_positions_m:
        cuts.update(c for c in (t - half, t, t + half) if a < c < b)
    return sorted(cuts)


def test_force_slope_is_the_derivative_of_robot_and_wire_energy(
    reference_line: LineSection, reference_loaded: LoadedLine
) -> None:
    # Π(s) = m·g·y_ledger(s) + Σ P_k·(Δy at wheel k) + wire energy; m·g·sinθ must be dΠ/ds.
    m = reference_loaded.robot_mass_kg
    ledger = reference_line

    def potential(s: float) -> float:
        state = reference_loaded.solve_at(s)
        wheels = 0.0
        for wheel in (state.front, state.rear):
            if wheel.span_index is not None:
                span = ledger.spans[wheel.span_index]
                local = min(max(wheel.position_m - span.start_arc_m, 0.0), span.arc_length_m)
                _, y, _ = catenary.point_at_arc(
                    local, span.start_elevation_m, span.vertex_x_m, span.catenary_constant_m
                )
                wheels += wheel.load_n * (wheel.elevation_m - y)
        return m * G * ledger.geometry_at(s)[1] + wheels + state.wire_energy_j

    for a, b in ((100.0, 200.0), (1.0, 40.0), (700.0, 1100.0), (2400.0, 2700.0)):
        work = (
            m
            * G
            * _gauss_integral(
                lambda s: math.sin(reference_loaded.solve_at(s).slope_angle_rad), a, b
            )
        )
        assert work == pytest.approx(potential(b) - potential(a), abs=1e-3)


def test_energy_released_from_tower_to_tower_is_unchanged(
    reference_line: LineSection, reference_loaded: LoadedLine
) -> None:
    m = reference_loaded.robot_mass_kg
    towers = reference_line.tower_arc_positions_m
    half = 0.5 * reference_loaded.wheelbase_m

    def held(s: float) -> float:
        """What the bent wire holds with the reference point at s: the wheels' lowering times
        their loads plus the wire's own energy change [J]."""
        state = reference_loaded.solve_at(s)
        out = state.wire_energy_j
        for wheel in (state.front, state.rear):
            if wheel.span_index is not None:
                span = reference_line.spans[wheel.span_index]
                local = min(max(wheel.position_m - span.start_arc_m, 0.0), span.arc_length_m)
                _, y, _ = catenary.point_at_arc(
                    local, span.start_elevation_m, span.vertex_x_m, span.catenary_constant_m
                )
                out += wheel.load_n * (wheel.elevation_m - y)
        return out

    for a, b in pairwise(towers):
        # the reference point at a tower is at the attachment, loaded or not
        for t in (a, b):
            assert reference_loaded.geometry_at(t)[1] == pytest.approx(
                reference_line.geometry_at(t)[1], abs=1e-9
            )
        cuts = _smooth_stretches(reference_line, half, a, b)
        work = (
            m
            * G
            * sum(
                _gauss_integral(lambda s: math.sin(reference_loaded.geometry_at(s)[2]), lo, hi)
                for lo, hi in pairwise(cuts)
            )
        )
        unloaded = m * G * (reference_line.geometry_at(b)[1] - reference_line.geometry_at(a)[1])
        # the work differs from m·g·Δh only by what the wire holds with the wheels half a
        # wheelbase either side of the tower (a few J of ≈ 10⁴ J); the table adds < 0.1 J
        assert work == pytest.approx(unloaded + held(b) - held(a), abs=0.1)
        assert abs(held(b) - held(a)) < 3.0
        assert abs(work - unloaded) < 3e-4 * abs(unloaded)


def test_robot_path_dips_mid_span_and_the_wire_energy_is_bounded(
    reference_line: LineSection, reference_loaded: LoadedLine
) -> None:
    weight = reference_loaded.robot_mass_kg * G
    for span in reference_line.spans:
        for fraction in (0.1, 0.25, 0.5, 0.75, 0.9):
            s = span.start_arc_m + fraction * span.arc_length_m
            state = reference_loaded.solve_at(s)
            unloaded = reference_line.geometry_at(s)[1]
            dip = unloaded - state.elevation_m
            assert dip > 0.1  # the robot rides below the unloaded wire
            # the unloaded shape is the wire's own minimum of energy: loading can only add
            assert state.wire_energy_j > 0.0
            assert state.wire_strain_energy_j > 0.0
            # and robot + wire sit no higher than the robot on the unloaded wire would
            effective = state.elevation_m + state.wire_energy_j / weight
            assert state.elevation_m < effective < unloaded + 1e-4


def test_force_slope_is_the_traction_on_the_contact_tangents(reference_loaded: LoadedLine) -> None:
    # statics of the wheels: each holds P·sin(contact slope); the energy derivative agrees to
    # O(kink²) and O(ΔT/EA)
    for s in np.linspace(0.5, reference_loaded.total_arc_length_m - 0.5, 37):
        state = reference_loaded.solve_at(float(s))
        if state.front.span_index is None or state.rear.span_index is None:
            continue
        if state.front.span_index != state.rear.span_index:
            continue  # across a tower the point robot's ledger slope is the baseline
        weight = state.front.load_n + state.rear.load_n
        traction = sum(w.load_n * math.sin(w.contact_slope_rad) for w in (state.front, state.rear))
        assert math.asin(traction / weight) == pytest.approx(state.slope_angle_rad, abs=1e-4)
        assert state.body_pitch_rad == pytest.approx(state.slope_angle_rad, abs=2e-4)


# --- 6. the table ---------------------------------------------------------------------------------


def test_table_errors_are_measured_and_within_tolerance(reference_loaded: LoadedLine) -> None:
    for name, error in reference_loaded.table_errors.items():
        assert 0.0 < error <= TABLE_TOLERANCES[name.rsplit("_", 1)[1]], name


def test_table_against_direct_solves_between_knots(reference_loaded: LoadedLine) -> None:
    rng = np.random.default_rng(3)
    _compare_table(reference_loaded, rng.uniform(0.0, reference_loaded.total_arc_length_m, 60))


def _compare_table(loaded: LoadedLine, positions) -> None:
    # the promise: the table is within 2x its midpoint tolerance anywhere (1e-4 m, 1e-5 rad at
    # midpoints), far inside 1 mm and 0.01°
    tol_m, tol_rad = 2 * TABLE_TOLERANCES["m"], 2 * TABLE_TOLERANCES["rad"]
    for s in positions:
        s = float(s)
        table, direct = loaded.state_at(s), loaded.solve_at(s)
        fast = loaded.geometry_at(s)
        assert fast == (
            table.span_index,
            pytest.approx(table.elevation_m, abs=1e-9),
            pytest.approx(table.slope_angle_rad, abs=1e-12),
            pytest.approx(table.horizontal_m, abs=1e-9),
        )
        assert table.elevation_m == pytest.approx(direct.elevation_m, abs=tol_m)
        assert table.horizontal_m == pytest.approx(direct.horizontal_m, abs=tol_m)
        assert table.slope_angle_rad == pytest.approx(direct.slope_angle_rad, abs=tol_rad)
        assert table.horizontal_tension_n == pytest.approx(direct.horizontal_tension_n, abs=1.0)
        assert table.wire_energy_j == pytest.approx(direct.wire_energy_j, abs=1.0)
        for a, b in ((table.front, direct.front), (table.rear, direct.rear)):
            assert a.span_index == b.span_index
            assert a.elevation_m == pytest.approx(b.elevation_m, abs=tol_m)
            assert a.slope_before_rad == pytest.approx(b.slope_before_rad, abs=tol_rad)
            assert a.slope_after_rad == pytest.approx(b.slope_after_rad, abs=tol_rad)
        front, rear = loaded.wheel_slopes_at(s)
        assert front == pytest.approx(table.front.contact_slope_rad, abs=1e-12)
        assert rear == pytest.approx(table.rear.contact_slope_rad, abs=1e-12)
        assert loaded.horizontal_tension_at(s) == pytest.approx(
            table.horizontal_tension_n, abs=1e-9
        )


@given(
    lines(min_spans=1, max_spans=3),
    st.floats(gen.ROBOT_MASS_RANGE_KG[0], gen.ROBOT_MASS_RANGE_KG[1]),
    st.floats(0.3, 1.0),
    st.floats(0.0, 1.0),
)
def test_property_generated_lines_solve_and_tabulate(spans, mass, wheelbase, where) -> None:
    line = gen.line_from_spans(spans)
    loaded = LoadedLine(line, mass, wheelbase, WIRE)
    for name, error in loaded.table_errors.items():
        assert error <= TABLE_TOLERANCES[name.rsplit("_", 1)[1]], name
    total = line.total_arc_length_m
    towers = line.tower_arc_positions_m
    _compare_table(
        loaded,
        [
            where * total,
            towers[-1] - 0.5 * wheelbase * where,
            min(towers[len(towers) // 2] + 0.4 * wheelbase * where, total),
        ],
    )
    # towers stay put and the robot always rides at or below the unloaded wire
    for t in towers:
        assert loaded.geometry_at(t)[1] == pytest.approx(line.geometry_at(t)[1], abs=1e-9)
    s = where * total
    assert loaded.geometry_at(s)[1] <= line.geometry_at(s)[1] + 1e-9


def test_regression_short_taut_span_with_a_heavy_wheel_at_the_tower() -> None:
    # Found by the property test (fuzz profile): from the unloaded solution, Newton in (H, V_A)
    # stepped to a negative H and never came back; the solve now runs in (ln H, V_A), starts
    # from the lever rule and falls back to a taut-string start.
    spans = [gen.SpanDraw(103.0, -9.65625, 800.0)]
    line = gen.line_from_spans(spans)
    model = _span_models(line)[0]
    loads = [PointLoad(0.49983567703650966, 318.716125)]
    from_unloaded = elastic.solve_span(model.elastic, loads, model.unloaded)
    from_nothing = elastic.solve_span(model.elastic, loads)
    assert from_unloaded.horizontal_tension_n == pytest.approx(
        from_nothing.horizontal_tension_n, rel=1e-12
    )
    assert from_unloaded.horizontal_tension_n > model.unloaded.horizontal_tension_n
    loaded = LoadedLine(line, 65.0, 1.0, WIRE)
    _compare_table(loaded, [0.0, 0.2, 0.5, 0.7, 50.0, line.total_arc_length_m - 0.3])


# --- input errors ---------------------------------------------------------------------------------


def test_inputs_are_checked(reference_line: LineSection, reference_loaded: LoadedLine) -> None:
    with pytest.raises(ValueError, match="robot_mass_kg"):
        LoadedLine(reference_line, -1.0, 0.6, WIRE)
    with pytest.raises(ValueError, match="wheelbase_m"):
        LoadedLine(reference_line, 40.0, 500.0, WIRE)
    with pytest.raises(ValueError, match="front_load_fraction"):
        LoadedLine(reference_line, 40.0, 0.6, WIRE, front_load_fraction=1.5)
    for bad in (-0.1, reference_line.total_arc_length_m + 0.1, math.nan):
        with pytest.raises(ValueError, match="outside the section"):
            reference_loaded.geometry_at(bad)
    with pytest.raises(ValueError, match="loads must be sorted"):
        elastic.solve_span(_level_span_model()[0], [PointLoad(10.0, 1.0), PointLoad(5.0, 1.0)])
