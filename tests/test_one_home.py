"""One home per equation (issue 11): the math namespace, each consumer pinned to the models'
function, and a grep that finds each formula's characteristic expression once in src/."""

from __future__ import annotations

import random
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control import braking as braking_mod
from linewalk.control.braking import BrakingModel
from linewalk.control.estimation import estimators as estimators_mod
from linewalk.control.estimation import observer as observer_mod
from linewalk.control.estimation.observer import MotorFilter
from linewalk.control.optimal import build_optimal_controller
from linewalk.control.optimal import plan_state as plan_state_mod
from linewalk.control.optimal import predictor as predictor_mod
from linewalk.control.optimal.propagator import Propagator
from linewalk.core.interface import Command, Mode
from linewalk.core.mission import load_mission
from linewalk.core.models import channels, gearhead, motor, ops, thermal
from linewalk.core.params.estimation import ObserverTuning
from linewalk.running.plant import simulated as plant_mod
from linewalk.running.plant.simulated import SimulatedPlant, StepFlows

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "linewalk"


@pytest.fixture(scope="module")
def mission():
    return load_mission(ROOT / "examples" / "reference-114-119.toml")


# ----------------------------------------------------------------------------- namespace
def test_namespace_dispatch():
    ca = pytest.importorskip("casadi")
    assert ops.namespace(1.0, 2) is ops.FLOAT
    assert ops.namespace(np.float64(1.0)) is ops.FLOAT
    assert ops.namespace(1.0, np.array([1.0])) is ops.NUMPY
    assert ops.namespace(np.array([1.0]), ca.SX.sym("x")) is ops.CASADI
    assert ops.namespace(ca.MX.sym("x")) is ops.CASADI


def _casadi_eval(fn, args):
    ca = pytest.importorskip("casadi")
    syms = [ca.SX.sym(f"a{i}") for i in range(len(args))]
    out = fn(*syms)
    outs = out if isinstance(out, tuple) else (out,)
    f = ca.Function("f", syms, [ca.SX(o) for o in outs])
    res = f(*args)
    return tuple(float(v) for v in (res if isinstance(res, (tuple, list)) else [res]))


CHOPPER_CASES = [(u, r) for u in (0.0, 1e-5, 0.003, 0.2, 0.7, 0.98, 1.0) for r in (0.05, 0.4, 3.0)]


@pytest.mark.parametrize(("duty", "ratio"), CHOPPER_CASES)
def test_chopper_shape_same_for_float_numpy_casadi(duty, ratio):
    f = channels.chopper_shape(duty, ratio)
    n = channels.chopper_shape(np.array([duty]), np.array([ratio]))
    c = _casadi_eval(channels.chopper_shape, (duty, ratio))
    for a, b, s in zip(f, n, c, strict=True):
        assert float(b[0]) == a
        assert s == pytest.approx(a, rel=1e-12, abs=1e-15)


def test_front_channel_and_thermal_functions_same_on_symbols():
    rng = random.Random(3)
    for _ in range(20):
        emf, i, r, tw = (
            rng.uniform(0, 40),
            rng.uniform(0, 8),
            rng.uniform(0.2, 2),
            rng.uniform(20, 150),
        )
        args = (emf, i, r)
        assert _casadi_eval(
            lambda e, c, w: channels.converter_output_power_w(e, c, w, 0.7, 0.05, 0.9), args
        )[0] == pytest.approx(
            channels.converter_output_power_w(*args, 0.7, 0.05, 0.9), rel=1e-12, abs=1e-12
        )
        assert _casadi_eval(
            lambda e, w: channels.front_max_power_current_a(e, w, 0.7, 0.05), (emf, r)
        )[0] == pytest.approx(
            channels.front_max_power_current_a(emf, r, 0.7, 0.05), rel=1e-12, abs=1e-15
        )
        assert _casadi_eval(lambda t: motor.winding_resistance_ohm(t, 0.3, 25.0, 0.0039), (tw,))[
            0
        ] == pytest.approx(motor.winding_resistance_ohm(tw, 0.3, 25.0, 0.0039), rel=1e-14)


