"""The compiled kernel: building it (:mod:`.generate` over the kernel modules and the models'
functions they call), running packed scenarios on it, and turning its arrays into
:class:`BatchResult` rows; the scenarios it does not cover or hands back run on the reference
simulator, with the reason."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from linewalk.control.safety.supervisor_records import escalation_detail, preview_worst
from linewalk.core import event_details as details
from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models.thermal import ThermalNetwork
from linewalk.core.units import joules_to_wh
from linewalk.core.vocabulary import RUN_EVENT_KINDS, EventKind
from linewalk.running.batch import kernel_run
from linewalk.running.batch import layout as L
from linewalk.running.batch.generate import CompiledModule, compile_functions
from linewalk.running.batch.pack import EVENT_CAPACITY, Packed, pack
from linewalk.running.batch.reference import run_reference
from linewalk.running.batch.scenario import BatchResult, Scenario
from linewalk.running.batch.substitutes import repeated_eigenvalue_step
from linewalk.running.plant.records import EnergyFlows
from linewalk.running.sim.result import ENDINGS, EnergyAudit

__all__ = ["HANDED_BACK", "event_detail", "kernel", "run_kernel", "run_packed"]


#: why the kernel handed a run back (X_STATUS)
HANDED_BACK = {
    L.STATUS_HALT: "the supervisor halts it (cannot_proceed: no progress or stops at its limits)",
    L.STATUS_BATTERY_RESERVE: "the supervisor halts it (battery_reserve)",
    L.STATUS_BUDGET: "longer than the kernel's step budget",
    L.STATUS_EVENTS: f"more than {EVENT_CAPACITY} events",
    L.STATUS_NOT_FINITE: "a temperature that is not finite",
    L.STATUS_RESISTOR: (
        "the brake resistor nears the supervisor's guard (control/safety/resistor_guard.py,"
        " not in the kernel)"
    ),
}
_KERNEL: CompiledModule | None = None


def kernel() -> CompiledModule:
    """The compiled kernel (built on first use; numba's cache keeps it across processes)."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = compile_functions(
            [kernel_run.run_all, kernel_run.run_one],
            {"_linear2_step_expm": repeated_eigenvalue_step},
            records_of=[ThermalNetwork, MotorUnit],
            parallel=("run_all",),
        )
    return _KERNEL


def run_packed(packed: Packed, traces: bool = False) -> dict[str, np.ndarray]:
    """Run packed scenarios on the kernel; its output arrays."""
    n = packed.P.shape[0]
    nsp = int(packed.nspans.max())
    S = np.zeros((n, nsp, L.S_SIZE))
    for col in (L.S_PEAK_TWF, L.S_PEAK_TWR, L.S_PEAK_TSF, L.S_PEAK_TSR, L.S_MAX_DIFF):
        S[:, :, col] = -math.inf
    EV = np.zeros((n, EVENT_CAPACITY, L.EVENT_FIELDS))
    rows = int(packed.P[:, L.P_BUDGET].max()) + 1 if traces and n else 0
    TR = np.full((n, rows, kernel_run.T_SIZE), math.nan)
    FL = np.zeros((n, L.E_SIZE))
    X = packed.X.copy()
    if n:
        kernel().run_all(
            packed.P,
            X,
            packed.lines,
            packed.line_of,
            packed.nspans,
            packed.envs,
            packed.nsegs,
            packed.noises,
            packed.noise_of,
            S,
            EV,
            TR,
            FL,
        )
    return {"X": X, "S": S, "EV": EV, "TR": TR}


def _flows(row: np.ndarray) -> EnergyFlows:
    return EnergyFlows(*(float(v) for v in row[: L.E_SIZE]))


def _result(packed: Packed, j: int, out: dict[str, np.ndarray], traces: bool) -> BatchResult:
    index, scenario = packed.items[j]
    x, s = out["X"][j], out["S"][j]
    names = packed.span_names[j]
    per_span = [_flows(s[k]) for k in range(len(names))]
    total = EnergyFlows()
    for f in per_span:
        total.add(f)
    recovered = tuple(float(s[k, L.S_RECOVERED]) for k in range(len(names)))
    audit = EnergyAudit(total, tuple(zip(names, per_span, strict=True)), recovered)
    events = _events(packed, j, out["EV"][j], int(x[L.X_N_EVENTS]))
    summary = _summary(packed, j, x, audit, events)
    spans = _spans(s, audit, events)
    signals = None
    if traces:
        tr = out["TR"][j][: int(x[L.X_STEPS]) + 1]
        signals = {name: tr[:, col] for name, col in _TRACE_COLUMNS}
    return BatchResult(index, scenario.name, "kernel", summary, spans, signals=signals)


