"""The kernel is generated from the models' own source (issue 12, "every equation once"): the
namespace rewriting, the generated module holding each models function's text, and the
compiled functions equal to the Python ones to rounding (numba evaluates a power with an
integer exponent by multiplication, Python by pow(): the last bit may differ, 1e-14 relative
is asked)."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

pytest.importorskip("numba")

from linewalk.control.estimation.estimators import steady_winding_from_flange_c
from linewalk.core.mission import load_mission
from linewalk.core.models import battery, channels, gearhead, motor, robot, sensors, thermal
from linewalk.running.batch.engine import kernel
from linewalk.running.batch.generate import float_source
from linewalk.running.plant import motion

ROOT = Path(__file__).resolve().parents[2]

#: the models' functions the kernel calls (directly or through another)
MODEL_FUNCTIONS = (
    thermal.step,
    thermal.linear2_step,
    thermal.system_matrices,
    channels.chopper_waveform,
    channels.chopper_duty_for_mean,
    channels.chopper_duty_for_rms_a,
    channels.front_current_limit_a,
    channels.front_max_power_current_a,
    channels.converter_zero_power_current_a,
    channels.charge_limited_current_a,
    channels.rear_rms_from_mean_a,
    channels.battery_current_for_power_a,
    channels.servo_drive_current_limit_a,
    gearhead.braking_force_n,
    gearhead.braking_current_a,
    motor.winding_resistance_ohm,
    robot.resistive_force_n,
    robot.normal_loads_n,
    battery.open_circuit_voltage_v,
    battery.energy_between_j,
    sensors.lag_update,
    sensors.quantise,
)


def test_namespace_is_bound_to_math():
    text = float_source(channels.converter_output_power_w)
    assert "namespace" not in text and "ops." not in text
    assert "max(back_emf - forward_voltage_v, 0.0)" in text
    shape = float_source(channels.chopper_shape)
    assert "if True:" in shape  # the float branch is the one taken
    assert "math.expm1(" in shape


def test_the_kernel_holds_each_models_function_as_written():
    source = kernel().source
    for fn in MODEL_FUNCTIONS:
        assert float_source(fn) in source, fn.__qualname__


def test_compiled_functions_equal_the_models_to_rounding():
    k = kernel().module
    rng = random.Random(4)
    net = load_mission(ROOT / "examples" / "reference-114-119.toml").drivetrain().rear.thermal
    cnet = k.ThermalNetwork(*(getattr(net, f) for f in k.ThermalNetwork._fields))
    for _ in range(200):
        tw, ts, i, h = (
            rng.uniform(20, 140),
            rng.uniform(20, 90),
            rng.uniform(0, 6),
            rng.choice((0.5, 5.0, 600.0)),
        )
        assert same(
            tuple(k.step(cnet, tw, ts, i, 38.0, h, 0.2)),
            vars_of(thermal.step(net, tw, ts, i, 38.0, h, 0.2)),
        )
        u, tau = rng.uniform(0, 1), rng.uniform(1e-5, 1e-2)
        assert same(
            tuple(k.chopper_waveform(u, tau, 5e-5)),
            vars_of(channels.chopper_waveform(u, tau, 5e-5)),
        )
        m = rng.uniform(0, 1)
        assert k.chopper_duty_for_mean(m, tau, 5e-5, 0.98) == channels.chopper_duty_for_mean(
            m, tau, 5e-5, 0.98
        )
        rms, peak = rng.uniform(0, 5), rng.uniform(0, 8)
        assert k.chopper_duty_for_rms_a(
            rms, peak, tau, 5e-5, 0.98
        ) == channels.chopper_duty_for_rms_a(rms, peak, tau, 5e-5, 0.98)
        emf, r = rng.uniform(0, 30), rng.uniform(0.2, 2)
        args = (emf, r, 0.05, 0.7, 0.05, 8.0)
        assert same(k.front_current_limit_a(*args), channels.front_current_limit_a(*args))
        args2 = (emf, r, 0.7, 0.05, 0.9, rng.uniform(10, 400))
        assert same(k.charge_limited_current_a(*args2), channels.charge_limited_current_a(*args2))
        slope = rng.uniform(-0.4, 0.4)
        assert same(
            k.resistive_force_n(40.0, slope, 0.3, 0.01, 0.1, 1.2),
            robot.resistive_force_n(40.0, slope, 0.3, 0.01, 0.1, 1.2),
        )
        v0, a0, beta = rng.uniform(0, 1), rng.uniform(-2, 2), rng.choice((0.0, rng.uniform(0, 5)))
        assert same(tuple(k.exp_motion(v0, a0, beta, 0.5)), motion.exp_motion(v0, a0, beta, 0.5))
        assert same(k.quantise(tw, 0.0625), sensors.quantise(tw, 0.0625))


def test_the_estimators_mapping_is_compiled_from_its_source():
    assert float_source(steady_winding_from_flange_c) in kernel().source


def same(a, b) -> bool:
    a, b = (a, b) if isinstance(a, tuple) else ((a,), (b,))
    return len(a) == len(b) and all(
        x == pytest.approx(y, rel=1e-14, abs=1e-300) for x, y in zip(a, b, strict=True)
    )


def vars_of(record):
    return tuple(getattr(record, name) for name in record.__slots__)