# ----------------------------------------------------------------------------- plant
def test_plant_thermal_step_is_models_thermal_step_bit_for_bit(mission):
    plant = SimulatedPlant(mission.drivetrain(), mission.line, 38.0)
    rng = random.Random(7)
    for _ in range(50):
        s = plant.state
        s.winding_front_c, s.housing_front_c = rng.uniform(20, 140), rng.uniform(20, 90)
        s.winding_rear_c, s.housing_rear_c = rng.uniform(20, 140), rng.uniform(20, 90)
        before = (s.winding_front_c, s.housing_front_c, s.winding_rear_c, s.housing_rear_c)
        out = StepFlows(current_rms_front_a=rng.uniform(0, 6), current_rms_rear_a=rng.uniform(0, 6))
        h, distance = rng.choice((0.1, 0.5, 2.0)), rng.uniform(0, 1.0)
        plant._thermal(out, h, distance)
        w = plant.dt.motor_speed_per_speed_rad_per_m * distance / h
        for unit, i, (tw, ts), got in (
            (
                plant.dt.front,
                out.current_rms_front_a,
                before[:2],
                (s.winding_front_c, s.housing_front_c),
            ),
            (
                plant.dt.rear,
                out.current_rms_rear_a,
                before[2:],
                (s.winding_rear_c, s.housing_rear_c),
            ),
        ):
            ref = thermal.step(unit.thermal, tw, ts, i, 38.0, h, unit.friction_torque_n_m * w)
            assert got == (ref.winding_temperature_c, ref.housing_temperature_c)


def test_plant_calls_the_channel_and_gear_functions(mission, monkeypatch):
    """The plant's names are the models' functions, and patching them changes the plant."""
    assert plant_mod.charge_limited_current_a is channels.charge_limited_current_a
    assert plant_mod.braking_force_n is gearhead.braking_force_n
    assert plant_mod.chopper_waveform is channels.chopper_waveform
    plant = SimulatedPlant(mission.drivetrain(), mission.line, 38.0, initial_speed_m_per_s=0.5)
    assert plant._charge_limited_current_a(30.0, 1.0) == pytest.approx(
        channels.charge_limited_current_a(
            30.0,
            1.0,
            plant.dt.robot.regen_converter.forward_voltage_v,
            plant.dt.robot.regen_converter.conduction_resistance_ohm,
            plant.dt.robot.regen_converter.efficiency,
            _p_max(plant),
        ),
        rel=0,
        abs=0,
    )
    monkeypatch.setattr(plant_mod, "charge_limited_current_a", lambda *a: 0.123)
    assert plant._charge_limited_current_a(30.0, 1.0) == 0.123


def _p_max(plant):
    from linewalk.core.models.battery import charge_acceptance_power_w

    b = plant.dt.robot.battery
    return charge_acceptance_power_w(
        plant._battery_ocv(),
        b.max_charge_current_a,
        b.internal_resistance_ohm,
        plant.dt.robot.auxiliary_power_w,
    )


# ----------------------------------------------------------------------------- observer
def test_observer_predict_is_the_exact_thermal_step(mission):
    dt = mission.drivetrain()
    rng = random.Random(11)
    for _ in range(30):
        tw, ts = rng.uniform(20, 140), rng.uniform(20, 90)
        f = MotorFilter(dt.rear, 20.0, ObserverTuning(), tw, ts, ts)
        i, p0, h = rng.uniform(0, 6), rng.uniform(0, 2), rng.choice((0.5, 5.0, 60.0))
        f.predict_mean(h, i, p0, 38.0)
        ref = thermal.step(dt.rear.thermal, tw, ts, i, 38.0, h, p0)
        assert f.x[0] == pytest.approx(ref.winding_temperature_c, rel=1e-12)
        assert f.x[1] == pytest.approx(ref.housing_temperature_c, rel=1e-12)


def test_observer_uses_models_transition_and_rear_rms(mission, monkeypatch):
    assert observer_mod.transition is thermal.transition
    assert observer_mod.rear_rms_from_mean_a is channels.rear_rms_from_mean_a
    f = MotorFilter(mission.drivetrain().front, 20.0, ObserverTuning(), 60.0, 50.0, 50.0)
    monkeypatch.setattr(thermal, "transition", lambda *a: (0.0, 0.0, 0.0, 0.0, 1.0, 2.0))
    f.predict_mean(1.0, 2.0, 0.0, 38.0)
    assert f.x[:2] == [1.0, 2.0]


