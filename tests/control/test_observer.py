"""Tests for the winding-temperature observer and the flange-sensor fault monitor.

Layers: hand-computed values (the discretisation equals the thermal model's exact step, the
stuck-run length from the sensor's noise and resolution); convergence from a wrong initial
state; accuracy against the simulator's true winding temperature on a short descent, compared
with the paper's mapping fed the same measurements; each fault kind flagged within the bound
stated in :mod:`linewalk.control.estimation.faults`, with the winding estimate of the faulted motor never
below the truth afterwards; no false alarm over the clean reference mission.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.estimation.estimators import PaperMappingEstimator
from linewalk.control.estimation.faults import identical_run_for_stuck
from linewalk.control.estimation.observer import WindingObserver, transition
from linewalk.core.interface import Estimator
from linewalk.core.mission import Mission, generated_mission
from linewalk.core.models import thermal
from linewalk.core.params.estimation import FaultSettings
from linewalk.running.plant.sensor_faults import (
    OPEN_CIRCUIT_C,
    POWER_ON_C,
    SHORT_CIRCUIT_C,
    Drift,
    FixedReading,
    Injector,
    NotANumber,
    SensorHarness,
    Stale,
    Stuck,
    Swapped,
)
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

AMBIENT_C = 38.0


@pytest.fixture(scope="module")
def descent(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    """Two descending spans (≈ 7.6° each, 600 m, ≈ 35 min at 0.3 m/s) at 38 °C."""
    folder: Path = tmp_path_factory.mktemp("descent")
    rows: list[tuple[str, float | None, float]] = [
        ("1", 300.0, 120.0),
        ("2", 300.0, 80.0),
        ("3", None, 40.0),
    ]
    return make_mission(
        folder, rows, ambient_temperature_c=AMBIENT_C, simulation={"step_s": 0.5, "seed": 3}
    )


def run(
    mission: Mission,
    estimators: dict[str, Estimator],
    driver: str,
    injectors: tuple[Injector, ...] = (),
    strategy: str = "paper",
) -> tuple[SimulationResult, SensorHarness]:
    harness = SensorHarness(estimators, driver=driver, injectors=injectors)
    return simulate(mission, strategy, estimator=harness), harness


def aligned(
    result: SimulationResult, harness: SensorHarness, label: str, motor: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, estimate, truth) at each estimator call."""
    history = harness.history[label]
    n = len(history)
    t = np.array([s for s, _ in history])
    assert np.allclose(t, result.signals["time_s"][:n])
    est = np.array([getattr(e, f"winding_{motor}_c") for _, e in history])
    return t, est, result.signals[f"winding_temperature_{motor}_c"][:n]


# ---------------------------------------------------------------- hand-checked layers
def test_discretisation_equals_the_exact_thermal_step(reference_mission: Mission) -> None:
    net = reference_mission.drivetrain().front.thermal
    for current, loss, dt in ((0.0, 0.0, 0.5), (3.0, 0.4, 0.5), (5.5, 1.0, 2.0), (1.0, 0.0, 300.0)):
        a = thermal.system_matrices(net, current**2, loss, AMBIENT_C)
        f11, f12, f21, f22, g1, g2 = transition(*a, dt)
        ref = thermal.step(net, 70.0, 55.0, current, AMBIENT_C, dt, loss)
        assert f11 * 70.0 + f12 * 55.0 + g1 == pytest.approx(ref.winding_temperature_c, abs=1e-9)
        assert f21 * 70.0 + f22 * 55.0 + g2 == pytest.approx(ref.housing_temperature_c, abs=1e-9)


def test_stuck_run_length_from_noise_and_resolution() -> None:
    # P(two equal readings) = 0.0625 / (√(4π)·0.1) = 0.1763; 0.1763^12 = 9.1e-10 < 1e-9 → 12 + 1
    assert identical_run_for_stuck(0.1, 0.0625, 1e-9) == 13
    assert identical_run_for_stuck(0.01, 0.0625, 1e-9) is None  # resolution-limited: model rule
    with pytest.raises(ValueError, match="gate_sigma"):
        FaultSettings(gate_sigma=0.0)