#: the kernel's trace columns by the reference's signal names
_TRACE_COLUMNS = (
    ("time_s", kernel_run.T_TIME),
    ("position_m", kernel_run.T_POS),
    ("speed_m_per_s", kernel_run.T_SPEED),
    ("winding_temperature_front_c", kernel_run.T_TWF),
    ("winding_temperature_rear_c", kernel_run.T_TWR),
    ("housing_temperature_front_c", kernel_run.T_TSF),
    ("housing_temperature_rear_c", kernel_run.T_TSR),
    ("state_of_charge", kernel_run.T_SOC),
    ("mode_code", kernel_run.T_MODE),
    ("estimated_winding_temperature_front_c", kernel_run.T_EST_WF),
    ("estimated_winding_temperature_rear_c", kernel_run.T_EST_WR),
)


def _events(packed: Packed, j: int, ev: np.ndarray, count: int) -> list[dict[str, Any]]:
    """Scenario ``j``'s first ``count`` event rows as the reference's event records."""
    scenario, names = packed.items[j][1], packed.span_names[j]
    events: list[dict[str, Any]] = []
    stop_s = math.nan  # when the last thermal stop began
    for e in ev[:count]:
        kind = RUN_EVENT_KINDS[int(e[1])]
        if kind is EventKind.THERMAL_STOP:
            stop_s = float(e[0])
        events.append(
            {
                "step": round(float(e[0]) / scenario.time_step_s),
                "kind": str(kind),
                "time_s": float(e[0]),
                "position_m": float(e[2]),
                "span": names[int(e[3])],
                "detail": event_detail(packed, j, kind, e, stop_s),
            }
        )
    return events


def _summary(
    packed: Packed, j: int, x: np.ndarray, audit: EnergyAudit, events: list[dict[str, Any]]
) -> dict[str, Any]:
    """The run's summary, as the reference's ``SimulationResult.summary()``."""
    scenario, total = packed.items[j][1], audit.total
    kinds = [e["kind"] for e in events]
    end = float(x[L.X_T])
    stops = [e["time_s"] for e in events if e["kind"] == EventKind.THERMAL_STOP]
    resumes = [e["time_s"] for e in events if e["kind"] == EventKind.THERMAL_RESUME]
    stop_time = 0.0
    for i, t in enumerate(stops):
        stop_time += (resumes[i] if i < len(resumes) else end) - t
    return {
        "mission": packed.missions[j].config.name,
        "strategy": scenario.strategy_name,
        "ambient_temperature_c": scenario.ambient_temperature_c,
        "step_s": scenario.time_step_s,
        "completed": EventKind.MISSION_COMPLETE in kinds,
        "peak_winding_temperature_front_c": float(x[L.X_PEAK_TWF]),
        "peak_winding_temperature_rear_c": float(x[L.X_PEAK_TWR]),
        "peak_housing_temperature_front_c": float(x[L.X_PEAK_TSF]),
        "peak_housing_temperature_rear_c": float(x[L.X_PEAK_TSR]),
        "peak_brake_resistor_temperature_c": float(x[L.X_PEAK_TBR]),
        "max_abs_winding_temperature_difference_k": float(x[L.X_MAX_DIFF]),
        "final_abs_winding_temperature_difference_k": float(abs(x[L.X_TWF] - x[L.X_TWR])),
        "energy_to_battery_wh": joules_to_wh(audit.recovered_j),
        "battery_charge_stored_wh": joules_to_wh(total.battery_stored_j),
        "battery_charge_drawn_wh": joules_to_wh(total.battery_discharged_j),
        "energy_dissipated_brake_resistor_wh": joules_to_wh(total.brake_resistor_j),
        "potential_energy_released_wh": joules_to_wh(total.potential_released_j),
        "thermal_stop_count": len(stops),
        "thermal_stop_time_s": stop_time,
        "mission_time_s": end,
        "final_state_of_charge": float(x[L.X_SOC]),
        "energy_audit_residual_percent": EnergyAudit.residual_percent(total),
        "event_counts": {str(k): kinds.count(k) for k in RUN_EVENT_KINDS if k in kinds},
        "end": next((k for k in reversed(kinds) if k in ENDINGS), ""),
        "events": events,
    }


def finite(value: float) -> float:
    return float(value) if math.isfinite(value) else math.nan