def test_estimator_and_observer_rear_rms_agree(mission):
    """Both turn the measured mean into the RMS through rear_rms_from_mean_a."""
    dt = mission.drivetrain()
    est = estimators_mod.PaperMappingEstimator(dt)
    cmd = Command(mode=Mode.BRAKE, rear_duty=0.4)
    chop = dt.robot.brake_chopper
    loop = dt.rear.resistance_ohm(60.0) + chop.resistance_ohm
    wave = channels.chopper_waveform(0.4, dt.rear.inductance_h / loop, 1.0 / chop.pwm_frequency_hz)
    assert est._rms_rear(cmd, 2.0, 60.0) == channels.rear_rms_from_mean_a(2.0, wave)
    assert channels.rear_rms_from_mean_a(2.0, channels.ChopperWaveform(0.0, 0.0, 0.0)) == 2.0


# ----------------------------------------------------------------------------- braking
def test_braking_model_uses_the_gear_and_chopper_functions(mission, monkeypatch):
    model = BrakingModel(mission.drivetrain(), 38.0)
    dt = model.dt
    fps = gearhead.braking_force_per_shaft_torque_per_m(
        dt.gearhead.ratio, dt.gearhead.back_driving_efficiency, dt.robot.wheel_radius_m
    )
    assert model.front_force_for_current_n(3.0, True) == gearhead.braking_force_n(
        3.0, fps, dt.front.friction_torque_n_m, dt.front.torque_constant_n_m_per_a
    )
    assert model.front_current_for_force_a(200.0, True) == gearhead.braking_current_a(
        200.0, fps, dt.front.friction_torque_n_m, dt.front.torque_constant_n_m_per_a
    )
    monkeypatch.setattr(braking_mod, "chopper_duty_for_rms_a", lambda *a: 0.25)
    assert model._rear_duty_cap(2.0, 60.0)[0] in (0.25, dt.robot.brake_chopper.max_duty)


# ----------------------------------------------------------------------------- offline NLP
def test_offline_nlp_is_written_with_the_models_functions(tmp_path, monkeypatch):
    """The NLP calls the models' functions on CasADi symbols, and its solved trajectory is the
    float held-loss step of those functions (to the solver's tolerance)."""
    pytest.importorskip("casadi")
    from linewalk.control.optimal.offline import offline_optimum

    calls: dict[str, int] = {}

    def spy(module, name):
        real = getattr(module, name)

        def wrapper(*args, **kwargs):
            if ops.namespace(*args) is ops.CASADI:
                calls[name] = calls.get(name, 0) + 1
            return real(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)

    for module, name in (
        (channels, "chopper_shape"),
        (channels, "converter_output_power_w"),
        (channels, "regen_circuit_current_a"),
        (channels, "converter_zero_power_current_a"),
        (thermal, "held_loss_step"),
        (thermal, "heat_input_w"),
        (motor, "winding_resistance_ohm"),
        (gearhead, "braking_current_a"),
    ):
        spy(module, name)
    m = make_mission(
        tmp_path, [("A", 200.0, 200.0), ("B", None, 185.0)], ambient_temperature_c=38.0
    )
    res = offline_optimum(m, 38.0, 2.0, grid_m=20.0, max_iterations=200)
    assert set(calls) == {
        "chopper_shape",
        "converter_output_power_w",
        "regen_circuit_current_a",
        "converter_zero_power_current_a",
        "held_loss_step",
        "heat_input_w",
        "winding_resistance_ohm",
        "braking_current_a",
    }
    monkeypatch.undo()
    dt = m.drivetrain()
    route = res.route
    chop = dt.robot.brake_chopper
    x = [
        res.winding_temperature_front_c[0],
        res.housing_temperature_front_c[0],
        res.winding_temperature_rear_c[0],
        res.housing_temperature_rear_c[0],
    ]
    for k in range(len(route.start_m)):
        dur = float(route.duration_s[k])
        r1, r2 = dt.front.resistance_ohm(x[0]), dt.rear.resistance_ohm(x[2])
        if route.braking[k]:
            ratio = dt.rear.inductance_h * chop.pwm_frequency_hz / (r2 + chop.resistance_ohm)
            peak = float(route.emf_v[k]) / (r2 + chop.resistance_ohm)
            rms_sq = peak * peak * channels.chopper_shape(float(res.rear_duty[k]), ratio)[1]
        else:
            rms_sq = float(res.rear_mean_current_a[k]) ** 2
        p1 = thermal.heat_input_w(
            r1, float(res.front_current_a[k]) ** 2, float(route.no_load_loss_front_w[k])
        )
        p2 = thermal.heat_input_w(r2, rms_sq, float(route.no_load_loss_rear_w[k]))
        x[0], x[1] = thermal.held_loss_step(
            thermal.held_loss_coefficients(dt.front.thermal, dur), x[0], x[1], p1, 38.0
        )
        x[2], x[3] = thermal.held_loss_step(
            thermal.held_loss_coefficients(dt.rear.thermal, dur), x[2], x[3], p2, 38.0
        )
        assert x[0] == pytest.approx(res.winding_temperature_front_c[k + 1], abs=1e-5)
        assert x[3] == pytest.approx(res.housing_temperature_rear_c[k + 1], abs=1e-5)
        x = [
            res.winding_temperature_front_c[k + 1],
            res.housing_temperature_front_c[k + 1],
            res.winding_temperature_rear_c[k + 1],
            res.housing_temperature_rear_c[k + 1],
        ]


