"""The certified offline optimum (issue 24 item 3, running/sim/certify.py): its replay in the
plant holds its bound within 0.02 K, it recovers at least as much as every strategy whose run
holds the same bound, and its summary says how far the replay is from the bound and from the
NLP's own optimum."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.optimal.offline import build_offline_controller, offline_optimum
from linewalk.running.sim.certify import (
    REPLAY_TOLERANCE_K,
    TIGHTEN_MARGIN_K,
    tightened_k,
)
from linewalk.running.sim.simulator import simulate

pytest.importorskip("casadi")

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def test_tightening_lowers_both_nodes_of_an_exceeding_segment_on_its_side_only():
    bounds = (np.full(5, 2.0), np.full(5, 2.0))
    over_front = np.array([-1.0, 0.3, 0.01, -0.5])  # segment 1 over by 0.3 K, 2 within tolerance
    over_rear = np.array([-1.0, -1.0, -1.0, 0.1])
    upper, lower = tightened_k(bounds, (over_front, over_rear))
    cut = 0.3 + TIGHTEN_MARGIN_K
    np.testing.assert_allclose(upper, [2.0, 2.0 - cut, 2.0 - cut, 2.0, 2.0])
    np.testing.assert_allclose(
        lower, [2.0, 2.0, 2.0, 2.0 - 0.1 - TIGHTEN_MARGIN_K, 1.9 - TIGHTEN_MARGIN_K]
    )
    # cumulative, never below zero
    again = tightened_k((upper, lower), (np.array([-1.0, 5.0, -1.0, -1.0]), over_rear * 0 - 1))
    assert again[0][1] == again[0][2] == 0.0


@pytest.fixture(scope="module")
def flat_span(tmp_path_factory):
    """Two spans between towers of equal height (down to the sag and up again) at 0 °C: the
    front brakes alone on the descents and the demand falls along each of them."""
    folder = tmp_path_factory.mktemp("flat_span")
    return make_mission(
        folder,
        [("A", 400.0, 100.0), ("B", 400.0, 100.0), ("C", None, 100.0)],
        ambient_temperature_c=0.0,
    )


@pytest.mark.slow
def test_the_replay_brakes_with_the_front_alone_where_the_plan_does(flat_span):
    """Regression (the flat section lost 3 % to paper): where the plan's rear is idle, the
    replay's front takes the whole demand along the segment, not its mean current (the rear
    made up the difference before and the replay recovered less than the baseline's)."""
    res = offline_optimum(flat_span, 0.0, 100.0, grid_m=20.0)  # no binding bound: I1 = demand
    ctrl = build_offline_controller(flat_span, flat_span.drivetrain(), 0.0, 100.0, result=res)
    replay = simulate(flat_span, "offline-optimum", controller=ctrl)
    baseline = simulate(flat_span, "baseline")
    e_replay = replay.summary()["energy_to_battery_wh"]
    assert e_replay >= baseline.summary()["energy_to_battery_wh"] * (1 - 1e-3)


@pytest.mark.slow
def test_the_strategy_is_certified_and_reports_its_replay(flat_span):
    run = simulate(flat_span, "offline-optimum")
    su = run.summary()
    oo = su["offline_optimum"]
    bound = oo["temperature_difference_bound_k"]
    assert su["max_abs_winding_temperature_difference_k"] <= bound + REPLAY_TOLERANCE_K
    assert oo["replay_certified"] is True
    # the summary's replay figures are this run's (the certified plan's replay)
    assert oo["replay_max_abs_dt_k"] == pytest.approx(
        su["max_abs_winding_temperature_difference_k"], abs=1e-9
    )
    assert oo["replay_energy_wh"] == pytest.approx(su["energy_to_battery_wh"], abs=1e-9)
    assert oo["replay_bound_gap_k"] == pytest.approx(bound - oo["replay_max_abs_dt_k"])
    assert oo["model_optimum_gap_wh"] == pytest.approx(
        oo["model_optimum_wh"] - oo["replay_energy_wh"]
    )


def _lines() -> list[tuple[str, object, float]]:
    sys.path.insert(0, str(BENCHMARKS))
    from control_suite import load
    from planner_suite import generated

    cases: list[tuple[str, object, float]] = [
        (f"{m} {r} {a:g} °C", load(m, r), a)
        for m, r, a in (
            ("reference", "heavy", 40.0),
            ("flat", "light", 0.0),
            ("mountain", "light", 25.0),
            ("long-descent", "light", 40.0),
        )
    ]
    for seed in (1, 2):
        mission, ambient = generated(seed, 12.0)
        cases.append((f"generated seed {seed}", mission, ambient))
    return cases


@pytest.mark.slow
@pytest.mark.parametrize("case", range(6))
def test_the_certified_optimum_holds_its_bound_and_beats_every_strategy_that_does(case):
    """Over the control suite's missions and generated lines: the replay ≤ bound + 0.02 K,
    and its energy ≥ every strategy's whose run holds the same bound (optimal's always; a
    strategy that beats it is a bug in the optimum)."""
    name, mission, ambient = _lines()[case]
    run = simulate(mission, "offline-optimum", ambient_c=ambient)
    su = run.summary()
    bound = su["offline_optimum"]["temperature_difference_bound_k"]
    assert su["max_abs_winding_temperature_difference_k"] <= bound + REPLAY_TOLERANCE_K, name
    energy = su["energy_to_battery_wh"]
    for strategy in ("optimal", "paper", "baseline"):
        other = simulate(mission, strategy, ambient_c=ambient).summary()
        holds = other["max_abs_winding_temperature_difference_k"] <= bound + REPLAY_TOLERANCE_K
        if strategy == "optimal" or holds:
            assert energy >= other["energy_to_battery_wh"] - 1e-4, (name, strategy)


class _Run:
    def __init__(self, summary):
        self._summary = summary

    def summary(self):
        return self._summary


def test_compare_prints_the_certification_where_the_offline_optimum_is_listed():
    from linewalk.edge.io.report import format_offline_certification

    oo = {
        "temperature_difference_bound_k": 2.0,
        "replay_max_abs_dt_k": 2.011,
        "replay_bound_gap_k": -0.011,
        "replay_energy_wh": 1.370,
        "model_optimum_wh": 1.367,
        "model_optimum_gap_wh": -0.003,
        "resolves": 1,
        "nlp_bound_min_k": 1.9,
        "first_replay_max_abs_dt_k": 2.07,
    }
    lines = format_offline_certification(
        {"paper": _Run({}), "offline-optimum": _Run({"offline_optimum": oo})}
    )
    assert len(lines) == 1
    line = lines[0]
    assert line.startswith("offline-optimum: replay max |ΔT| 2.011 K")
    assert "gap -0.011 K" in line and "1.367 Wh (gap -0.003 Wh)" in line
    assert "1 resolve(s)" in line and "2.070 K" in line