def _spans(s: np.ndarray, audit: EnergyAudit, events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each span's audit row with its peaks, largest ΔT, time and thermal stops."""
    spans = []
    for k, row in enumerate(audit.to_dict()["per_span"]):
        peaks = {
            f"peak_{name}": finite(s[k, col])
            for name, col in (
                ("winding_temperature_front_c", L.S_PEAK_TWF),
                ("winding_temperature_rear_c", L.S_PEAK_TWR),
                ("housing_temperature_front_c", L.S_PEAK_TSF),
                ("housing_temperature_rear_c", L.S_PEAK_TSR),
            )
        }
        stops = [e for e in events if e["kind"] == EventKind.THERMAL_STOP]
        spans.append(
            {
                "span_index": k,
                **row,
                **peaks,
                "max_abs_winding_temperature_difference_k": finite(s[k, L.S_MAX_DIFF]),
                "time_in_span_s": float(s[k, L.S_TIME]),
                "thermal_stop_count": sum(1 for e in stops if e["span"] == row["span"]),
            }
        )
    return spans


def event_detail(packed: Packed, j: int, kind: EventKind, e: np.ndarray, stop_s: float) -> str:
    """The ``detail`` the reference simulator writes for scenario ``j``'s event row ``e``,
    from the values the kernel kept in it (kernel_loop.emit) with the reference's own
    functions (linewalk.core.event_details, the supervisor's); ``stop_s``: when the last thermal
    stop began. "" for the kinds that have none (drive shortfall, battery full, mission
    complete)."""
    t, pos = float(e[0]), float(e[2])
    a, b, c = (float(v) for v in e[L.EVENT_VALUES : L.EVENT_VALUES + 3])
    p = packed.P[j]
    if kind is EventKind.THERMAL_STOP:  # the reason the safety rule kept (X_SAFETY_REASON)
        return details.FLANGE_LIMIT if a == L.STOP_FLANGE else details.WINDING_LIMIT
    if kind is EventKind.THERMAL_RESUME:  # the kernel's stops end by the hysteresis only
        return details.thermal_resume(t - stop_s, details.COOLED)
    if kind in _ONE_VALUE:
        return _ONE_VALUE[kind](a)
    if kind is EventKind.BRAKING_CAPACITY_SHORTFALL:
        return details.braking_shortfall(a, b)
    if kind in _MOTOR_LIMITS:
        return _motor_limit_detail(kind, p, a, b, c)
    if kind is EventKind.TIMEOUT:
        return details.timeout(packed.missions[j].config.simulation.max_time_s)
    if kind in (EventKind.POWERED_BRAKING, EventKind.ABOVE_RATING):
        env = packed.envelopes[j]
        k = env.index_at(pos)
        unplanned = c != 0.0
        bound = None if math.isnan(b) else b  # the supervisor's bound on the windings
        if not unplanned:  # the stretch of the worst means over the guard's preview
            k = preview_worst(env, k, pos, max(a, 0.0), p[L.P_SP_PREVIEW], bound)[1]
        return escalation_detail(env, unplanned, a, k, bound)
    return ""


#: the events whose detail is one function of the event's first value
_ONE_VALUE = {
    EventKind.OVERSPEED: details.overspeed,
    EventKind.BATTERY_EMPTY: details.battery_empty,
    EventKind.STALLED: details.stalled,
}
_MOTOR_LIMITS = (
    EventKind.WINDING_LIMIT_EXCEEDED,
    EventKind.ENCODER_LIMIT_EXCEEDED,
    EventKind.THERMAL_RUNAWAY,
)


def _motor_limit_detail(kind: EventKind, p: np.ndarray, a: float, b: float, c: float) -> str:
    """A motor's limit: the front's event is emitted before its edge flag (``c``) is raised,
    the rear's after the front's flag is set to where the front is now."""
    if kind is EventKind.WINDING_LIMIT_EXCEEDED:
        front = c == 0.0 and a > p[L.P_F_TWMAX]
        return details.winding_limit("front" if front else "rear", a if front else b)
    if kind is EventKind.ENCODER_LIMIT_EXCEEDED:
        front = c == 0.0 and a > p[L.P_ENC_MAX]
        return details.encoder_limit("front" if front else "rear", a if front else b)
    if c == 0.0 and math.sqrt(a) > p[L.P_RUNAWAY_F]:
        return details.thermal_runaway("front", math.sqrt(a), float(p[L.P_RUNAWAY_F]))
    return details.thermal_runaway("rear", math.sqrt(b), float(p[L.P_RUNAWAY_R]))


def run_kernel(
    items: list[tuple[int, Scenario]], traces: bool = False, strict: bool = False
) -> list[BatchResult]:
    """Run ``(index, scenario)`` pairs: on the kernel where it covers them, the others (and
    those it hands back) on the reference simulator with the reason (``strict``: raise
    instead). Results in the order of ``items``."""
    packed, others = pack(items)
    if strict and others:
        index, s, why = others[0]
        raise ValueError(f"scenario {index} ({s.name!r}): {why}")
    out = run_packed(packed, traces)
    results: dict[int, BatchResult] = {}
    for j, (index, scenario) in enumerate(packed.items):
        status = int(out["X"][j, L.X_STATUS])
        if status == L.STATUS_ENDED:
            results[index] = _result(packed, j, out, traces)
        else:
            if strict:
                raise ValueError(f"scenario {index} ({scenario.name!r}): {HANDED_BACK[status]}")
            others.append((index, scenario, HANDED_BACK[status]))
    for index, scenario, why in others:
        results[index] = run_reference(index, scenario, traces, why)
    return [results[index] for index, _ in items]