# ----------------------------------------------------------------------------- one home each
#: formula → characteristic expression (a regex); each must occur once in src/linewalk, in models/
FORMULAS = {
    "R(T) = R_ref·(1 + α·(T − T_ref))": r"1(\.0)? \+ [\w.]+ \* \([\w.]+ - [\w.]*(reference_temperature|tref)",
    "R(T) as r0 + r1·T": r"\(1\.0 - [\w.]*temperature_coefficient\w* \* [\w.]*reference_temperature",
    "two-node system matrix": r"\(1\.0 / r1 \+ 1\.0 / r2\) / cs",
    "2x2 matrix functions": r"\(e1 - e2\) / \(2\.0 \* q\)",
    "held-loss step": r"a11 \* \(?\w+( - \w+)?\)? \+ a12 \* ",
    "chopper waveform (closed form)": r"2\.0 \* ratio \* e1",
    # the Newton's first guess (its mean is the closed form's, pinned above)
    "chopper duty inversion (Newton)": r"sqrt\(q \* \(q \+ 2(\.0)?\)\)",
    "chopper duty for an RMS cap": r"math\.sqrt\([\w.]*rms_sq_per_peak_sq\) > ",
    "rear RMS from the mean": r"sqrt\([\w.]*rms_sq_per_peak_sq\) / [\w.]*mean_per_peak",
    "charge acceptance power": r"max_charge_current_a ?\*\* ?2",
    "charge-limited front current": r"4\.0 \* rc \* ",
    "converter output power": r"head \* current_a - |head \* i1 - ",
    "maximum-power current": r"/ \(2(\.0)? \* \([\w.]+ \+ [\w.]*(conduction_resistance|rc)",
    "eq. 13 circuit current": r"/ \([\w.]+ \+ [\w.]*(battery_internal_resistance|internal_resistance_ohm|_rs)\)",
    "force per shaft torque": r"ratio / \([\w.]*(back_driving_efficiency|eta_back)",
    "adhesion μ·N": r"(mu|adhesion_coefficient) \* max\(",
    "servo voltage limit": r"(0\.95|SERVO_VOLTAGE_SHARE) \* [\w.]*bus",
    "rolling resistance f·W·cos θ": r"(coefficient\w*|P_ROLLING\]) \* \(?[\w.]*weight\w* \* (math\.)?cos\(",
}

#: compositions and constants that are not leaf equations: each written once, in its own home
#: (the plant, the kernel, the allocator, the supervisor and the robot runtime call it)
COMPOSITIONS = {
    "the clamp-speed fraction": (
        r"CLAMP_SPEED_FRACTION = |\b0\.8 \* [\w.\[]*(clamp|CLAMP)",
        "core/params/safety.py",
    ),
    "the adhesion currents (both wheels' braking current within μ·N)": (
        r"braking_current_a\([\w.]*adhesion_limit_n\(",
        "control/optimal/limits.py",
    ),
}


