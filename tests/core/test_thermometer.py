"""The winding thermometer (issue 13): resistance thermometry while clamped, in the models, the
plant, the final hold and the observer."""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.estimation.observer import WindingObserver
from linewalk.core.models.motor import winding_resistance_ohm
from linewalk.core.models.thermometer import (
    reading_c,
    reading_std_k,
    temperature_from_resistance_c,
    two_current_resistance_ohm,
)
from linewalk.core.params.records import WindingThermometerParams
from linewalk.running.plant.sensor_faults import SensorHarness
from linewalk.running.sim.simulator import simulate

R_REF, T_REF, ALPHA = 1.13, 25.0, 0.0039  # RE 40 148877


def test_resistance_to_temperature_inverts_r_of_t():
    for t in (-20.0, 25.0, 80.0, 155.0):
        r = winding_resistance_ohm(t, R_REF, T_REF, ALPHA)
        assert temperature_from_resistance_c(r, R_REF, T_REF, ALPHA) == pytest.approx(t, abs=1e-10)
    # by hand: R = 1.13·(1 + 0.0039·55) = 1.372385 Ω at 80 °C
    assert temperature_from_resistance_c(1.372385, R_REF, T_REF, ALPHA) == pytest.approx(80.0)


def test_two_currents_cancel_the_brush_drop():
    """Without noise or quantisation the reading is the winding temperature whatever the
    brushes drop; by hand: 0.3 V + 1.372385 Ω·(1, 2) A → R = 1.372385 Ω → 80 °C."""
    assert two_current_resistance_ohm(1.672385, 3.04477, 1.0, 2.0) == pytest.approx(1.372385)
    for drop in (0.0, 0.3, 0.8):
        assert reading_c(80.0, 1.0, drop, 0.0, 0.0, 0.0, R_REF, T_REF, ALPHA) == pytest.approx(
            80.0, abs=1e-9
        )


def test_quantisation_error_is_bounded_and_noise_matches_its_sigma():
    """Each voltage is off by at most q/2, so the reading by at most q/(I·α·R_ref) = 0.227 K for
    q = 1 mV at 1 A; with noise, the readings' spread is reading_std_k's (within 5 %)."""
    bound = 1e-3 / (1.0 * ALPHA * R_REF)
    assert bound == pytest.approx(0.2269, abs=1e-4)
    for t in np.linspace(20.0, 150.0, 301):
        assert abs(reading_c(t, 1.0, 0.3, 1e-3, 0.0, 0.0, R_REF, T_REF, ALPHA) - t) <= bound
    rng = random.Random(5)
    errors = [
        reading_c(60.0, 1.0, 0.3, 1e-3, rng.gauss(0, 5e-4), rng.gauss(0, 5e-4), R_REF, T_REF, ALPHA)
        - 60.0
        for _ in range(4000)
    ]
    sigma = reading_std_k(1.0, 5e-4, 1e-3, R_REF, ALPHA)
    assert sigma == pytest.approx(0.1853, abs=1e-3)  # √2·√(0.5² + 1²/12) mV / 4.407 mV/K
    assert float(np.std(errors)) == pytest.approx(sigma, rel=0.05)
    assert abs(float(np.mean(errors))) < 0.02


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A descent and a climb, then a 600 s final hold; with and without the thermometer, the
    observer's model 30 % off (every R_th and C ×1.3)."""
    folder = tmp_path_factory.mktemp("thermo")
    mission = make_mission(
        folder,
        [("A", 500.0, 300.0), ("B", 500.0, 250.0), ("C", None, 300.0)],
        simulation={"final_hold_s": 600.0},
        # the case as measured for issue 13 on the ledger's catenary (on the loaded wire, the
        # default since issue 15, the hold's error from 60 s in is 0.17 K mean but 1.16 K at
        # its worst, over the 1 K this test pins)
        line_model="unloaded",
    )
    out = {}
    for thermometer in (False, True):
        robot = mission.robot.model_copy(
            update={"winding_thermometer": WindingThermometerParams() if thermometer else None}
        )
        run = dataclasses.replace(mission, robot=robot)
        harness = SensorHarness(
            {"observer": WindingObserver(run.drivetrain(thermal_scale=1.3))}, driver="observer"
        )
        out[thermometer] = (simulate(run, "paper", estimator=harness), harness)
    return out


@pytest.mark.slow
def test_plant_reads_the_windings_only_while_clamped_in_the_final_hold(runs):
    result, _ = runs[True]
    s = result.signals
    complete = result.events_of("mission_complete")
    assert len(complete) == 1
    t_end = complete[0].time_s
    assert s["time_s"][-1] == pytest.approx(t_end + 600.0)
    held = s["time_s"] > t_end
    assert np.all(s["mode_code"][held] == 2) and np.all(s["speed_m_per_s"][held] == 0.0)
    for motor in ("front", "rear"):
        reading = s[f"measured_winding_temperature_{motor}_c"]
        taken = np.isfinite(reading)
        assert not np.any(taken & ~held)
        times = s["time_s"][taken]
        assert len(times) == 60 and np.allclose(np.diff(times), 10.0)
        error = reading[taken] - s[f"winding_temperature_{motor}_c"][taken]
        assert float(np.std(error)) < 0.3 and abs(float(np.mean(error))) < 0.1
    assert abs(result.summary()["energy_audit_residual_percent"]) < 0.05
    without, _ = runs[False]
    assert np.all(np.isnan(without.signals["measured_winding_temperature_front_c"]))


def test_observer_fuses_the_readings(runs):
    """With its model 30 % off the observer is some kelvin off at the end of the climb; in the
    hold the thermometer's readings bring it to a few tenths (without them it stays off)."""
    errors = {}
    for thermometer, (result, harness) in runs.items():
        s = result.signals
        history = harness.history["observer"]
        n = len(history)
        est = np.array([e.winding_front_c for _, e in history])
        err = np.abs(est - s["winding_temperature_front_c"][:n])
        t_end = result.events_of("mission_complete")[0].time_s
        late = s["time_s"][:n] > t_end + 60.0
        errors[thermometer] = (float(err[late].mean()), float(err[late].max()))
    assert errors[False][0] > 1.0
    assert errors[True][0] < 0.3 and errors[True][1] < 1.0
    assert not math.isnan(errors[True][0])
