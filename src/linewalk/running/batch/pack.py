"""Scenarios into the kernel's arrays: one parameter and state row per scenario, a span table
per line, an envelope table per scenario, a noise stream per (seed, noise level); and which
scenarios the kernel covers."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from linewalk.control.assemble import estimator_name, mission_envelope
from linewalk.control.braking import BrakingModel
from linewalk.control.safety.envelope import EnvelopeMap, Means
from linewalk.control.safety.resistor_guard import HYSTERESIS_K as RESISTOR_HYSTERESIS_K
from linewalk.control.safety.supervisor_records import preview_heating_k
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.line.loaded.section import LoadedSection
from linewalk.core.mission import Mission
from linewalk.core.models.battery import open_circuit_voltage_v
from linewalk.core.models.thermal import time_constants_s
from linewalk.core.params.records import BrakeChopperParams
from linewalk.core.params.safety import SupervisorParams
from linewalk.running.batch import layout as L
from linewalk.running.batch.scenario import Scenario, scenario_mission

__all__ = ["KERNEL_STRATEGIES", "Packed", "kernel_reason", "pack"]

KERNEL_STRATEGIES = {
    "servo": L.STRATEGY_SERVO,
    "baseline": L.STRATEGY_BASELINE,
    "paper": L.STRATEGY_PAPER,
}
#: the kernel's step budget: three times the section at the slower working speed plus four
#: hours of stops (a run beyond it goes to the reference simulator)
BUDGET_LENGTHS = 3.0
BUDGET_STOPS_S = 4 * 3600.0
#: events a scenario may raise in the kernel
EVENT_CAPACITY = 256


def resistor_handback_c(chopper: BrakeChopperParams, supervisor: SupervisorParams) -> float:
    """The brake resistor's temperature [°C] at which the kernel hands a run back to the
    reference: the supervisor's resistor guard (not in the kernel) begins at the limit less
    its front margin on its estimate; the hysteresis below that covers the estimate's error."""
    return (
        chopper.resistor_max_temperature_c
        - supervisor.brake_resistor_front_margin_k
        - RESISTOR_HYSTERESIS_K
    )


def kernel_reason(mission: Mission, strategy: str, envelope: EnvelopeMap | None = None) -> str:
    """Why the kernel does not cover this run ("" if it does)."""
    if strategy not in KERNEL_STRATEGIES:
        return f"strategy {strategy!r} (the kernel runs {', '.join(KERNEL_STRATEGIES)})"
    est = estimator_name(strategy, mission.config.estimator)
    if est != "paper-mapping":
        return f"estimator {est!r} (the kernel runs the paper's mapping)"
    if getattr(mission, "plant", None) is not None:
        return "a [plant] robot apart from the controller's (the kernel runs one robot)"
    if mission.config.weather is not None:
        return "a [weather] table (the kernel runs one constant ambient in still air)"
    robot = getattr(mission, "robot", None)
    if robot is not None and robot.brake_chopper.resistance_follows_temperature:
        return "a brake resistor whose resistance follows its temperature (the kernel keeps R_25)"
    if envelope is not None and bool(np.any(envelope.means >= int(Means.BEYOND))):
        return "a stretch beyond the robot (cannot_proceed: the supervisor halts before it)"
    return ""


@dataclass
class Packed:
    """The kernel's inputs for a batch, and what turns its outputs back into results."""

    items: list[tuple[int, Scenario]]
    P: np.ndarray
    X: np.ndarray
    #: per line: a row per span, then (a loaded line) its loaded table (:mod:`.line_kernel`)
    lines: np.ndarray
    line_of: np.ndarray
    nspans: np.ndarray
    envs: np.ndarray
    nsegs: np.ndarray
    noises: np.ndarray
    noise_of: np.ndarray
    span_names: list[list[str]] = field(default_factory=list)
    missions: list[Mission] = field(default_factory=list)
    envelopes: list[EnvelopeMap] = field(default_factory=list)
    """each scenario's envelope (its events' details name its stretches)"""

    def line(self, k: int) -> np.ndarray:
        """Line ``k`` as the kernel's functions take it (:mod:`.line_kernel`)."""
        return self.lines[k]


def _lookup_table(line: Any) -> list[float]:
    """The loaded line's table (:mod:`linewalk.core.line.loaded.lookup`); empty for the ledger's
    catenary."""
    if isinstance(line, LoadedSection):
        return line.loaded.lookup_table
    return []


