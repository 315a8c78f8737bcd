"""Tests for linewalk.core.line, in layers: hand-computed values, invariants, an independent solver
(scipy quad / brentq / finite differences), the section, and every ledger error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from linewalk.core.line import (
    LedgerError,
    LineSection,
    TowerRecord,
    catenary,
    load_ledger,
    parse_ledger,
)
from linewalk.core.units import GRAVITY_M_PER_S2

DATA = Path(__file__).parents[1] / "data"

# (L [m], h_A [m], h_B [m], c [m]): level, inclined with inner vertex, monotonic up (x_0 < 0),
# monotonic down (x_0 > L), a slack span and a tight one.
SPANS = [
    (400.0, 50.0, 50.0, 2830.0),
    (420.0, 112.0, 92.0, 2829.6),
    (500.0, 0.0, 150.0, 2830.0),
    (500.0, 150.0, 0.0, 2830.0),
    (300.0, 10.0, 40.0, 150.0),
    (550.0, -5.0, 20.0, 4310.0),
]


def vertex(span: tuple[float, float, float, float]) -> float:
    length, h_a, h_b, c = span
    return catenary.span_vertex_x_m(length, h_a, h_b, c)


# --- hand-computed values ------------------------------------------------------------------------


def test_level_span_400m_end_slopes_match_parameters_md() -> None:
    x0 = vertex(SPANS[0])
    assert x0 == pytest.approx(200.0, abs=1e-9)
    expected_rad = math.atan(math.sinh(200.0 / 2830.0))
    assert catenary.slope_angle_rad(400.0, x0, 2830.0) == pytest.approx(expected_rad, rel=1e-12)
    assert catenary.slope_angle_rad(0.0, x0, 2830.0) == pytest.approx(-expected_rad, rel=1e-12)
    # Exact: 4.0458°. parameters.md prints "±4.1°" (4.05 rounded up): allow its rounding.
    assert math.degrees(expected_rad) == pytest.approx(4.1, abs=0.06)


def test_steep_500m_span_slopes_match_parameters_md() -> None:
    # c = 2830 m (7/3.66 wire) gives 11.774° and 21.461°: the printed 11.8° / 21.5° to 0.05°.
    span = (500.0, 0.0, 150.0, 2830.0)
    x0 = vertex(span)
    assert x0 < 0.0  # uphill all the way
    start = math.degrees(catenary.slope_angle_rad(0.0, x0, 2830.0))
    end = math.degrees(catenary.slope_angle_rad(500.0, x0, 2830.0))
    assert start == pytest.approx(11.8, abs=0.05)
    assert end == pytest.approx(21.5, abs=0.05)


def test_catenary_constant_from_tension_matches_parameters_table() -> None:
    g = GRAVITY_M_PER_S2
    assert catenary.catenary_constant_from_mass_m(1627 * g, 0.575) == pytest.approx(2830, abs=1)
    # 2668.2 m; the table rounds to 10 m.
    assert catenary.catenary_constant_from_mass_m(1142 * g, 0.428) == pytest.approx(2670, abs=5)
    assert catenary.catenary_constant_from_mass_m(14550, 0.344) == pytest.approx(4310, abs=5)
    assert catenary.catenary_constant_from_weight_m(14550, 0.344 * g) == pytest.approx(
        catenary.catenary_constant_from_mass_m(14550, 0.344), rel=1e-15
    )


# --- invariants and an independent solver --------------------------------------------------------


@pytest.mark.parametrize("span", SPANS)
def test_endpoints_and_vertex(span: tuple[float, float, float, float]) -> None:
    length, h_a, h_b, c = span
    x0 = vertex(span)
    assert catenary.elevation_m(0.0, h_a, x0, c) == pytest.approx(h_a, abs=1e-9)
    assert catenary.elevation_m(length, h_a, x0, c) == pytest.approx(h_b, abs=1e-9)

    # Independent: x_0 solved numerically from y(L) - y(0) = h_B - h_A with the textbook form.
    def rise(x0_try: float) -> float:
        return c * (math.cosh((length - x0_try) / c) - math.cosh(-x0_try / c)) - (h_b - h_a)

    assert x0 == pytest.approx(brentq(rise, -20 * length, 20 * length, xtol=1e-12), abs=1e-8)
    y0 = catenary.vertex_elevation_m(h_a, x0, c)
    assert catenary.elevation_m(x0, h_a, x0, c) == pytest.approx(y0, abs=1e-9)
    assert catenary.slope_dy_dx(x0, x0, c) == 0.0
    if 0.0 <= x0 <= length:
        xs = np.linspace(0.0, length, 2001)
        assert catenary.elevations_m(xs, h_a, x0, c).min() >= y0 - 1e-9


@pytest.mark.parametrize("span", SPANS)
def test_arc_length_against_quad(span: tuple[float, float, float, float]) -> None:
    length, h_a, h_b, c = span
    x0 = vertex(span)
    for x in (0.37 * length, length):
        reference, _ = quad(
            lambda u: math.sqrt(1.0 + math.sinh((u - x0) / c) ** 2),
            0.0,
            x,
            epsabs=0.0,
            epsrel=1e-13,
        )
        assert catenary.arc_length_m(x, x0, c) == pytest.approx(reference, rel=1e-10)
    assert catenary.arc_length_m(length, x0, c) > math.hypot(length, h_b - h_a)  # chord is shorter


@pytest.mark.parametrize("span", SPANS)
def test_slope_against_finite_difference(span: tuple[float, float, float, float]) -> None:
    length, h_a, _, c = span
    x0 = vertex(span)
    h = 1e-3
    for x in np.linspace(0.0, length, 7):
        fd = (catenary.elevation_m(x + h, h_a, x0, c) - catenary.elevation_m(x - h, h_a, x0, c)) / (
            2 * h
        )
        assert catenary.slope_dy_dx(x, x0, c) == pytest.approx(fd, abs=1e-8)


@pytest.mark.parametrize("span", SPANS)
def test_inverse_round_trip_and_fast_path(span: tuple[float, float, float, float]) -> None:
    length, h_a, _, c = span
    x0 = vertex(span)
    for x in np.linspace(0.0, length, 11):
        s = catenary.arc_length_m(x, x0, c)
        assert catenary.horizontal_at_arc_m(s, x0, c) == pytest.approx(x, abs=1e-9)
        px, py, pa = catenary.point_at_arc(s, h_a, x0, c)
        assert px == pytest.approx(x, abs=1e-9)
        assert py == pytest.approx(catenary.elevation_m(x, h_a, x0, c), abs=1e-9)
        assert pa == pytest.approx(catenary.slope_angle_rad(x, x0, c), abs=1e-12)
    xs = np.linspace(0.0, length, 11)
    arcs = catenary.arc_lengths_m(xs, x0, c)
    assert catenary.horizontals_at_arc_m(arcs, x0, c) == pytest.approx(xs, abs=1e-9)
    assert arcs == pytest.approx([catenary.arc_length_m(x, x0, c) for x in xs], rel=1e-14)


def test_monotonic_spans_both_signs() -> None:
    up = (500.0, 0.0, 150.0, 2830.0)
    down = (500.0, 150.0, 0.0, 2830.0)
    x_up, x_down = vertex(up), vertex(down)
    assert x_up < 0.0 and x_down > 500.0
    total = catenary.arc_length_m(500.0, x_up, 2830.0)
    assert catenary.downhill_uphill_arc_m(500.0, x_up, 2830.0) == (0.0, total)
    downhill, uphill = catenary.downhill_uphill_arc_m(500.0, x_down, 2830.0)
    assert downhill == pytest.approx(total, rel=1e-14) and uphill == pytest.approx(0.0, abs=1e-9)
    assert catenary.slope_angle_rad(0.0, x_down, 2830.0) < 0.0
    assert catenary.slope_angle_rad(500.0, x_down, 2830.0) < 0.0
    # Mirror symmetry: the downhill span is the uphill one travelled backwards.
    assert catenary.slope_angle_rad(500.0, x_down, 2830.0) == pytest.approx(
        -catenary.slope_angle_rad(0.0, x_up, 2830.0), rel=1e-12
    )


# --- section --------------------------------------------------------------------------------------


@pytest.fixture
def section() -> LineSection:
    return load_ledger(DATA / "ledger_114_119.csv")


def test_section_from_fixture_has_paper_shape(section: LineSection) -> None:
    assert section.tower_ids == ("114", "115", "116", "117", "118", "119")
    heights = [abs(s.end_elevation_m - s.start_elevation_m) for s in section.spans]
    assert heights.index(max(heights)) == 1  # #115-#116
    for i in range(5):
        down, up = section.downhill_arc_m(i), section.uphill_arc_m(i)
        assert down > 0.0 and up > 0.0  # falls first, then rises
        assert (down > up) == (i < 3)
        assert down + up == pytest.approx(section.spans[i].arc_length_m, rel=1e-14)
    assert section.spans[0].catenary_constant_m == pytest.approx(15955.4 / (0.575 * 9.80665))


def test_section_lengths_and_tower_positions(section: LineSection) -> None:
    arcs = [s.arc_length_m for s in section.spans]
    assert section.total_arc_length_m == pytest.approx(sum(arcs), rel=1e-15)
    assert section.tower_arc_positions_m == pytest.approx(np.concatenate([[0.0], np.cumsum(arcs)]))
    assert [s.start_horizontal_m for s in section.spans] == [0.0, 380.0, 800.0, 1200.0, 1560.0]


def test_section_continuity_at_towers(section: LineSection) -> None:
    elevations = [120.0, 112.0, 92.0, 85.0, 95.0, 104.0]
    chainages = [0.0, 380.0, 800.0, 1200.0, 1560.0, 1970.0]
    for k, pos in enumerate(section.tower_arc_positions_m):
        _, y, _, x = section.geometry_at(pos)
        assert y == pytest.approx(elevations[k], abs=1e-9)
        assert x == pytest.approx(chainages[k], abs=1e-9)
        if 0 < k < 5:  # just before the tower, on the previous span
            i, y_left, _, _ = section.geometry_at(pos - 1e-6)
            assert i == k - 1 and y_left == pytest.approx(elevations[k], abs=1e-6)


def test_geometry_at_agrees_with_profile(section: LineSection) -> None:
    positions = np.linspace(0.0, section.total_arc_length_m, 997)
    prof = section.profile(positions)
    for j, pos in enumerate(positions):
        i, y, angle, x = section.geometry_at(float(pos))
        assert i == prof.span_index[j]
        assert y == pytest.approx(prof.elevation_m[j], abs=1e-9)
        assert angle == pytest.approx(prof.slope_angle_rad[j], abs=1e-12)
        assert x == pytest.approx(prof.horizontal_m[j], abs=1e-9)
    # Geometry invariant: within a span, arc increments are the chord lengths to O(ds^3)
    # (a chord across a tower cuts the kink and is shorter).
    same = np.diff(prof.span_index) == 0
    assert same.sum() == len(positions) - 1 - 4
    ds = np.hypot(np.diff(prof.horizontal_m), np.diff(prof.elevation_m))[same]
    assert ds == pytest.approx(np.diff(positions)[same], rel=1e-6)


@pytest.mark.parametrize("bad", [-0.5, 1e6, math.nan])
def test_position_out_of_range(section: LineSection, bad: float) -> None:
    with pytest.raises(ValueError, match=r"position_m = .* m lies outside the section \[0, "):
        section.geometry_at(bad)
    with pytest.raises(ValueError, match=repr(bad)):
        section.profile(np.array([0.0, bad]))


def test_from_towers_rejects_bad_records() -> None:
    a, b = TowerRecord("A", 0.0, 10.0, 2830.0), TowerRecord("B", 400.0, 12.0)
    assert LineSection.from_towers([a, b]).tower_ids == ("A", "B")
    with pytest.raises(ValueError, match="at least 2 towers"):
        LineSection.from_towers([a])
    with pytest.raises(ValueError, match="duplicate tower_id 'A'"):
        LineSection.from_towers([a, TowerRecord("A", 400.0, 12.0)])
    with pytest.raises(ValueError, match=r"chainage_m = 0.0 \[m\]"):
        LineSection.from_towers([a, TowerRecord("B", 0.0, 12.0)])
    with pytest.raises(ValueError, match=r"catenary_constant_m = None \[m\]"):
        LineSection.from_towers([TowerRecord("A", 0.0, 10.0), b])


# --- ledger ---------------------------------------------------------------------------------------

HEADER = "tower_id,chainage_m,attachment_elevation_m,catenary_constant_m\n"
GOOD = HEADER + "A,0,100,2830\nB,400,95,2830\nC,800,98,\n"


def test_ledger_variants_agree(tmp_path: Path) -> None:
    reference = parse_ledger(GOOD, "good.csv")
    by_length = parse_ledger(
        "# source: test\ntower_id, span_length_m ,attachment_elevation_m,"
        "catenary_constant_m\n\nA,400,100,2830\n# comment\nB, 400 ,95,2830\n"
        "C,,98,\n"
    )
    both = parse_ledger(
        "tower_id,chainage_m,span_length_m,attachment_elevation_m,"
        "catenary_constant_m\nA,0,400,100,2830\nB,400,400,95,2830\nC,800,,98,\n"
    )
    w = 0.575 * GRAVITY_M_PER_S2
    tension = parse_ledger(
        f"tower_id,chainage_m,attachment_elevation_m,horizontal_tension_n,"
        f"wire_weight_n_per_m\nA,0,100,{2830 * w!r},{w!r}\n"
        f"B,400,95,{2830 * w!r},{w!r}\nC,800,98,,\n"
    )
    path = tmp_path / "bom.csv"
    path.write_text("\ufeff" + GOOD, encoding="utf-8")
    for other in (by_length, both, tension, load_ledger(path)):
        assert other.tower_ids == reference.tower_ids
        for s, r in zip(other.spans, reference.spans, strict=True):
            assert s.arc_length_m == pytest.approx(r.arc_length_m, rel=1e-13)
            assert s.start_horizontal_m == r.start_horizontal_m


def body(*rows: str, header: str = HEADER) -> str:
    return header + "".join(r + "\n" for r in rows)


LEDGER_ERRORS = {
    "missing required": (
        "tower_id,chainage_m,catenary_constant_m\nA,0,2830\nB,400,\n",
        ["missing required column(s): attachment_elevation_m", "columns found: 'tower_id'"],
    ),
    "neither chainage nor span": (
        "tower_id,attachment_elevation_m,catenary_constant_m\nA,0,2830\nB,400,\n",
        ["chainage_m or span_length_m"],
    ),
    "no span columns": (
        "tower_id,chainage_m,attachment_elevation_m\nA,0,1\nB,400,2\n",
        ["catenary_constant_m or horizontal_tension_n", "wire_weight_n_per_m or wire_mass"],
    ),
    "tension without weight": (
        "tower_id,chainage_m,attachment_elevation_m,horizontal_tension_n\nA,0,1,1e4\nB,400,2,\n",
        ["missing required column(s): wire_weight_n_per_m or wire_mass_kg_per_m"],
    ),
    "weight and mass": (
        (
            "tower_id,chainage_m,attachment_elevation_m,horizontal_tension_n,wire_weight_n_per_m,"
            "wire_mass_kg_per_m\nA,0,1,1e4,5,0.5\nB,400,2,,,\n"
        ),
        ["not both"],
    ),
    "constant and tension": (
        (
            "tower_id,chainage_m,attachment_elevation_m,catenary_constant_m,horizontal_tension_n\n"
            "A,0,1,2830,1e4\nB,400,2,,\n"
        ),
        ["not both", "'horizontal_tension_n'"],
    ),
    "unknown column": (
        "tower_id,chainage_m,attachment_elevation_m,catenary_constant\nA,0,1,2830\nB,400,2,\n",
        ["unknown column 'catenary_constant'", "did you mean 'catenary_constant_m'"],
    ),
    "duplicate column": (
        body(header="tower_id,chainage_m,chainage_m,attachment_elevation_m,catenary_constant_m\n"),
        ["duplicate column(s) 'chainage_m'"],
    ),
    "duplicate tower": (
        body("A,0,100,2830", "A,400,95,"),
        ["line 3", "'tower_id' = 'A' [-]", "already used on line 2"],
    ),
    "empty tower id": (body("A,0,100,2830", ",400,95,"), ["line 3", "'tower_id' = '' [-]"]),
    "empty value": (
        body("A,0,100,2830", "B,,95,2830", "C,800,98,"),
        ["line 3", "tower 'B'", "'chainage_m' = '' [m]", "empty cell"],
    ),
    "non-numeric": (
        body("A,0,abc,2830", "B,400,95,"),
        ["line 2", "'attachment_elevation_m' = 'abc' [m]", "finite number"],
    ),
    "nan": (body("A,0,100,nan", "B,400,95,"), ["'catenary_constant_m' = 'nan' [m]"]),
    "inf": (body("A,0,100,2830", "B,inf,95,"), ["'chainage_m' = 'inf' [m]"]),
    "non-monotonic chainage": (
        body("A,0,100,2830", "B,400,95,2830", "C,400,98,"),
        ["line 4", "'chainage_m' = '400' [m]", "more than 400.0 m", "tower 'B'"],
    ),
    "zero span length": (
        body(
            "A,0,100,2830",
            "B,,95,",
            header="tower_id,span_length_m,attachment_elevation_m,catenary_constant_m\n",
        ),
        ["'span_length_m' = '0' [m]", "positive number"],
    ),
    "negative span length": (
        body(
            "A,-5,100,2830",
            "B,,95,",
            header="tower_id,span_length_m,attachment_elevation_m,catenary_constant_m\n",
        ),
        ["'span_length_m' = '-5' [m]", "positive number"],
    ),
    "non-positive constant": (
        body("A,0,100,-2830", "B,400,95,"),
        ["'catenary_constant_m' = '-2830' [m]", "positive number"],
    ),
    "non-positive tension": (
        (
            "tower_id,chainage_m,attachment_elevation_m,horizontal_tension_n,wire_mass_kg_per_m\n"
            "A,0,1,0,0.5\nB,400,2,,\n"
        ),
        ["'horizontal_tension_n' = '0' [N]", "positive"],
    ),
    "non-positive weight": (
        (
            "tower_id,chainage_m,attachment_elevation_m,horizontal_tension_n,wire_weight_n_per_m\n"
            "A,0,1,1e4,-5\nB,400,2,,\n"
        ),
        ["'wire_weight_n_per_m' = '-5' [N/m]", "positive"],
    ),
    "non-positive mass": (
        (
            "tower_id,chainage_m,attachment_elevation_m,horizontal_tension_n,wire_mass_kg_per_m\n"
            "A,0,1,1e4,0\nB,400,2,,\n"
        ),
        ["'wire_mass_kg_per_m' = '0' [kg/m]", "positive"],
    ),
    "inconsistent chainage and span length": (
        (
            "tower_id,chainage_m,span_length_m,attachment_elevation_m,catenary_constant_m\n"
            "A,0,390,100,2830\nB,400,,95,\n"
        ),
        ["line 2", "'span_length_m' = '390' [m]", "400.0 m", "tower 'B'"],
    ),
    "fewer than 2 towers": (body("A,0,100,"), ["found 1 tower row(s)", "at least 2"]),
    "missing span data": (
        body("A,0,100,2830", "B,400,95,", "C,800,98,"),
        ["line 3", "tower 'B'", "'catenary_constant_m' = '' [m]", "empty"],
    ),
    "span data on last row": (
        body("A,0,100,2830", "B,400,95,2830"),
        ["line 3", "'catenary_constant_m' = '2830' [m]", "starts no span"],
    ),
    "span length on last row": (
        body(
            "A,400,100,2830",
            "B,400,95,",
            header="tower_id,span_length_m,attachment_elevation_m,catenary_constant_m\n",
        ),
        ["'span_length_m' = '400' [m]", "starts no span"],
    ),
    "wrong cell count": (body("A,0,100,2830,7", "B,400,95,"), ["line 2", "expected 4 cells"]),
    "only comments": ("# nothing here\n\n", ["no header line"]),
}


@pytest.mark.parametrize("case", LEDGER_ERRORS)
def test_ledger_errors(case: str) -> None:
    text, needles = LEDGER_ERRORS[case]
    with pytest.raises(LedgerError) as info:
        parse_ledger(text, "towers.csv")
    message = str(info.value)
    assert message.startswith("towers.csv: ")
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    assert isinstance(info.value, ValueError)


def test_load_ledger_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(body("A,0,100,2830", "B,x,95,"))
    with pytest.raises(LedgerError, match=r"bad\.csv: line 3 \(tower 'B'\): column 'chainage_m'"):
        load_ledger(path)


# --- a span no real line has ---------------------------------------------------------------------

TENSION = "tower_id,span_length_m,attachment_elevation_m,horizontal_tension_n,wire_mass_kg_per_m\n"


@pytest.mark.parametrize(
    ("text", "named"),
    [
        # c = 1 m on a 520 m span once overflowed the envelope's linspace
        (
            HEADER.replace("chainage_m", "span_length_m") + "114,520,250,1\n115,,215,\n",
            "span '114'-'115': the wire hangs 90.0° at a tower with catenary_constant_m = 1.0 m"
            " over a span of 520 m rising -35 m; expected at most 60°",
        ),
        # c = 20 m: an 8,848 km wire, 89 s and 756 MB before
        (
            HEADER.replace("chainage_m", "span_length_m") + "114,520,250,20\n115,,215,\n",
            "catenary_constant_m = 20.0 m over a span of 520 m",
        ),
        # H = 1 N: c = 0.24 m, an OverflowError in the catenary before
        (TENSION + "114,520,250,1,0.428\n115,,215,,\n", "expected at most 60°"),
        # a 1,000 m drop over 100 m, even with a real wire's c
        (TENSION + "114,100,1000,11199.2,0.428\n115,,0,,\n", "hangs 84.4° at a tower"),
        (
            TENSION + "114,1e7,250,11199.2,0.428\n115,,215,,\n",
            "span '114'-'115': span length 10000000.0 m; expected 10-6000 m",
        ),
        (TENSION + "114,0.001,250,11199.2,0.428\n115,,215,,\n", "span length 0.001 m"),
        (
            TENSION + "114,520,1e300,11199.2,0.428\n115,,215,,\n",
            "tower '114': attachment_elevation_m = 1e+300 m; expected within ±10000 m",
        ),
    ],
    ids=["c-1m", "c-20m", "tension-1N", "drop", "span-1e7", "span-1mm", "elevation-1e300"],
)
def test_a_span_no_real_line_has_is_a_ledger_error(text: str, named: str) -> None:
    """Length 10-6000 m, elevations within ±10 km and the wire at most 60° at its towers: a
    ledger beyond is refused at once, naming the towers, the value and the bound (not an
    OverflowError, a multi-GB envelope or a minute-long run on an absurd wire)."""
    with pytest.raises(LedgerError) as info:
        parse_ledger(text, "towers.csv")
    assert str(info.value).startswith("towers.csv: ")
    assert named in str(info.value)


def test_the_longest_plausible_spans_load() -> None:
    """A 5 km span on a real ground wire (c ≈ 2,670 m: 47° at the towers) is a line."""
    line = parse_ledger(TENSION + "A,5000,100,11199.2,0.428\nB,,100,,\n", "long.csv")
    assert line.total_arc_length_m > 5000.0
    assert parse_ledger(TENSION + "A,10,100,11199.2,0.428\nB,,101,,\n", "short.csv")
