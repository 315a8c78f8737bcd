"""The receding-horizon planner (``planner = "nlp"``, control/allocator/nlp.py): the offline
optimum's NLP over a window from the allocator's state. From the mission start over the whole
mission it is the offline optimum; from a hot state it moves heat the right way; it runs a
mission end to end within the bound; its horizon setting checks itself."""

from __future__ import annotations

import numpy as np
import pydantic
import pytest
from conftest import make_mission

from linewalk.control.optimal import build_optimal_controller
from linewalk.control.optimal.nlp import RecedingPlanner
from linewalk.control.optimal.offline import offline_optimum
from linewalk.core.params.allocator import AllocatorParams
from linewalk.running.sim.simulator import simulate

pytest.importorskip("casadi")

AMBIENT_C = 38.0


@pytest.fixture(scope="module")
def one_span(tmp_path_factory):
    """One catenary span falling 45 m over 550 m (mostly downhill, a short climb at the end)."""
    folder = tmp_path_factory.mktemp("one_span_nlp")
    # on the ledger's catenary: on the loaded wire the cold solve from the rear 3 K hot
    # (test_a_hot_winding_...) needs 200-300 IPOPT iterations, beyond the online cap of 150
    return make_mission(
        folder,
        [("A", 550.0, 200.0), ("B", None, 155.0)],
        ambient_temperature_c=AMBIENT_C,
        line_model="unloaded",
    )


def nlp_params(mission, **update):
    return mission.config.optimal.model_copy(update={"planner": "nlp", **update})


def planner_for(mission, params):
    controller = build_optimal_controller(mission, mission.drivetrain(), AMBIENT_C, params=params)
    return controller, RecedingPlanner(controller.allocator)


@pytest.mark.slow
def test_window_over_the_whole_mission_is_the_offline_optimum(one_span):
    """Same route (10 m), same bound (no margin), same state, one graph: the first segment's
    front current agrees with the offline optimum's to 1e-4 A, the whole schedule to 1e-3 A,
    the winding temperatures to 1e-3 K (measured: 1e-9 A and 3e-9 K, though IPOPT stops at a
    tolerance of 1e-6 online and 1e-7 offline; the bounds leave room for other builds of it)."""
    params = nlp_params(one_span, bound_margin_k=0.0, nlp_horizon_m=5000.0)
    res = offline_optimum(one_span, AMBIENT_C, 2.0, grid_m=10.0, params=params)
    _, planner = planner_for(one_span, params)
    k, sol = planner.solve(0.0)
    n = len(res.front_current_a)
    assert k == 0 and sol.success and sol.used == n
    assert sol.front_current_a[0] == pytest.approx(res.front_current_a[0], abs=1e-4)
    np.testing.assert_allclose(sol.front_current_a[:n], res.front_current_a, atol=1e-3)
    np.testing.assert_allclose(sol.state[0, : n + 1], res.winding_temperature_front_c, atol=1e-3)
    np.testing.assert_allclose(sol.state[2, : n + 1], res.winding_temperature_rear_c, atol=1e-3)
    assert sol.energy_j / 3600.0 == pytest.approx(res.energy_to_battery_wh, rel=1e-4)


@pytest.mark.slow
def test_a_hot_winding_moves_the_front_current_away_from_it(one_span):
    """Front winding 3 K hotter than the rear (beyond the bound): the plan takes less front
    current than from a balanced state; rear 3 K hotter: more."""
    params = nlp_params(one_span)
    offsets = {}
    for name, dw1 in (("balanced", 0.0), ("front_hot", 3.0), ("rear_hot", -3.0)):
        controller, planner = planner_for(one_span, params)
        t = AMBIENT_C + 20.0
        controller.allocator.state = [t + max(dw1, 0.0), t, t + max(-dw1, 0.0), t]
        plan = planner.plan(50.0)
        assert plan is not None, name
        offsets[name] = plan.offset_a
    assert offsets["front_hot"] < offsets["balanced"] - 0.05
    assert offsets["rear_hot"] > offsets["balanced"] + 0.05


@pytest.mark.slow
def test_nlp_planner_runs_a_mission_within_the_bound(tmp_path):
    m = make_mission(
        tmp_path, [("A", 200.0, 200.0), ("B", None, 180.0)], ambient_temperature_c=AMBIENT_C
    )
    params = nlp_params(m)
    controller = build_optimal_controller(m, m.drivetrain(), AMBIENT_C, params=params)
    run = simulate(m, "optimal", controller=controller)
    su = run.summary()
    assert su["completed"]
    assert su["max_abs_winding_temperature_difference_k"] <= 2.0
    assert controller.plan_times_s, "the solves are timed"
    optimum = offline_optimum(m, AMBIENT_C, 2.0, grid_m=10.0, params=params)
    assert su["energy_to_battery_wh"] >= 0.97 * optimum.energy_to_battery_wh


@pytest.mark.parametrize("value", [0.0, -10.0, float("inf"), 1e6])
def test_a_bad_nlp_horizon_is_named(value):
    with pytest.raises(pydantic.ValidationError, match="nlp_horizon_m"):
        AllocatorParams(nlp_horizon_m=value)


def test_an_unknown_planner_is_named():
    with pytest.raises(pydantic.ValidationError, match="planner"):
        AllocatorParams(planner="nlpp")
