"""Safe on any line (issue 9), as properties over generated cases: for every strategy on every
generated (line, robot, ambient), the invariants of :mod:`linewalk.running.planning.verify` hold — speed
within 1.05 × the robot's maximum, no winding, housing or encoder limit exceeded, the energy
audit closed within 0.5 % of the energy exchanged, no empty battery, and the check before
departure agrees with the run.

`make test` runs a fixed, fast hypothesis profile (short lines); `make fuzz` a long random one
and ``benchmarks/safety_fuzz.py`` (500 cases of up to 30 spans). A failing case is shrunk by
hypothesis; with ``LINEWALK_FUZZ_KEEP=DIR`` it is written there as a mission that
``linewalk simulate`` runs again — copied into tests/data/regressions it becomes a
regression case (below)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import ambients, lines, robot_draws

from linewalk.core.line import generate as gen
from linewalk.core.mission import generated_mission, load_mission
from linewalk.core.params import presets
from linewalk.core.params.mission import STRATEGIES
from linewalk.running.planning.check import check_mission
from linewalk.running.planning.verify import violations
from linewalk.running.sim.simulator import simulate

REGRESSIONS = Path(__file__).parents[1] / "data" / "regressions"
BASE = presets.load("robot", "default")


def _verify(mission, strategy: str) -> list:
    result = simulate(mission, strategy)
    check = check_mission(mission, strategy=strategy, run=result)
    return violations(mission, result, check)


def _assert_safe(mission, strategy: str, spans, ambient: float, weather=None) -> None:
    """No invariant broken; a failing case is first written to ``LINEWALK_FUZZ_KEEP``."""
    found = _verify(mission, strategy)
    if found and os.environ.get("LINEWALK_FUZZ_KEEP"):
        label = "hypothesis" if weather is None else "hypothesis-weather"
        gen.write_case(
            os.environ["LINEWALK_FUZZ_KEEP"],
            f"{label}-{abs(hash(str(spans))) % 10**8}",
            spans,
            mission.robot,
            ambient,
            strategy,
            f"{label}: " + "; ".join(f"{v.invariant}: {v.detail}" for v in found)[:300],
            weather=weather,
        )
    assert not found, "\n".join(f"{v.invariant}: {v.detail}" for v in found)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", STRATEGIES)
@given(spans=lines(2, 4), robot=robot_draws(), ambient=ambients)
def test_every_strategy_is_safe_on_generated_lines(strategy, spans, robot, ambient):
    mission = generated_mission(spans, gen.robot_variant(BASE, **robot), ambient, strategy)
    _assert_safe(mission, strategy, spans, ambient)


@st.composite
def weathers(draw: st.DrawFn, ambient_c: float) -> dict[str, float]:
    """A constant [weather] at ``ambient_c`` (the ranges of generate.random_weather)."""
    return {
        "line_azimuth_deg": draw(st.floats(0.0, 359.9, allow_nan=False)),
        "ambient_temperature_c": ambient_c,
        "wind_speed_m_per_s": draw(st.floats(*gen.WEATHER_WIND_RANGE_M_PER_S, allow_nan=False)),
        "wind_direction_deg": draw(st.floats(0.0, 360.0, allow_nan=False)),
        "irradiance_w_per_m2": draw(
            st.floats(*gen.WEATHER_IRRADIANCE_RANGE_W_PER_M2, allow_nan=False)
        ),
    }


@pytest.mark.slow
@pytest.mark.parametrize("strategy", STRATEGIES)
@settings(max_examples=max(3, settings.default.max_examples // 2))  # half the profile's: CI time
@given(spans=lines(2, 3), robot=robot_draws(), data=st.data())
def test_every_strategy_is_safe_in_wind_and_sun(strategy, spans, robot, data):
    """The same invariants with the housing in a drawn wind and sun (issue 14): the plant
    cools and heats by the weather, the controllers and the check see it; calm air under a
    full sun is the hardest case for the limits, a strong wind for the planners' design point."""
    ambient = data.draw(ambients, label="ambient")
    weather = data.draw(weathers(ambient), label="weather")
    mission = generated_mission(
        spans, gen.robot_variant(BASE, **robot), ambient, strategy, weather=weather
    )
    air = mission.motor_air()
    assert air is not None and air.at(0.0).wind_speed_m_per_s == weather["wind_speed_m_per_s"]
    _assert_safe(mission, strategy, spans, ambient, weather)


@pytest.mark.slow
@pytest.mark.parametrize(
    "path",
    sorted(
        (p for p in REGRESSIONS.glob("*.toml") if not p.stem.endswith("-robot")),
        key=lambda p: p.name,
    ),
    ids=lambda p: p.stem,
)
def test_regression_cases_stay_safe(path: Path):
    """Generated cases that once broke an invariant (their first comment line says which)."""
    mission = load_mission(path)
    found = _verify(mission, mission.config.strategy)
    assert not found, "\n".join(f"{v.invariant}: {v.detail}" for v in found)


@pytest.mark.slow
@given(
    spans=lines(2, 6),
    robot=robot_draws(),
    ambient=ambients,
    strategy=st.sampled_from(("baseline", "paper")),
)
def test_the_check_lists_what_no_means_holds(spans, robot, ambient, strategy):
    """The check's static part alone (no twin run) already names the halt of the run."""
    mission = generated_mission(spans, gen.robot_variant(BASE, **robot), ambient, strategy)
    static = check_mission(mission, strategy=strategy, simulate_run=False)
    result = simulate(mission, strategy)
    halts = [e for e in result.events if e.kind == "cannot_proceed"]
    listed = [s for s in static.of_kind("cannot_proceed") if s.reached]
    assert bool(halts) == bool(listed) or result.events_of("battery_reserve")
    if halts and listed:
        assert listed[0].start_m - 10.0 <= halts[0].position_m <= listed[0].start_m
