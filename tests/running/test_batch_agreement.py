"""The batch kernel against the reference simulator (issue 12): on 120 random scenarios
(short generated lines, random robots and ambients, the servo, baseline and paper
strategies; fixed seeds) on the ledger's catenary and 40 more on the loaded wire (issue 15:
the wire bends under the robot) the winding temperatures agree within 1e-6 K at every step,
the energies within 1e-6 relative (the wire's stored energy among them), the events are the
same at the same steps. A thermal stop (on both wires) and a halt the kernel does not run are
checked on the reference mission.

The kernel is compiled once per machine (numba's cache); the first run of this file pays it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

from linewalk.core.line.generate import SpanDraw, random_ambient_c, random_robot
from linewalk.core.line.loaded.section import LoadedSection
from linewalk.core.mission import generated_mission, load_mission, mission_from_dict
from linewalk.core.params import presets
from linewalk.core.vocabulary import RUN_EVENT_KINDS, EventKind
from linewalk.running.batch import Scenario, run_batch
from linewalk.running.batch.engine import run_kernel
from linewalk.running.batch.pack import kernel_reason
from linewalk.running.batch.scenario import scenario_mission
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[2]
STRATEGIES = ("servo", "baseline", "paper")
N_SCENARIOS = 120
N_LOADED = 40
TEMPERATURE_TOL_K = 1e-6
ENERGY_REL_TOL = 1e-6
ENERGY_KEYS = (
    "energy_to_battery_wh",
    "battery_charge_stored_wh",
    "battery_charge_drawn_wh",
    "energy_dissipated_brake_resistor_wh",
    "potential_energy_released_wh",
)


def _short_span(rng: np.random.Generator) -> SpanDraw:
    while True:
        length = float(rng.uniform(60.0, 160.0))
        span = SpanDraw(
            length, float(rng.uniform(-0.3, 0.3)) * length, float(rng.uniform(800, 3000))
        )
        if not span.problems() and max(map(abs, span.tower_slopes_deg())) <= 12.0:
            return span


def _scenarios(line_model: str = "unloaded", count: int = N_SCENARIOS) -> list[Scenario]:
    base = presets.load("robot", "default")
    out = []
    first = 1000 if line_model == "unloaded" else 5000
    for seed in range(count):
        rng = np.random.default_rng(first + seed)
        spans = [_short_span(rng) for _ in range(int(rng.integers(1, 3)))]
        strategy = STRATEGIES[seed % 3]
        mission = generated_mission(
            spans,
            random_robot(rng, base),
            random_ambient_c(rng),
            strategy,
            f"gen-{seed}",
            line_model=line_model,
        )
        out.append(Scenario(mission, strategy, name=f"gen-{seed}"))
    return out


def _events(result) -> list[tuple[int, str]]:
    return [(e["step"], e["kind"]) for e in result.summary["events"]]


def _details(result) -> list[tuple[int, str, str]]:
    return [(e["step"], e["kind"], e["detail"]) for e in result.summary["events"]]


def _agree(result, scenario: Scenario) -> None:
    ref = simulate(
        scenario_mission(scenario),
        scenario.strategy_name,
        ambient_c=scenario.ambient_temperature_c,
        step_s=scenario.time_step_s,
    )
    sig, got = ref.signals, result.signals
    assert got is not None and len(got["time_s"]) == len(sig["time_s"]), scenario.name
    for name in ("winding_temperature_front_c", "winding_temperature_rear_c"):
        err = np.max(np.abs(got[name] - sig[name]))
        assert err <= TEMPERATURE_TOL_K, (scenario.name, name, err)
    h = scenario.time_step_s
    want = [(round(e.time_s / h), str(e.kind)) for e in ref.events]
    assert _events(result) == want, scenario.name
    # the details too: the reference's text
    details = [(step, kind, e.detail) for (step, kind), e in zip(want, ref.events, strict=True)]
    assert _details(result) == details, scenario.name
    summary = ref.summary()
    # the plant's brake resistor node, restated in the kernel (issue 24 item 5)
    assert result.summary["peak_brake_resistor_temperature_c"] == pytest.approx(
        summary["peak_brake_resistor_temperature_c"], abs=TEMPERATURE_TOL_K
    ), scenario.name
    for key in ENERGY_KEYS:
        assert result.summary[key] == pytest.approx(summary[key], rel=ENERGY_REL_TOL, abs=1e-12), (
            scenario.name,
            key,
        )
    spans = ref.audit.to_dict()["per_span"]
    for mine, theirs in zip(result.spans, spans, strict=True):
        for key in (
            "recovered_to_battery_wh",
            "copper_loss_rear_wh",
            "battery_discharged_wh",
            "potential_released_wh",
            "wire_stored_wh",
        ):
            assert mine[key] == pytest.approx(theirs[key], rel=ENERGY_REL_TOL, abs=1e-12)


@pytest.fixture(scope="module")
def generated():
    scenarios = _scenarios()
    return scenarios, run_kernel(list(enumerate(scenarios)), traces=True)


@pytest.mark.slow
def test_the_kernel_runs_at_least_100_generated_scenarios(generated):
    scenarios, results = generated
    on_kernel = [r for r in results if r.engine == "kernel"]
    assert len(on_kernel) >= 100, [r.reference_reason for r in results if r.engine != "kernel"]
    assert {
        s.strategy_name for s, r in zip(scenarios, results, strict=True) if r.engine == "kernel"
    } == set(STRATEGIES)


@pytest.mark.slow
def test_kernel_agrees_with_simulate_on_generated_scenarios(generated):
    scenarios, results = generated
    for scenario, result in zip(scenarios, results, strict=True):
        if result.engine == "kernel":
            _agree(result, scenario)


@pytest.fixture(scope="module")
def loaded():
    scenarios = _scenarios("loaded", N_LOADED)
    return scenarios, run_kernel(list(enumerate(scenarios)), traces=True)


@pytest.mark.slow
def test_the_kernel_runs_the_loaded_wire(loaded):
    scenarios, results = loaded
    assert all(isinstance(scenario_mission(s).line, LoadedSection) for s in scenarios)
    on_kernel = [r for r in results if r.engine == "kernel"]
    assert len(on_kernel) >= 30, [r.reference_reason for r in results if r.engine != "kernel"]
    assert {
        s.strategy_name for s, r in zip(scenarios, results, strict=True) if r.engine == "kernel"
    } == set(STRATEGIES)
    # the wire's stored energy is booked (it changes along a span, 0 with the robot on a tower)
    assert any(abs(span["wire_stored_wh"]) > 0.0 for r in on_kernel for span in r.spans)


@pytest.mark.slow
def test_kernel_agrees_with_simulate_on_the_loaded_wire(loaded):
    scenarios, results = loaded
    for scenario, result in zip(scenarios, results, strict=True):
        if result.engine == "kernel":
            _agree(result, scenario)


@pytest.fixture(scope="module")
def reference():
    return load_mission(ROOT / "examples" / "reference-114-119.toml")


def wary(mission, margin_k: float = 100.0):
    """``mission`` with the supervisor taking the windings ``margin_k`` above their estimate:
    its temperature schedule then needs powered braking at the top of #115-#116 (unpowered
    braking holds it only below 113 °C), as the envelope at the windings' limit does."""
    import dataclasses

    from linewalk.core.params.base import build

    config = mission.config.model_dump()
    config["supervisor"]["winding_bound_margin_k"] = margin_k
    return dataclasses.replace(mission, config=build(type(mission.config), config))


