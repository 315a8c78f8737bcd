"""The loaded line wired in as the one slope source (issue 15), in layers:

1. configuration: ``line_model`` defaults to "loaded", "unloaded" is the ledger's `LineSection`
   itself, a bad value or wire preset is one clear message;
2. one source: the plant, the supervisor's preview, the speed envelope of the check before
   departure, the allocator's route and the offline planner's route all take their slope from
   the mission's line, and on a loaded line that slope is the loaded one (steeper at the towers
   than the ledger's);
3. per wheel: the plant's servo split follows each wheel's own contact slope;
4. energy: the audit closes within 0.5 % on loaded missions, run and per span, with the wire's
   stored energy as its own term (and would not close as well without it);
5. the unloaded limit: unloaded runs are unchanged by the wiring (normal loads bit-identical,
   no wire term), and a weightless robot on the loaded line runs as on the unloaded one (but
   for its wheels resting on the catenary's own slopes either side of the middle).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.assemble import build_controller, controller_setup
from linewalk.control.safety.envelope import segment_edges_m
from linewalk.core.interface import Command, Mode
from linewalk.core.line import LineSection, load_ledger
from linewalk.core.line.loaded.section import LoadedSection
from linewalk.core.mission import generated_mission, load_mission, mission_from_dict
from linewalk.core.models.robot import normal_loads_n
from linewalk.core.params import presets
from linewalk.core.params.base import ParameterError
from linewalk.running.planning.verify import AUDIT_TOLERANCE_PERCENT
from linewalk.running.plant.simulated import SimulatedPlant
from linewalk.running.sim.result import EnergyAudit
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "examples" / "reference-114-119.toml"
# a short line: a 9-12° descent from tower 1, a climb to tower 3 (quick to simulate)
ROWS = [("1", 400.0, 300.0), ("2", 300.0, 240.0), ("3", None, 255.0)]


def reference(line_model: str):
    data = presets.read_toml(REFERENCE)
    data["line_model"] = line_model
    return mission_from_dict(data, REFERENCE.parent, str(REFERENCE))


@pytest.fixture(scope="module")
def loaded_reference():
    return reference("loaded")


# --- 1. configuration ----------------------------------------------------------------------------


def test_loaded_is_the_default_and_unloaded_is_the_ledger(tmp_path: Path) -> None:
    mission = make_mission(tmp_path, ROWS)
    assert mission.config.line_model == "loaded"
    assert isinstance(mission.line, LoadedSection)
    loaded = mission.line.loaded
    assert loaded.robot_mass_kg == mission.robot.mass_kg
    assert loaded.wheelbase_m == mission.robot.wheelbase_m
    assert loaded.wire == presets.load("wire", "gs-7x3.15")
    assert mission.line.spans == load_ledger(tmp_path / "towers.csv").spans
    unloaded = make_mission(tmp_path, ROWS, line_model="unloaded")
    assert type(unloaded.line) is LineSection
    assert unloaded.line == load_ledger(tmp_path / "towers.csv")
    # the reference example stays on the paper's model (the README's table)
    assert type(load_mission(REFERENCE).line) is LineSection


def test_bad_line_model_and_wire_are_rejected_with_a_clear_message(tmp_path: Path) -> None:
    with pytest.raises(ParameterError) as err:
        make_mission(tmp_path, ROWS, line_model="loadd")
    text = str(err.value)
    assert "line_model = 'loadd'" in text
    assert "did you mean 'loaded'" in text
    assert "loaded, unloaded" in text
    with pytest.raises(ParameterError, match="line_model"):
        make_mission(tmp_path, ROWS, line_model=1)
    with pytest.raises(ParameterError, match=r"unknown wire preset 'gs-7x3\.1'"):
        make_mission(tmp_path, ROWS, wire="gs-7x3.1")
    with pytest.raises(ParameterError, match="line_mode"):  # a misspelt key, as every key
        make_mission(tmp_path, ROWS, line_mode="loaded")


def test_a_wheelbase_the_loaded_span_cannot_take_is_a_parameter_error(tmp_path: Path) -> None:
    # the shortest span a ledger takes, 10 m: a quarter is 2.5 m < a 3 m wheelbase
    rows = [("1", 10.0, 300.0), ("2", None, 300.0)]
    from linewalk.core.params import presets

    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    assert "wheelbase_m = 0.60" in base
    (tmp_path / "robot.toml").write_text(base.replace("wheelbase_m = 0.60", "wheelbase_m = 3.0"))
    with pytest.raises(ParameterError, match=r"line_model = 'loaded': wheelbase_m = 3\.0"):
        make_mission(tmp_path, rows, robot="robot.toml")
    unloaded = make_mission(tmp_path, rows, robot="robot.toml", line_model="unloaded")
    assert type(unloaded.line) is LineSection


# --- 2. one source -------------------------------------------------------------------------------


def test_every_consumer_asks_the_missions_line(loaded_reference, monkeypatch) -> None:
    mission = loaded_reference
    line = mission.line
    ledger = line.unloaded
    dt = mission.drivetrain()
    # the supervisor, its preview and its envelope (the check before departure builds the same)
    setup = controller_setup(mission, 38.0)
    supervised = build_controller("paper", setup)
    assert supervised.supervisor.line is line
    assert supervised.inner.preview_line is line
    env = supervised.supervisor.envelope
    edges = segment_edges_m(line, 10.0)
    mids = 0.5 * (edges[:-1] + edges[1:])
    want = line.profile(mids).slope_angle_rad
    braking = env.braking
    assert np.allclose(env.slope_angle_rad[braking], want[braking], atol=1e-12)
    # the loaded slope, not the ledger's: steeper at the towers
    assert env.slope_angle_rad.min() < ledger.profile(mids).slope_angle_rad.min() - math.radians(
        0.5
    )
    # the allocator's route
    optimal = build_controller("optimal", setup)
    route = optimal.inner.allocator.route
    route_mids = route.start_m + 0.5 * route.length_m
    assert np.allclose(route.slope_angle_rad, line.profile(route_mids).slope_angle_rad, atol=0)
    # the offline planner's route
    from linewalk.control.optimal import offline

    seen = []
    real = offline.build_route

    def spy(line_arg, *args, **kwargs):
        seen.append(line_arg)
        return real(line_arg, *args, **kwargs)

    monkeypatch.setattr(offline, "build_route", spy)
    with pytest.raises(RuntimeError, match="spied"):
        monkeypatch.setattr(offline, "segment_table", _raise_spied)
        offline.offline_optimum(mission, 2.0)
    assert seen == [line] and seen[0] is line
    # the plant: what the robot measures is the loaded line's slope where it is
    plant = SimulatedPlant(dt, line, 38.0, 0.3)
    for _ in range(40):
        m = plant.step(0.0, 0.5, Command(Mode.BRAKE, front_current_a=1.0, rear_duty=0.5))
    assert m.slope_angle_rad == line.geometry_at(plant.state.position_m)[2]
    assert m.slope_angle_rad < ledger.geometry_at(plant.state.position_m)[2] - 1e-3


def _raise_spied(*args, **kwargs):
    raise RuntimeError("spied")


# --- 3. per wheel --------------------------------------------------------------------------------


def test_the_plants_servo_split_follows_each_wheels_slope(loaded_reference) -> None:
    mission = loaded_reference
    line = mission.line
    dt = mission.drivetrain()
    robot = mission.robot
    plant = SimulatedPlant(dt, line, 38.0, 0.5)  # at tower 114, at 0.5 m/s
    plant.step(0.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5))
    last = plant.last
    share = last.wheel_force_front_n / (last.wheel_force_front_n + last.wheel_force_rear_n)
    mid = 0.5 * 0.5 * 0.5  # the step's mid-point
    front, rear = line.wheel_slopes_at(mid)
    assert abs(front - rear) > math.radians(0.25)  # the kinks under the wheels, near the tower
    slope = line.geometry_at(mid)[2]
    total = last.wheel_force_front_n + last.wheel_force_rear_n
    rolling = robot.rolling_resistance_coefficient * robot.mass_kg * 9.80665 * math.cos(slope)
    args = (robot.mass_kg, front, total - rolling, robot.wheelbase_m)
    nf, nr = normal_loads_n(*args, robot.centre_of_mass_below_wire_m, rear_slope_angle_rad=rear)
    assert share == pytest.approx(nf / (nf + nr), rel=1e-9)
    nf1, nr1 = normal_loads_n(robot.mass_kg, slope, total - rolling, robot.wheelbase_m, 0.015)
    assert abs(nf / (nf + nr) - nf1 / (nf1 + nr1)) > 1e-5  # one slope would split otherwise


def test_normal_loads_on_their_own_slopes_by_hand() -> None:
    # 40 kg, front on 10°, rear on 12°, 30 N forward at the wire, 0.6 m wheelbase, 15 mm drop
    nf, nr = normal_loads_n(40.0, math.radians(10.0), 30.0, 0.6, 0.015, math.radians(12.0))
    half = 20.0 * 9.80665
    assert nf == pytest.approx(half * math.cos(math.radians(10.0)) + 0.75, rel=1e-12)
    assert nr == pytest.approx(half * math.cos(math.radians(12.0)) - 0.75, rel=1e-12)


# --- 4. energy -----------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["servo", "paper", "optimal"])
def test_energy_audit_closes_on_the_loaded_reference(loaded_reference, strategy: str) -> None:
    result = simulate(loaded_reference, strategy)
    audit = result.audit
    for name, flows in (("run", audit.total), *audit.per_span):
        residual = EnergyAudit.residual_percent(flows)
        assert abs(residual) <= AUDIT_TOLERANCE_PERCENT, name
        assert abs(residual) <= 0.05, name  # as on the unloaded line (docs/models.md)
    # from tower to tower the wire gives back what it stored, but for what it holds with the
    # wheels either side of a tower (measured: ≤ 0.52 J a span, 0.003 J over the run, against
    # 8-22 kJ of potential energy a span); mid-span it holds ≈ 0.3 kJ (docs/models.md)
    assert abs(audit.total.wire_stored_j) <= 0.1
    for name, flows in audit.per_span:
        assert abs(flows.wire_stored_j) <= 2.0, name
    towers = loaded_reference.line.tower_arc_positions_m
    for a, b in itertools.pairwise(towers):
        assert loaded_reference.line.wire_energy_at(0.5 * (a + b)) > 200.0


def test_energy_audit_closes_on_a_loaded_generated_line(tmp_path: Path) -> None:
    from linewalk.core.line import generate as gen

    rng = np.random.default_rng(7)
    spans = gen.random_spans(rng, 3, 15.0)
    robot = gen.robot_variant(presets.load("robot", "default"), mass_kg=58.0)
    mission = generated_mission(spans, robot, 30.0, "baseline")
    assert isinstance(mission.line, LoadedSection)
    result = simulate(mission)
    for name, flows in (("run", result.audit.total), *result.audit.per_span):
        assert abs(EnergyAudit.residual_percent(flows)) <= AUDIT_TOLERANCE_PERCENT, name


# --- 5. the unloaded limit -----------------------------------------------------------------------


def test_unloaded_runs_are_unchanged_by_the_wiring(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        m, th, f = rng.uniform(20, 80), rng.uniform(-0.6, 0.6), rng.uniform(-200, 200)
        a, h = rng.uniform(0.3, 1.0), rng.uniform(0.0, 0.05)
        assert normal_loads_n(m, th, f, a, h, rear_slope_angle_rad=th) == normal_loads_n(
            m, th, f, a, h
        )
    mission = make_mission(tmp_path, ROWS, line_model="unloaded")
    line = mission.line
    for s in np.linspace(0.0, line.total_arc_length_m, 50).tolist():
        slope = line.geometry_at(s)[2]
        assert line.wheel_slopes_at(s) == (slope, slope)
        assert line.wire_energy_at(s) == 0.0
    result = simulate(mission, "paper")
    assert result.audit.total.wire_stored_j == 0.0


def test_a_weightless_robot_on_the_loaded_line_runs_as_on_the_unloaded(tmp_path: Path) -> None:
    unloaded = make_mission(tmp_path, ROWS, line_model="unloaded")
    weightless = LoadedSection.build(
        unloaded.line, 0.0, unloaded.robot.wheelbase_m, presets.load("wire", "gs-7x3.15")
    )
    loaded = dataclasses.replace(unloaded, line=weightless)
    # the one difference: the wheels rest on the catenary's slopes 0.3 m either side
    # (Δθ = 0.3 m / c ≈ 1.1e-4 rad), where the unloaded model puts both on the middle's; the
    # servo split moves by that (servo drive throughout, measured: 0.6 mK at most)
    a, b = simulate(unloaded, "servo"), simulate(loaded, "servo")
    assert len(a.signals["time_s"]) == len(b.signals["time_s"])
    for name, tol in (
        ("position_m", 1e-9),
        ("slope_angle_deg", 1e-9),
        ("elevation_m", 1e-9),
        ("winding_temperature_front_c", 2e-3),
        ("winding_temperature_rear_c", 2e-3),
    ):
        assert np.allclose(a.signals[name], b.signals[name], rtol=0, atol=tol), name
    assert abs(b.audit.total.wire_stored_j) < 1e-6
    # the paper's strategy switches on thresholds, which amplify that (measured: 44 mK)
    a, b = (simulate(m, "paper").summary() for m in (unloaded, loaded))
    for key in (
        "peak_winding_temperature_front_c",
        "peak_winding_temperature_rear_c",
        "max_abs_winding_temperature_difference_k",
    ):
        assert b[key] == pytest.approx(a[key], abs=0.1), key
    assert b["energy_to_battery_wh"] == pytest.approx(a["energy_to_battery_wh"], rel=5e-3)


def test_a_weightless_robots_table_is_the_ledger_catenary_to_rounding() -> None:
    """The unloaded limit of the table the missions ride (issue 15: "reproduces today's
    catenary exactly"): every output is the ledger's value plus a change that vanishes with
    the mass, so a weightless robot's table is the ledger's catenary to rounding (measured:
    1.4e-12 m, and the wire energy 3e-9 J)."""
    ledger = load_ledger(ROOT / "examples" / "reference-114-119-towers.csv")
    weightless = LoadedSection.build(ledger, 0.0, 0.6, presets.load("wire", "gs-7x3.15"))
    towers = ledger.tower_arc_positions_m
    positions = np.concatenate(
        [np.linspace(0.0, ledger.total_arc_length_m, 3001), towers, np.array(towers[1:-1]) - 1e-9]
    )
    for s in positions.tolist():
        got, want = weightless.geometry_at(s), ledger.geometry_at(s)
        assert got[0] == want[0]
        assert got[1:] == pytest.approx(want[1:], rel=0, abs=1e-10)
        assert abs(weightless.wire_energy_at(s)) < 1e-6
        if all(abs(s - t) > 0.3 + 1e-6 for t in towers):  # both wheels on the span: its slopes
            wheels = (ledger.geometry_at(s + 0.3)[2], ledger.geometry_at(s - 0.3)[2])
            assert weightless.wheel_slopes_at(s) == pytest.approx(wheels, rel=0, abs=1e-10)


def test_the_check_sees_the_steepest_climb_where_the_front_wheel_reaches_a_tower() -> None:
    """On a loaded line the robot's slope is steepest just before its front wheel reaches a
    tower (the wire between it and the tower is pulled down by both wheels) and jumps there
    (`slope_jumps_m`); the envelope of the check before departure counts both sides of every
    jump. Regression: fuzz seed 114's first two spans (46 kg): the climb to the second tower
    peaks at 13.9° 0.3 m before it (12.3° at the tower, 12.2° unloaded), beyond the drives; the
    run's drive shortfall there was in no listed stretch of the check (check_agreement)."""
    from linewalk.core.line import generate as gen
    from linewalk.running.planning.check import check_mission
    from linewalk.running.planning.verify import violations

    spans, robot, ambient = gen.random_case(114)
    mission = generated_mission(spans[:2], robot, ambient, "paper")
    line = mission.line
    tower = line.tower_arc_positions_m[1]
    half = 0.5 * robot.wheelbase_m
    assert tower - half in line.slope_jumps_m and tower + half in line.slope_jumps_m
    peak = line.geometry_at(tower - half - 1e-6)[2]
    assert peak > line.geometry_at(tower - 1e-6)[2] + math.radians(1.0)
    result = simulate(mission)
    check = check_mission(mission, run=result)
    assert violations(mission, result, check) == []
    stretch = next(s for s in check.stretches if s.start_m < tower - half < s.end_m + 1e-6)
    assert stretch.kind == "cannot_proceed" and "climb of 13.9°" in stretch.reason
    # the unloaded wire has no jump between the towers
    assert make_unloaded(mission).line.slope_jumps_m == ()


def make_unloaded(mission):
    return dataclasses.replace(mission, line=mission.line.unloaded)