def _line_table(line: Any) -> np.ndarray:
    rows = np.zeros((len(line.spans), L.L_SIZE))
    if isinstance(line, LoadedSection):
        rows[:, L.L_LOADED] = 1.0
        rows[:, L.L_HALF_WHEELBASE] = 0.5 * line.loaded.wheelbase_m
    for i, s in enumerate(line.spans):
        rows[i, L.L_START_ARC] = s.start_arc_m
        rows[i, L.L_START_ELEV] = s.start_elevation_m
        rows[i, L.L_VERTEX_X] = s.vertex_x_m
        rows[i, L.L_C] = s.catenary_constant_m
        rows[i, L.L_HORIZONTAL] = s.horizontal_length_m
        rows[i, L.L_START_HORIZONTAL] = s.start_horizontal_m
    return rows


def _env_table(env: EnvelopeMap) -> np.ndarray:
    rows = np.zeros((len(env.start_m), L.V_SIZE))
    rows[:, L.V_START] = env.start_m
    rows[:, L.V_END] = env.end_m
    rows[:, L.V_MEANS] = env.limit_means
    rows[:, L.V_POWERED_FROM] = env.powered_from_c
    rows[:, L.V_UNPOWERED_MEANS] = env.unpowered_means
    rows[:, L.V_SPEED] = env.speed_m_per_s
    rows[:, L.V_BRAKING] = env.braking
    rows[:, L.V_RETURN_J] = env.return_energy_j
    rows[:, L.V_SPAN] = env.span_index
    return rows


def _motor(p: np.ndarray, prefix: str, unit: Any) -> None:
    net = unit.thermal
    for name, value in (
        ("K", unit.torque_constant_n_m_per_a),
        ("RREF", unit.resistance_ref_ohm),
        ("TREF", unit.reference_temperature_c),
        ("ALPHA", unit.temperature_coefficient_per_k),
        ("L", unit.inductance_h),
        ("TF", unit.friction_torque_n_m),
        ("TWMAX", unit.max_winding_temperature_c),
        ("R1", net.winding_housing_resistance_k_per_w),
        ("R2", net.housing_ambient_resistance_k_per_w),
        ("CW", net.winding_capacity_j_per_k),
        ("CS", net.housing_capacity_j_per_k),
    ):
        p[getattr(L, f"P_{prefix}_{name}")] = value
    if (net.resistance_ref_ohm, net.reference_temperature_c, net.temperature_coefficient_per_k) != (
        unit.resistance_ref_ohm,
        unit.reference_temperature_c,
        unit.temperature_coefficient_per_k,
    ):
        raise ValueError("the kernel's motor row holds one R(T) for the motor and its network")


def parameter_row(
    mission: Mission, strategy: str, ambient_c: float, h: float
) -> tuple[np.ndarray, BrakingModel]:
    """A scenario's parameter row (``P_`` columns) and the controller's braking model."""
    dt = mission.drivetrain()
    model = BrakingModel(dt, ambient_c)
    p = np.zeros(L.P_SIZE)
    _motor(p, "F", dt.front)
    _motor(p, "R", dt.rear)
    values = {**_robot_values(dt), **_run_values(mission, dt, model, strategy, ambient_c, h)}
    for name, value in values.items():
        p[getattr(L, f"P_{name}")] = value
    return p, model