@pytest.mark.slow
@pytest.mark.parametrize("line_model", ["unloaded", "loaded"])
def test_thermal_stop_and_escalations_agree_on_the_reference_mission(reference, line_model):
    """57 °C: the flanges reach the 80 °C stop on the last climb (a stop of 18 min), and the
    supervisor's powered braking (with a wary bound on the windings) and above-rating
    stretches on #115-#116; on the example's ledger catenary and on the wire bending under
    the robot."""
    if line_model != reference.config.line_model:
        path = ROOT / "examples" / "reference-114-119.toml"
        data = presets.read_toml(path)
        data["line_model"] = line_model
        reference = mission_from_dict(data, path.parent, str(path))
    s = Scenario(wary(reference), "paper", ambient_c=57.0)
    (result,) = run_kernel([(0, s)], traces=True)
    assert result.engine == "kernel"
    kinds = [k for _, k in _events(result)]
    assert EventKind.THERMAL_STOP in kinds and EventKind.THERMAL_RESUME in kinds
    assert EventKind.POWERED_BRAKING in kinds and EventKind.ABOVE_RATING in kinds
    _agree(result, s)
    assert result.summary["thermal_stop_time_s"] > 600.0


@pytest.mark.slow
def test_the_kernel_schedules_the_envelope_by_the_windings_as_the_supervisor(reference):
    """Issue 24 item 2: at 38 °C the windings stay far below the 113 °C from which the top of
    #115-#116 needs powered braking, and both engines brake there unpowered beyond the rating;
    with a wary bound (100 K above the estimate) both brake powered. Same events, same steps,
    same details."""
    scenarios = [
        Scenario(reference, "paper", ambient_c=38.0),
        Scenario(wary(reference), "paper", ambient_c=38.0),
    ]
    results = run_kernel(list(enumerate(scenarios)), traces=True)
    kinds = []
    for scenario, result in zip(scenarios, results, strict=True):
        assert result.engine == "kernel", result.reference_reason
        _agree(result, scenario)
        kinds.append({k for _, k in _events(result)})
    assert EventKind.ABOVE_RATING in kinds[0] and EventKind.POWERED_BRAKING not in kinds[0]
    assert EventKind.POWERED_BRAKING in kinds[1]