# ---------------------------------------------------------------- convergence and accuracy
def test_converges_from_a_wrong_initial_state(descent: Mission) -> None:
    """Started 15 K (winding) / 8 K (housing) off: |error| < 1 K after 120 s and stays there."""
    wrong = {
        "front": (AMBIENT_C + 15.0, AMBIENT_C + 8.0),
        "rear": (AMBIENT_C - 10.0, AMBIENT_C - 5.0),
    }
    observer = WindingObserver(descent.drivetrain(), initial_c=wrong)
    result, harness = run(
        descent, {"obs": observer, "map": PaperMappingEstimator(descent.drivetrain())}, "map"
    )
    for motor in ("front", "rear"):
        t, est, true = aligned(result, harness, "obs", motor)
        err = np.abs(est - true)
        assert err[0] > 9.0
        assert np.max(err[t >= 120.0]) < 1.0, motor


def test_more_accurate_than_the_paper_mapping(descent: Mission) -> None:
    """Same measurements: observer ≤ 1 K RMS, ≤ 3 K worst case and better than the mapping,
    also with its thermal parameters wrong by ±20 % (then against the mapping equally wrong)."""
    estimators: dict[str, Estimator] = {}
    for scale in (1.0, 0.8, 1.2):
        drivetrain = descent.drivetrain(thermal_scale=scale)
        estimators[f"obs{scale}"] = WindingObserver(drivetrain)
        estimators[f"map{scale}"] = PaperMappingEstimator(drivetrain)
    result, harness = run(descent, estimators, "map1.0")
    for motor in ("front", "rear"):
        for scale in (1.0, 0.8, 1.2):
            _, est_o, true = aligned(result, harness, f"obs{scale}", motor)
            _, est_m, _ = aligned(result, harness, f"map{scale}", motor)
            rms_o, max_o = np.sqrt(np.mean((est_o - true) ** 2)), np.max(np.abs(est_o - true))
            rms_m, max_m = np.sqrt(np.mean((est_m - true) ** 2)), np.max(np.abs(est_m - true))
            assert rms_o < rms_m and max_o < max_m, (motor, scale)
            if scale == 1.0:
                assert rms_o <= 1.0 and max_o <= 3.0, motor


@pytest.mark.slow
def test_no_false_alarm_over_the_clean_reference_mission(reference_mission: Mission) -> None:
    observer = WindingObserver(reference_mission.drivetrain())
    run(reference_mission, {"obs": observer}, "obs")
    assert observer.faults == {"front": {}, "rear": {}}
    assert observer.rejected_samples == {"front": 0, "rear": 0}


# ---------------------------------------------------------------- faults
PERIOD_S = 1.0  # default robot's flange sample period
STEP_S = 0.5
ONSET_S = 600.0  # mid-descent on the first span, both motors braking and warming

FAULT_CASES = [
    # (id, injectors, faulted motors, kind, bound on the flag delay [s])
    ("nan", (NotANumber("front", ONSET_S),), ("front",), "nan", PERIOD_S + STEP_S),
    (
        "open",
        (FixedReading("rear", ONSET_S, OPEN_CIRCUIT_C),),
        ("rear",),
        "open_short",
        PERIOD_S + STEP_S,
    ),
    (
        "short",
        (FixedReading("front", ONSET_S, SHORT_CIRCUIT_C),),
        ("front",),
        "open_short",
        PERIOD_S + STEP_S,
    ),
    (
        "power-on 85 °C",
        (FixedReading("rear", ONSET_S, POWER_ON_C),),
        ("rear",),
        "disagreement",
        2 * PERIOD_S + STEP_S,
    ),
    ("stuck", (Stuck("front", ONSET_S),), ("front",), "stuck", 14 * PERIOD_S + STEP_S),
    ("stale", (Stale("rear", ONSET_S),), ("rear",), "stale", 3 * PERIOD_S + PERIOD_S + STEP_S),
    ("drift down 1 K/min", (Drift("front", ONSET_S, -1.0 / 60.0),), ("front",), "drift", 150.0),
    ("drift up 1 K/min", (Drift("rear", ONSET_S, 1.0 / 60.0),), ("rear",), "drift", 150.0),
    ("drift down 0.25 K/min", (Drift("rear", ONSET_S, -0.25 / 60.0),), ("rear",), "drift", 600.0),
]
#: how far the winding estimate may read cold between the onset and the flag [K]. A slow drift
#: down reads to the online learning (issue 22) as a lower housing resistance, and the learner
#: absorbs part of it before the monitor flags it: 2.55 K measured on the rear (2.5 K before
#: the learning). A known weakness, kept visible here rather than hidden in the margin.
COLD_BEFORE_FLAG_K = {"drift": 2.75}


