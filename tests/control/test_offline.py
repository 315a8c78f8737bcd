"""The offline optimum (control/optimal/offline.py): solved, within its constraints, consistent with
the physics (no bound → the maximum-power current everywhere), a tighter bound costs energy,
and the online allocator comes within a few per cent of it on a short mission."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.optimal import build_optimal_controller
from linewalk.control.optimal.offline import build_offline_controller, offline_optimum
from linewalk.running.sim.simulator import simulate

pytest.importorskip("casadi")


@pytest.fixture(scope="module")
def one_span(tmp_path_factory):
    """One catenary span falling 45 m over 550 m (mostly downhill, a short climb at the end),
    at 38 °C like the reference mission."""
    folder = tmp_path_factory.mktemp("one_span")
    return make_mission(
        folder, [("A", 550.0, 200.0), ("B", None, 155.0)], ambient_temperature_c=38.0
    )


@pytest.fixture(scope="module")
def optima(one_span):
    return {b: offline_optimum(one_span, 38.0, b, grid_m=10.0) for b in (2.0, 8.0, 100.0)}


def test_offline_optimum_solves_and_keeps_its_constraints(optima):
    for bound, res in optima.items():
        assert res.solver_status == "Solve_Succeeded", bound
        diff = res.winding_temperature_front_c - res.winding_temperature_rear_c
        assert np.max(np.abs(diff)) <= bound + 1e-5
        assert np.max(res.bound_slack_k) < 1e-6
        assert np.max(res.thermal_limit_slack_k) < 1e-6
        assert np.all(res.front_current_a[res.braking] >= -1e-6)
        assert np.all(res.rear_duty[res.braking] <= 0.98 + 1e-6)


def test_a_tighter_bound_costs_energy(optima):
    e2, e8, e100 = (optima[b].energy_to_battery_wh for b in (2.0, 8.0, 100.0))
    assert 0.0 < e2 < e8 <= e100 + 1e-9


def test_without_a_bound_the_optimum_is_the_max_power_current(one_span, optima):
    """Physics check: with no binding bound the front runs at (E − V_d)/(2(R + R_c)), which is
    what the baseline commands; the measured baseline energy agrees with the NLP's."""
    baseline = simulate(one_span, "baseline").audit.recovered_j / 3600.0
    assert optima[100.0].energy_to_battery_wh == pytest.approx(baseline, rel=0.03)


@pytest.mark.slow
def test_allocator_within_a_few_percent_of_the_offline_optimum(one_span, optima):
    """On the model both know (the observer on the robot file's fixed values, as the optimum
    is computed); the learning observer's cost is below."""
    for bound in (2.0, 8.0):
        controller = build_optimal_controller(one_span, one_span.drivetrain(), 38.0, bound_k=bound)
        online = simulate(one_span, "optimal", controller=controller, estimator="observer-fixed")
        replay = simulate(
            one_span,
            "offline-optimum",
            controller=build_offline_controller(
                one_span, one_span.drivetrain(), 38.0, bound, result=optima[bound]
            ),
            estimator="observer-fixed",
        )
        e_online = online.audit.recovered_j / 3600.0
        e_replay = replay.audit.recovered_j / 3600.0
        assert np.max(np.abs(online.signals["winding_temperature_difference_k"])) <= bound
        assert e_online >= 0.97 * optima[bound].energy_to_battery_wh, bound
        assert e_online >= 0.97 * e_replay, bound
        # and the yardstick is one: the allocator cannot beat it by more than the model error
        assert e_online <= 1.02 * optima[bound].energy_to_battery_wh, bound
        # learning the motors (the default observer, issue 22) and holding |ΔT̂| + 2σ_ΔT: the
        # bound still held, at a cost (2 K: 0.428 Wh against 0.437 Wh on the fixed model, the
        # σ large while the filter is still learning on this short mission)
        controller = build_optimal_controller(one_span, one_span.drivetrain(), 38.0, bound_k=bound)
        learning = simulate(one_span, "optimal", controller=controller)
        assert np.max(np.abs(learning.signals["winding_temperature_difference_k"])) <= bound
        e_learning = learning.audit.recovered_j / 3600.0
        assert e_learning >= 0.95 * optima[bound].energy_to_battery_wh, bound