@pytest.mark.slow
def test_event_details_agree_on_limits_speeds_and_the_time_limit(reference):
    """The details the kernel's events rebuild (docs/batch.md, "Event details") are the
    reference's texts: both motors' encoder and winding limits (lowered so the true
    temperatures cross them), overspeed and unplanned powered braking (a maximum speed just
    above the descent's), the time limit, the stop's resume and the planned escalations."""
    import dataclasses

    from linewalk.core.params.base import build

    config = reference.config.model_dump()
    config["simulation"]["max_time_s"] = 2000.0
    short = dataclasses.replace(reference, config=build(type(reference.config), config))
    scenarios = [
        Scenario(
            reference,
            "paper",
            ambient_c=57.0,
            robot={"encoder_max_temperature_c": 60.0},
            front_motor={"max_winding_temperature_c": 90.0},
            rear_motor={"max_winding_temperature_c": 90.0},
        ),
        Scenario(
            wary(reference),
            "paper",
            ambient_c=30.0,
            robot={"max_speed_m_per_s": 0.32, "servo_speed_m_per_s": 0.32},
        ),
        Scenario(short, "paper", ambient_c=30.0),
    ]
    results = run_kernel(list(enumerate(scenarios)), traces=True)
    covered = set()
    for scenario, result in zip(scenarios, results, strict=True):
        assert result.engine == "kernel", result.reference_reason
        _agree(result, scenario)
        covered |= {(e["kind"], e["detail"][:10]) for e in result.summary["events"]}
    kinds = {kind for kind, text in covered if text}
    assert kinds >= {
        EventKind.ENCODER_LIMIT_EXCEEDED,
        EventKind.WINDING_LIMIT_EXCEEDED,
        EventKind.OVERSPEED,
        EventKind.POWERED_BRAKING,
        EventKind.ABOVE_RATING,
        EventKind.THERMAL_RESUME,
        EventKind.TIMEOUT,
    }
    texts = {text for _, text in covered}
    assert {"front flan", "rear flang", "front 90.0", "rear 90.0 ", "unplanned:"} <= texts


def test_a_design_bends_the_loaded_wire_under_its_own_weight(reference):
    """A scenario's heavier robot on the loaded wire rides a line tabulated for its weight
    (the mission's robot's line is not reused), on both engines alike."""
    path = ROOT / "examples" / "reference-114-119.toml"
    data = presets.read_toml(path)
    data["line_model"] = "loaded"
    mission = mission_from_dict(data, path.parent, str(path))
    heavy = mission.robot.mass_kg + 5.0
    s = Scenario(mission, "servo", robot={"mass_kg": heavy})
    line = scenario_mission(s).line
    assert isinstance(line, LoadedSection) and line.loaded.robot_mass_kg == heavy
    assert mission.line.loaded.robot_mass_kg == mission.robot.mass_kg
    (result,) = run_kernel([(0, s)], traces=True)
    assert result.engine == "kernel"
    _agree(result, s)


def test_what_the_kernel_does_not_run_goes_to_the_reference(reference):
    """A battery that reaches its reserve (the kernel detects the supervisor's halt and hands
    the run back) runs on simulate(), with the reason; so would a strategy beyond the kernel
    or a line with a stretch beyond the robot."""
    low = Scenario(reference, "paper", robot={"battery": {"initial_state_of_charge": 0.12}})
    (result,) = run_batch([low])
    assert result.engine == "reference"
    assert "battery_reserve" in result.reference_reason
    assert result.summary["end"] == "battery_reserve"
    assert "strategy 'optimal'" in kernel_reason(reference, "optimal")
    assert kernel_reason(reference, "paper") == ""
    strict = run_batch([low], engine="kernel")[0]  # the kernel only: a result with the error
    assert not strict.ok and "battery_reserve" in strict.error


def test_event_codes_are_the_vocabulary():
    from linewalk.running.batch import layout

    for name in dir(layout):
        if name.startswith("EV_"):
            assert RUN_EVENT_KINDS[getattr(layout, name)] == EventKind[name[3:]]