def _flat(text: str) -> str:
    """The source with the formatter's line breaks inside brackets undone (one space for each
    run of whitespace, none just inside a bracket), so a pattern matches however it is wrapped."""
    text = re.sub(r"\s+", " ", text)
    return re.sub(r"([(\[]) | ([)\]])", r"\1\2", text)


def _sources():
    for path in sorted(SRC.rglob("*.py")):
        yield path, _flat(path.read_text(encoding="utf-8"))


@pytest.mark.parametrize("formula", sorted(FORMULAS))
def test_each_formula_is_written_once(formula):
    pattern = re.compile(FORMULAS[formula])
    hits = [
        f"{p.relative_to(SRC)} at character {m.start()}"
        for p, text in _sources()
        for m in pattern.finditer(text)
    ]
    assert len(hits) == 1, f"{formula}: {hits}"
    assert hits[0].startswith("core/models/"), hits


@pytest.mark.parametrize("composition", sorted(COMPOSITIONS))
def test_each_composition_is_written_once(composition):
    pattern, home = COMPOSITIONS[composition]
    hits = sorted({str(p.relative_to(SRC)) for p, text in _sources() if re.search(pattern, text)})
    assert hits == [home], f"{composition}: {hits}"


def test_the_composition_patterns_match_the_copies():
    """The patterns are not vacuous: each matches the copies as they were written inline."""
    copies = {
        "the clamp-speed fraction": "if clamped or abs(speed) <= 0.8 * p[P_CLAMP_V]:",
        "the adhesion currents (both wheels' braking current within μ·N)": (
            "adh_f = max(gearhead.braking_current_a(robot_model.adhesion_limit_n(mu, n_front), "
            "fps, tf1, k1), 0.0)"
        ),
    }
    for composition, text in copies.items():
        assert re.search(COMPOSITIONS[composition][0], _flat(text)), composition
    rolling = FORMULAS["rolling resistance f·W·cos θ"]
    assert re.search(rolling, "rolling = p[P_ROLLING] * weight * math.cos(slope)")
    assert re.search(rolling, "robot.rolling_resistance_coefficient * self._weight * math.cos(s)")


def test_the_patterns_match_their_own_formula():
    """The patterns are not vacuous: each matches the expression it stands for as written
    inline (the way the copies were)."""
    inline = {
        "R(T) = R_ref·(1 + α·(T − T_ref))": "r1 = rf0 * (1.0 + af * (tw1 - tref_f))",
        "held-loss step": "tw1 = ta + a11 * x1 + a12 * x2 + g1 * p1",
        "maximum-power current": "mpp = head / (2.0 * (r1 + self._rc))",
        "eq. 13 circuit current": "emf / (r1 + self._rs)",
        "force per shaft torque": "g.ratio / (g.back_driving_efficiency * robot.wheel_radius_m)",
        "adhesion μ·N": "lo = 1.0 - adhesion_coefficient * max(nr, 0.0)",
        "charge acceptance power": "p = ocv * i + b.internal_resistance_ohm * b.max_charge_current_a**2",
        "charge-limited front current": "disc = head * head - 4.0 * rc * p_max / conv.efficiency",
        "rear RMS from the mean": "i2 * math.sqrt(wave.rms_sq_per_peak_sq) / wave.mean_per_peak",
        "two-node system matrix": "[1.0 / (r1 * cs), -(1.0 / r1 + 1.0 / r2) / cs]",
    }
    for formula, text in inline.items():
        assert re.search(FORMULAS[formula], _flat(text)), formula


# ----------------------------------------------------------------------------- allocator
@pytest.fixture(scope="module")
def allocator(mission):
    ambient = mission.config.ambient_temperature_c
    return build_optimal_controller(mission, mission.drivetrain(), ambient).allocator


