"""The generator of random lines and robots: inside its stated ranges, and what it writes is a
ledger the reader takes back exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from strategies import lines, robot_draws

from linewalk.core.line import generate as gen
from linewalk.core.line.ledger import parse_ledger
from linewalk.core.mission import generated_mission
from linewalk.core.params import presets


def test_random_spans_are_inside_every_range():
    rng = np.random.default_rng(7)
    spans = [gen.random_span(rng) for _ in range(400)]
    assert all(not s.problems() for s in spans)
    slopes = [max(abs(a) for a in s.tower_slopes_deg()) for s in spans]
    assert max(slopes) <= gen.MAX_TOWER_SLOPE_DEG
    assert max(slopes) > 25.0  # the ranges reach steep spans, not only gentle ones
    lengths = [s.length_m for s in spans]
    assert min(lengths) < 200.0 and max(lengths) > 1100.0
    n = [len(gen.random_spans(rng)) for _ in range(200)]
    assert min(n) >= gen.SPAN_COUNT_RANGE[0] and max(n) <= gen.SPAN_COUNT_RANGE[1]


def test_tower_slopes_match_the_catenary_by_hand():
    # a level span: symmetric, slope at A is −atan(sinh(L/(2c)))
    span = gen.SpanDraw(600.0, 0.0, 2000.0)
    a, b = span.tower_slopes_deg()
    expected = math.degrees(math.atan(math.sinh(300.0 / 2000.0)))
    assert a == pytest.approx(-expected, rel=1e-12) and b == pytest.approx(expected, rel=1e-12)
    assert gen.SpanDraw(600.0, 300.0, 2000.0).problems()  # 50 % of the span: outside
    assert gen.SpanDraw(50.0, 0.0, 2000.0).problems()


@settings(max_examples=60, deadline=None)
@given(lines())
def test_ledger_text_round_trips_exactly(spans):
    towers = gen.towers_from_spans(spans)
    line = parse_ledger(gen.ledger_text(towers, "round trip\nsecond comment line"), "<generated>")
    direct = gen.line_from_spans(spans)
    assert len(line.spans) == len(spans)
    assert line.tower_ids == direct.tower_ids
    for got, want in zip(line.spans, direct.spans, strict=True):
        assert got.horizontal_length_m == pytest.approx(want.horizontal_length_m, rel=1e-12)
        assert got.end_elevation_m == pytest.approx(want.end_elevation_m, rel=1e-12, abs=1e-9)
        assert got.catenary_constant_m == want.catenary_constant_m
    # the wire's slope at every tower within the stated bound
    for s in direct.spans:
        for x in (0.0, s.horizontal_length_m):
            slope = math.degrees(math.atan(math.sinh((x - s.vertex_x_m) / s.catenary_constant_m)))
            assert abs(slope) <= gen.MAX_TOWER_SLOPE_DEG + 1e-6


@settings(max_examples=60, deadline=None)
@given(robot_draws())
def test_robot_variants_validate_and_keep_their_speeds_ordered(draws):
    base = presets.load("robot", "default")
    robot = gen.robot_variant(base, **draws)
    assert robot.mass_kg == draws["mass_kg"]
    assert robot.descent_speed_m_per_s <= robot.max_speed_m_per_s
    assert robot.servo_speed_m_per_s <= robot.max_speed_m_per_s
    assert robot.brake_chopper.resistance_ohm == draws["brake_resistance_ohm"]
    b = robot.battery
    assert b.min_state_of_charge <= b.initial_state_of_charge <= b.max_state_of_charge


def test_a_case_with_weather_is_written_as_a_mission_that_loads_with_it(tmp_path):
    """What the fuzz keeps of a failing case in wind and sun runs again as it ran."""
    from linewalk.core.mission import load_mission

    spans, robot, ambient = gen.random_case(7, max_spans=3)
    weather = gen.random_weather(np.random.default_rng(7), ambient)
    assert gen.WEATHER_WIND_RANGE_M_PER_S[0] <= weather["wind_speed_m_per_s"] <= 10.0
    assert 0.0 <= weather["irradiance_w_per_m2"] <= gen.WEATHER_IRRADIANCE_RANGE_W_PER_M2[1]
    direct = generated_mission(spans, robot, ambient, "paper", "case", weather=weather)
    path = gen.write_case(tmp_path, "case", spans, robot, ambient, "paper", "note", weather)
    loaded = load_mission(path)
    assert loaded.weather is not None and direct.weather is not None
    for name, value in weather.items():
        assert getattr(loaded.config.weather, name) == value  # repr round-trips a float
    t = 600.0
    a, b = loaded.motor_air().at(t), direct.motor_air().at(t)
    assert (a.wind_speed_m_per_s, a.irradiance_w_per_m2) == (
        b.wind_speed_m_per_s,
        b.irradiance_w_per_m2,
    )