def _robot_values(dt: Drivetrain) -> dict[str, float]:
    """The robot's columns of the parameter row (gearhead, body, battery, channels, sensor)."""
    robot = dt.robot
    b, conv, amp, chop, sensor = (
        robot.battery,
        robot.regen_converter,
        robot.servo_amplifier,
        robot.brake_chopper,
        robot.flange_sensor,
    )
    return {
        "G_RATIO": dt.gearhead.ratio,
        "G_EFF": dt.gearhead.efficiency,
        "G_BACK": dt.gearhead.back_driving_efficiency,
        "MASS": robot.mass_kg,
        "WHEEL_R": robot.wheel_radius_m,
        "M_EFF": dt.effective_mass_kg,
        "W_PER_V": dt.motor_speed_per_speed_rad_per_m,
        "K_DRAG": 0.5 * robot.air_density_kg_per_m3 * robot.drag_area_m2,
        "DRAG_AREA": robot.drag_area_m2,
        "RHO": robot.air_density_kg_per_m3,
        "ROLLING": robot.rolling_resistance_coefficient,
        "WHEELBASE": robot.wheelbase_m,
        "COM_BELOW": robot.centre_of_mass_below_wire_m,
        "AUX_W": robot.auxiliary_power_w,
        "DESCENT_V": robot.descent_speed_m_per_s,
        "SERVO_V": robot.servo_speed_m_per_s,
        "MAX_V": robot.max_speed_m_per_s,
        "ENC_MAX": robot.encoder_max_temperature_c,
        "CLAMP_V": robot.clamp.max_engage_speed_m_per_s,
        "B_CELLS": b.cells_in_series,
        "B_VE": b.cell_voltage_empty_v,
        "B_VF": b.cell_voltage_full_v,
        "B_RS": b.internal_resistance_ohm,
        "B_CAP": b.capacity_ah,
        "B_SOC0": b.initial_state_of_charge,
        "B_SOCMIN": b.min_state_of_charge,
        "B_SOCMAX": b.max_state_of_charge,
        "B_ICHG": b.max_charge_current_a,
        "C_VD": conv.forward_voltage_v,
        "C_RC": conv.conduction_resistance_ohm,
        "C_IMAX": conv.max_input_current_a,
        "C_EFF": conv.efficiency,
        "A_TAU": amp.speed_time_constant_s,
        "A_IMAX": amp.max_current_a,
        "A_EFF": amp.efficiency,
        "A_REGEN": float(amp.regenerative_braking),
        "Z_R": chop.resistance_ohm,
        "Z_FPWM": chop.pwm_frequency_hz,
        "Z_MAXDUTY": chop.max_duty,
        "ZR_RTH": chop.resistor_thermal_resistance_k_per_w,
        "ZR_C": chop.resistor_heat_capacity_j_per_k,
        "S_TAU": sensor.time_constant_s,
        "S_PERIOD": sensor.sample_period_s,
        "S_RES": sensor.resolution_k,
    }


def _run_values(
    mission: Mission, dt: Drivetrain, model: BrakingModel, strategy: str, ambient_c: float, h: float
) -> dict[str, float]:
    """The run's columns of the parameter row (limits, supervisor, paper rule, strategy, ambient,
    step, budgets, ratings, the line)."""
    cfg = mission.config
    robot, line = dt.robot, mission.line
    min_speed = min(robot.descent_speed_m_per_s, robot.servo_speed_m_per_s)
    max_steps = math.ceil(cfg.simulation.max_time_s / h)
    budget_s = BUDGET_LENGTHS * line.total_arc_length_m / min_speed + BUDGET_STOPS_S
    return {
        "FLANGE_STOP": cfg.safety.flange_stop_c,
        "FLANGE_RESUME": cfg.safety.flange_resume_c,
        "WIND_STOP": cfg.safety.winding_stop_c,
        "WIND_RESUME": cfg.safety.winding_resume_c,
        "SP_TOL": cfg.supervisor.speed_tolerance,
        "SP_PREVIEW": cfg.supervisor.preview_s,
        "SP_BOUND_MARGIN": cfg.supervisor.winding_bound_margin_k,
        "SP_UNPL_HOLD": cfg.supervisor.unplanned_hold_s,
        "SP_STALL": cfg.supervisor.stall_timeout_s,
        "SP_PROGRESS": cfg.supervisor.progress_m,
        "SP_STOP_PROGRESS": cfg.supervisor.stop_progress_m,
        "SP_RES_FACTOR": cfg.supervisor.battery_reserve_factor,
        "SP_RES_HOLD": cfg.supervisor.battery_reserve_hold_s,
        "PA_LIMIT": cfg.paper.temperature_difference_limit_k,
        "PA_RELEASE": cfg.paper.temperature_difference_release_k,
        "PA_RATE": cfg.paper.front_share_rate_per_s,
        "STRATEGY": KERNEL_STRATEGIES[strategy],
        "AMBIENT": ambient_c,
        "T0": ambient_c if cfg.initial_temperature_c is None else cfg.initial_temperature_c,
        "H": h,
        "MAX_STEPS": max_steps,
        "BUDGET": min(max_steps, math.ceil(budget_s / h)),
        "TOTAL_M": line.total_arc_length_m,
        "RATED_F": model.rated_front_a,
        "RATED_R": model.rated_rear_a,
        "BM_TAU": model.speed_time_constant_s,
        "RUNAWAY_F": dt.front.thermal.runaway_current_a(),
        "RUNAWAY_R": dt.rear.thermal.runaway_current_a(),
        "MS_WINDOW": math.exp(-h / time_constants_s(dt.front.thermal)[0]),
        "N_SPANS": len(line.spans),
        "ZR_HANDBACK": resistor_handback_c(robot.brake_chopper, cfg.supervisor),
    }