def test_allocator_step_coefficients_are_the_models_held_loss_coefficients(mission):
    """The propagator caches thermal.held_loss_coefficients (bit for bit), and they are the
    zero-order-hold discretisation of the network (scipy's expm, independently, to 1e-12)."""
    from scipy.linalg import expm

    for unit in (mission.drivetrain().front, mission.drivetrain().rear):
        prop = Propagator(unit)
        net = unit.thermal
        a11, a12, a21, a22, _, _ = thermal.system_matrices(net, 0.0, 0.0, 0.0)
        a = np.array([[a11, a12], [a21, a22]])
        b = np.array([1.0 / net.winding_capacity_j_per_k, 0.0])
        for dur in (0.3, 4.0, 37.5, 600.0):
            got = prop.coefficients(dur)
            assert tuple(got) == thermal.held_loss_coefficients(net, dur)
            phi = expm(a * dur)
            gamma = np.linalg.solve(a, (phi - np.eye(2)) @ b)
            ref = (*phi.ravel(), *gamma)
            assert got == pytest.approx(ref, rel=1e-12, abs=1e-15)


def test_allocator_prediction_of_a_servo_segment_is_the_models_step(allocator, monkeypatch):
    """One servo segment (default split) predicted by the allocator equals the held-loss step
    of the models' functions (R(T) at the start, heat input, held_loss_step), to 1e-12."""
    pred = allocator.predictor
    monkeypatch.setattr(pred, "p", pred.p.model_copy(update={"servo_split": False}))
    route = pred.route
    k = int(np.flatnonzero(~route.braking & (route.servo_current_front_a > 1.0))[0])
    dt, ta = pred.dt, pred.start.ambient_c
    state = [71.0, 55.0, 64.0, 52.0]
    trajectory: list[float] = []
    out = pred.rollout(k, [k, k + 1], [0.0], trajectory=trajectory, end=k + 1, state=list(state))
    dur = float(route.duration_s[k])
    expected = []
    for unit, (tw, ts), i, p0 in (
        (dt.front, state[:2], route.servo_current_front_a[k], route.no_load_loss_front_w[k]),
        (dt.rear, state[2:], route.servo_current_rear_a[k], route.no_load_loss_rear_w[k]),
    ):
        p = thermal.heat_input_w(
            motor.winding_resistance_ohm(
                tw,
                unit.resistance_ref_ohm,
                unit.reference_temperature_c,
                unit.temperature_coefficient_per_k,
            ),
            float(i) ** 2,
            float(p0),
        )
        coefficients = thermal.held_loss_coefficients(unit.thermal, dur)
        expected.append(thermal.held_loss_step(coefficients, tw, ts, p, ta))
    (tw1, ts1), (tw2, ts2) = expected
    assert out.max_winding_c == pytest.approx(max(tw1, tw2, 71.0), rel=1e-12)
    assert out.max_housing_c == pytest.approx(max(ts1, ts2, 55.0), rel=1e-12)
    assert trajectory == [pytest.approx(tw1 - tw2, rel=1e-12)]


def test_allocator_calls_the_models_functions(allocator, monkeypatch):
    """The predictor's and the plan start state's names are the models' functions, and
    patching them changes the prediction and the charge limit."""
    assert predictor_mod.held_loss_step is thermal.held_loss_step
    assert predictor_mod.heat_input_w is thermal.heat_input_w
    assert predictor_mod.front_max_power_current_a is channels.front_max_power_current_a
    assert predictor_mod.braking_current_a is gearhead.braking_current_a
    assert plan_state_mod.charge_limited_current_a is channels.charge_limited_current_a
    pred = allocator.predictor
    k = int(np.flatnonzero(pred.route.braking)[0])
    state = [60.0, 50.0, 60.0, 50.0]
    before = pred.rollout(k, [k, k + 1], [0.0], end=k + 1, state=list(state))
    monkeypatch.setattr(predictor_mod, "held_loss_step", lambda c, tw, ts, p, ta: (tw + 1.0, ts))
    after = pred.rollout(k, [k, k + 1], [0.0], end=k + 1, state=list(state))
    assert after.max_winding_c == 61.0 != before.max_winding_c
    monkeypatch.setattr(plan_state_mod, "charge_limited_current_a", lambda *a: 0.123)
    m = SimpleNamespace(state_of_charge=0.5, speed_m_per_s=0.5)
    assert allocator.start._charge_limit_a(m) == 0.123
