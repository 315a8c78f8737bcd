"""Splitting the driving torque on climbs (``Command.servo_front_share``): the plant honours
it, the split model's currents and window are the plant's, the balancing law solves its
quadratic, and the allocator uses the split to pull the windings together on climbs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linewalk.control.optimal import (
    AllocatorParams,
    balancing_share,
    build_optimal_controller,
    servo_currents_a,
    servo_split,
)
from linewalk.core.interface import Command, Mode
from linewalk.core.models.robot import normal_loads_n
from linewalk.core.units import GRAVITY_M_PER_S2
from linewalk.running.plant.simulated import SimulatedPlant
from linewalk.running.sim.simulator import simulate


def climbing_plant(mission, speed: float = 0.5) -> tuple[SimulatedPlant, float]:
    """A plant at the steepest climbing point of the reference section, at ``speed``."""
    line = mission.line
    s = np.linspace(0.0, line.total_arc_length_m, 4000)
    slopes = line.profile(s).slope_angle_rad
    k = int(np.argmax(slopes))
    plant = SimulatedPlant(mission.drivetrain(), line, 25.0, 0.0, None, 1)
    plant.state.position_m = float(s[k])
    plant.state.speed_m_per_s = speed
    plant.geometry = line.geometry_at(float(s[k]))
    return plant, float(slopes[k])


def test_plant_honours_the_commanded_split(reference_mission):
    shares = {}
    for share in (math.nan, 0.3, 0.5, 0.7):
        plant, _ = climbing_plant(reference_mission)
        plant.step(
            0.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=share)
        )
        last = plant.last
        total = last.wheel_force_front_n + last.wheel_force_rear_n
        assert total > 0.0  # driving uphill
        shares[share if math.isfinite(share) else "default"] = last.wheel_force_front_n / total
    for share in (0.3, 0.5, 0.7):
        assert shares[share] == pytest.approx(share, abs=1e-9)
    # the default is the normal-load split: driving loads the front wheel a little
    robot = reference_mission.drivetrain().robot
    assert 0.5 < shares["default"] < 0.55
    # more front share, more front current, less rear
    currents = []
    for share in (0.3, 0.7):
        plant, _ = climbing_plant(reference_mission)
        plant.step(
            0.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=share)
        )
        currents.append((plant.last.current_front_a, plant.last.current_rear_a))
    assert currents[1][0] > currents[0][0] and currents[1][1] < currents[0][1]
    assert robot.servo_amplifier.max_current_a > max(max(c) for c in currents)


def test_saturated_drive_leaves_the_rest_to_the_other(reference_mission):
    """All of a steep climb's force commanded to the front: its amplifier saturates and the
    rear delivers the remainder, so the speed is still held."""
    plant, slope = climbing_plant(reference_mission)
    robot = plant.dt.robot
    plant.step(0.0, 0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.5, servo_front_share=1.0))
    last = plant.last
    amp = robot.servo_amplifier.max_current_a
    weight = robot.mass_kg * GRAVITY_M_PER_S2
    need = weight * math.sin(slope) + robot.rolling_resistance_coefficient * weight * math.cos(
        slope
    )
    if last.current_front_a < amp - 1e-9:
        pytest.skip("the front alone can drive this climb with this robot")
    assert last.wheel_force_rear_n > 0.0
    assert last.wheel_force_front_n + last.wheel_force_rear_n == pytest.approx(need, rel=0.05)


def test_split_model_matches_the_plant_and_its_window(reference_mission):
    dt = reference_mission.drivetrain()
    slope, speed, mu = math.radians(12.0), 0.5, 0.6
    split = servo_split(dt, slope, speed, mu)
    # at the nominal share the currents are the default-split currents
    assert split.currents_a(split.nominal) == pytest.approx(
        servo_currents_a(dt, slope, speed), rel=1e-12
    )
    # the window keeps adhesion and the amplifier's current limit, and touches one at each end
    robot = dt.robot
    amp = robot.servo_amplifier.max_current_a
    weight = robot.mass_kg * GRAVITY_M_PER_S2
    rolling = robot.rolling_resistance_coefficient * weight * math.cos(slope)
    force = (
        weight * math.sin(slope)
        + rolling
        + 0.5 * robot.air_density_kg_per_m3 * robot.drag_area_m2 * speed**2
    )
    nf, nr = normal_loads_n(
        robot.mass_kg, slope, force - rolling, robot.wheelbase_m, robot.centre_of_mass_below_wire_m
    )
    assert 0.0 <= split.lower < split.nominal < split.upper <= 1.0
    for share in (split.lower, split.upper):
        i1, i2 = split.currents_a(share)
        assert force * share <= mu * nf * (1 + 1e-9)
        assert force * (1 - share) <= mu * nr * (1 + 1e-9)
        assert abs(i1) <= amp * (1 + 1e-9) and abs(i2) <= amp * (1 + 1e-9)
    i1_hi, _ = split.currents_a(split.upper)
    _, i2_lo = split.currents_a(split.lower)
    assert math.isclose(force * split.upper, mu * nf, rel_tol=1e-9) or math.isclose(
        i1_hi, amp, rel_tol=1e-9
    )
    assert math.isclose(force * (1 - split.lower), mu * nr, rel_tol=1e-9) or math.isclose(
        i2_lo, amp, rel_tol=1e-9
    )


def test_balancing_share_solves_its_quadratic():
    # d(s) = d_free + gf·(r1·(a0 + a1 s)² + p0f) − gr·(r2·(b0 + b1 s)² + p0r)
    args = {
        "d_free": 1.5,
        "gf": 0.3,
        "gr": 0.3,
        "r1": 0.35,
        "r2": 0.36,
        "p0f": 0.3,
        "p0r": 0.3,
        "a0": 0.1,
        "a1": 4.0,
        "b0": 4.1,
        "b1": -4.0,
        "nominal": 0.52,
    }

    def d_end(s: float) -> float:
        return (
            args["d_free"]
            + args["gf"] * (args["r1"] * (args["a0"] + args["a1"] * s) ** 2 + args["p0f"])
            - args["gr"] * (args["r2"] * (args["b0"] + args["b1"] * s) ** 2 + args["p0r"])
        )

    share = balancing_share(goal=0.8, split_lo=0.0, split_hi=1.0, **args)
    assert d_end(share) == pytest.approx(0.8, abs=1e-9)
    assert share < args["nominal"]  # front hotter: the front drives less
    # an unreachable goal: the window's edge that comes nearest
    edge = balancing_share(goal=-50.0, split_lo=0.2, split_hi=0.8, **args)
    assert edge == pytest.approx(0.2)


@pytest.mark.slow
def test_allocator_splits_climbs_to_pull_the_windings_together(reference_mission):
    """Same mission, 2 K bound, with and without the split: on the climbs the split moves the
    hotter motor's load to the cooler one, so the difference at the end of each climb is
    smaller, and the binding signal says so."""
    ambient = reference_mission.config.ambient_temperature_c
    runs = {}
    for split in (False, True):
        params = AllocatorParams(servo_split=split)
        c = build_optimal_controller(
            reference_mission, reference_mission.drivetrain(), ambient, params=params
        )
        runs[split] = simulate(reference_mission, "optimal", ambient_c=ambient, controller=c)
    s_on, s_off = runs[True].signals, runs[False].signals
    servo_on = s_on["mode_code"] == 1
    assert np.all(np.isnan(s_off["servo_front_share"][s_off["mode_code"] != 1]))
    moved = np.abs(s_on["servo_front_share"][servo_on] - np.nanmedian(s_off["servo_front_share"]))
    assert np.nanmax(moved) > 0.05  # the split is used
    assert "servo_split" in {str(b) for b in s_on["binding"]}
    # mean |ΔT| over the servo stretches is smaller with the split
    d_on = np.abs(s_on["winding_temperature_difference_k"])[servo_on]
    d_off = np.abs(s_off["winding_temperature_difference_k"])[s_off["mode_code"] == 1]
    assert d_on.mean() < d_off.mean()
    assert np.abs(s_on["winding_temperature_difference_k"]).max() <= 2.0