def initial_state(p: np.ndarray, mission: Mission) -> np.ndarray:
    """A scenario's state row at the start (the plant, estimator, controller, supervisor and
    watch as the simulator builds them)."""
    x = np.zeros(L.X_SIZE)
    t0 = p[L.P_T0]
    span, elevation, slope, _ = mission.line.geometry_at(0.0)
    for name in ("TWF", "TSF", "TWR", "TSR", "LAGF", "LAGR"):
        x[getattr(L, f"X_{name}")] = t0
    x[L.X_CLAMPED] = 1.0
    x[L.X_LAST_MODE] = L.MODE_HOLD  # the recorder's first row: the plant's StepFlows() (hold)
    x[L.X_SOC] = p[L.P_B_SOC0]
    x[L.X_LAST_VOLT] = open_circuit_voltage_v(
        p[L.P_B_SOC0], int(p[L.P_B_CELLS]), p[L.P_B_VE], p[L.P_B_VF]
    )
    for name in (
        "SAMPF",
        "SAMPR",
        "FLANGE_F",
        "FLANGE_R",
        "PP_SHARE",
        "W_LAST_STOP",
        "BOUND",
        "HELD_BOUND",
    ):
        x[getattr(L, f"X_{name}")] = math.nan
    for name in ("SAMPTF", "SAMPTR", "UNPL_UNTIL", "W_FURTHEST"):
        x[getattr(L, f"X_{name}")] = -math.inf
    x[L.X_TBR] = t0
    for name in ("PEAK_TWF", "PEAK_TWR", "PEAK_TSF", "PEAK_TSR", "PEAK_TBR"):
        x[getattr(L, f"X_{name}")] = -math.inf
    x[L.X_GEO_SPAN], x[L.X_GEO_ELEV], x[L.X_GEO_SLOPE] = span, elevation, slope
    x[L.X_WIRE_J] = mission.line.wire_energy_at(0.0)
    return x


def noise_stream(seed: int, noise_std_k: float, count: int) -> np.ndarray:
    """The plant's flange-noise draws, random.Random(seed).gauss(0, σ) in their order."""
    rng = random.Random(seed)
    return np.array([rng.gauss(0.0, noise_std_k) for _ in range(count)])


def _line_key(line: Any) -> bytes:
    """A line by its content (scenarios that travelled through pickling share it too): its
    spans, towers and loaded table (which the robot's weight and wheelbase and the wire make)."""
    tables = np.asarray(_lookup_table(line), dtype=float).tobytes()
    return _line_table(line).tobytes() + "|".join(line.tower_ids).encode("utf-8") + tables


def _envelope_robot(mission: Mission) -> str:
    """The robot as the envelope sees it: its charge at the start does not enter the envelope
    (forces, speeds and the energy to drive back), so designs differing only in it share one."""
    data = mission.robot.model_dump()
    data["battery"].pop("initial_state_of_charge")
    return repr(sorted(data.items()))


def _envelope_key(mission: Mission, line_key: bytes, ambient: float) -> tuple[Any, ...]:
    """What a scenario's envelope depends on: scenarios that share it share one map."""
    return (
        line_key,
        _envelope_robot(mission),
        mission.front_motor.model_dump_json(),
        mission.rear_motor.model_dump_json(),
        mission.gearhead.model_dump_json(),
        mission.config.supervisor.model_dump_json(),
        ambient,
    )