@pytest.mark.parametrize(
    "injectors, motors, kind, bound_s",
    [c[1:] for c in FAULT_CASES],
    ids=[c[0] for c in FAULT_CASES],
)
def test_fault_flagged_in_bound_and_never_cold(
    descent: Mission,
    injectors: tuple[Injector, ...],
    motors: tuple[str, ...],
    kind: str,
    bound_s: float,
) -> None:
    observer = WindingObserver(descent.drivetrain())
    result, harness = run(descent, {"obs": observer}, "obs", injectors)
    for motor in motors:
        flags = observer.faults[motor]
        assert kind in flags, (motor, flags)
        delay = flags[kind] - ONSET_S
        assert 0.0 <= delay <= bound_s, (motor, delay)
        t, est, true = aligned(result, harness, "obs", motor)
        after = t >= flags[kind]
        assert np.min(est[after] - true[after]) >= 0.0, motor
        before = (t >= ONSET_S) & ~after
        if before.any():
            assert np.min(est[before] - true[before]) >= -COLD_BEFORE_FLAG_K.get(kind, 0.5), motor
    healthy = {"front", "rear"} - set(motors)
    for motor in healthy:
        assert observer.faults[motor] == {}, motor


def test_swapped_sensors_flagged_once_distinguishable(descent: Mission) -> None:
    """Flagged within 5 samples of the first moment (after the swap) at which the two flange
    readings differ by ≥ 1 K; both estimates conservative afterwards."""
    observer = WindingObserver(descent.drivetrain())
    result, harness = run(descent, {"obs": observer}, "obs", (Swapped(ONSET_S),))
    t_all = result.signals["time_s"]
    diff = np.abs(
        result.signals["measured_flange_temperature_front_c"]
        - result.signals["measured_flange_temperature_rear_c"]
    )
    distinguishable = t_all[(t_all >= ONSET_S) & (diff >= 1.0)]
    assert distinguishable.size > 0
    for motor in ("front", "rear"):
        flagged = observer.faults[motor].get("swapped", math.inf)
        assert flagged - distinguishable[0] <= 5 * PERIOD_S + STEP_S, motor
        t, est, true = aligned(result, harness, "obs", motor)
        after = t >= flagged
        assert np.min(est[after] - true[after]) >= 0.0, motor


def test_no_false_drift_on_a_long_cold_generated_line() -> None:
    """Regression (planner suite, generated seed 21 at 0 °C, found by issue 11's benchmark): with
    only the two outer model-only runs as the drift envelope, the healthy front flange left it
    after an hour and the observer fell back to its conservative estimate (+16 K), which the
    allocator then balanced. With the nominal run in the envelope no fault is flagged and the
    winding estimate stays within 1.5 K of the truth."""
    from linewalk.core.line import generate as gen
    from linewalk.core.params import presets

    rng = np.random.default_rng(21)
    spans = gen.random_spans(rng, int(rng.integers(3, 9)), 12.0)
    mission = generated_mission(spans, presets.load("robot", "default"), 0.0, "paper", "s21")
    observer = WindingObserver(mission.drivetrain())
    result = simulate(mission, "paper", ambient_c=0.0, estimator=observer)
    assert observer.faults == {"front": {}, "rear": {}}
    s = result.signals
    for motor in ("front", "rear"):
        err = s[f"estimated_winding_temperature_{motor}_c"] - s[f"winding_temperature_{motor}_c"]
        assert np.nanmax(np.abs(err)) < 1.5, motor