def _line_arrays(
    lines: dict[bytes, tuple[int, Any]],
) -> tuple[np.ndarray, np.ndarray, dict[int, list[str]]]:
    """The lines' table rows (a loaded line's lookup table after its spans' rows), each line's
    row count and its span names, by the line's index."""
    max_spans = max((len(line.spans) for _, line in lines.values()), default=1)
    tables = {k: _lookup_table(line) for k, line in lines.values()}
    flat = max((len(t) for t in tables.values()), default=0)
    rows_needed = max_spans + -(-flat // L.L_SIZE)
    line_arr = np.zeros((max(len(lines), 1), rows_needed, L.L_SIZE))
    nspans = np.ones(max(len(lines), 1), dtype=np.int64)
    names: dict[int, list[str]] = {}
    for k, line in lines.values():
        table = _line_table(line)
        line_arr[k, : len(table)] = table
        nspans[k] = len(table)
        if isinstance(line, LoadedSection):
            at = max_spans * L.L_SIZE
            line_arr[k, 0, L.L_TABLE] = at
            line_arr[k].reshape(-1)[at : at + len(tables[k])] = tables[k]
        ids = line.tower_ids
        names[k] = [f"#{ids[i]}-#{ids[i + 1]}" for i in range(len(ids) - 1)]
    return line_arr, nspans, names


def _envelope_arrays(envs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The scenarios' envelope tables padded to one length, and each one's segment count."""
    max_seg = max((len(e) for e in envs), default=1)
    env_arr = np.zeros((len(envs), max_seg, L.V_SIZE))
    nsegs = np.ones(len(envs), dtype=np.int64)
    for j, e in enumerate(envs):
        env_arr[j, : len(e)] = e
        nsegs[j] = len(e)
    return env_arr, nsegs


def pack(items: list[tuple[int, Scenario]]) -> tuple[Packed, list[tuple[int, Scenario, str]]]:
    """The kernel's arrays for the scenarios it covers, and the others with the reason."""
    rows, states, envs, line_keys, noise_keys = [], [], [], [], []
    kept: list[tuple[int, Scenario]] = []
    missions: list[Mission] = []
    envelopes: list[EnvelopeMap] = []
    others: list[tuple[int, Scenario, str]] = []
    lines: dict[bytes, tuple[int, Any]] = {}
    noises: dict[tuple[int, float], int] = {}
    env_cache: dict[tuple[Any, ...], EnvelopeMap] = {}
    noise_len = 0
    for index, s in items:
        mission = scenario_mission(s)
        strategy = s.strategy_name
        why = kernel_reason(mission, strategy)
        if why:
            others.append((index, s, why))
            continue
        h, ambient = s.time_step_s, s.ambient_temperature_c
        p, model = parameter_row(mission, strategy, ambient, h)
        line_key = _line_key(mission.line)
        key = _envelope_key(mission, line_key, ambient)
        env = env_cache.get(key)
        if env is None:
            env = env_cache[key] = mission_envelope(mission, model)
        why = kernel_reason(mission, strategy, env)
        if why:
            others.append((index, s, why))
            continue
        p[L.P_N_SEG] = len(env.start_m)
        sup = mission.config.supervisor
        top_speed = float(env.speed_m_per_s.max()) * (1.0 + sup.speed_tolerance)
        p[L.P_SP_PREVIEW_HEAT] = preview_heating_k(model.dt, ambient, top_speed, sup.preview_s + h)
        lines.setdefault(line_key, (len(lines), mission.line))
        sensor = mission.robot.flange_sensor
        nk = (mission.config.simulation.seed, sensor.noise_std_k)
        noises.setdefault(nk, len(noises))
        noise_len = max(noise_len, 2 * math.ceil(p[L.P_BUDGET] * h / sensor.sample_period_s + 2))
        rows.append(p)
        states.append(initial_state(p, mission))
        envs.append(_env_table(env))
        line_keys.append(lines[line_key][0])
        noise_keys.append(noises[nk])
        kept.append((index, s))
        missions.append(mission)
        envelopes.append(env)
    n = len(kept)
    line_arr, nspans, names = _line_arrays(lines)
    env_arr, nsegs = _envelope_arrays(envs)
    noise_arr = np.zeros((max(len(noises), 1), noise_len))
    for (seed, std), k in noises.items():
        noise_arr[k] = noise_stream(seed, std, noise_len)
    packed = Packed(
        kept,
        np.array(rows).reshape(n, L.P_SIZE),
        np.array(states).reshape(n, L.X_SIZE),
        line_arr,
        np.array(line_keys, dtype=np.int64),
        nspans,
        env_arr,
        nsegs,
        noise_arr,
        np.array(noise_keys, dtype=np.int64),
        [names[k] for k in line_keys],
        missions,
        envelopes,
    )
    return packed, others
