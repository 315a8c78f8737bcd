"""The safety invariants of a run, checked on the plant's truth.

What the property-based tests and ``benchmarks/safety_fuzz.py`` assert on every generated case,
and what a user can assert on their own runs (:func:`violations`):

- ``speed``: the robot never exceeds 1.05 × its ``max_speed_m_per_s``;
- ``temperatures``: no winding above its motor's maximum, no housing (flange, encoder) above
  the encoder's limit, no brake resistor above its ``resistor_max_temperature_c``;
- ``energy_audit``: sources − sinks within 0.5 % of the energy exchanged
  (:meth:`linewalk.running.sim.result.EnergyAudit.exchanged_j`), for the run and every span;
- ``battery``: a run never ends with an empty battery (the reserve halts it first);
- ``check_agreement``: the check before departure (:mod:`linewalk.running.planning.check`) and the run
  agree — every braking shortfall, overspeed, stall, drive shortfall, powered braking, brake
  resistor escalation and halt of the run lies in a stretch the check lists, and every stretch
  the check lists as reached shows its means in the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from linewalk.core.interface import EventKind
from linewalk.core.mission import Mission
from linewalk.running.sim.result import EnergyAudit, SimulationResult

if TYPE_CHECKING:
    from linewalk.running.planning.check import CheckResult

INVARIANTS = ("speed", "temperatures", "energy_audit", "battery", "check_agreement")
SPEED_FACTOR = 1.05
AUDIT_TOLERANCE_PERCENT = 0.5
#: how far [m] an event may lie outside the listed stretch it belongs to (the supervisor looks
#: ``preview_s`` ahead, and halts ``stop_margin_m`` before a stretch)
POSITION_SLACK_M = 5.0

#: run events that only a listed stretch may explain, and the stretch kinds that explain them
EXPLAINED_BY = {
    EventKind.BRAKING_CAPACITY_SHORTFALL: ("powered_braking", "cannot_proceed"),
    EventKind.OVERSPEED: ("cannot_proceed",),
    EventKind.STALLED: ("cannot_proceed",),
    EventKind.DRIVE_CAPACITY_SHORTFALL: ("cannot_proceed",),
    EventKind.POWERED_BRAKING: ("powered_braking",),
    EventKind.CANNOT_PROCEED: ("cannot_proceed",),
    EventKind.BATTERY_RESERVE: ("battery_reserve",),
    EventKind.BRAKE_RESISTOR_HOT: ("brake_resistor_limit",),
}


@dataclass(frozen=True)
class Violation:
    invariant: str  # one of INVARIANTS
    detail: str


def violations(
    mission: Mission, result: SimulationResult, check: CheckResult | None = None
) -> list[Violation]:
    """Every invariant the run breaks (empty: none). ``check``: the check of the same mission,
    strategy and ambient, for the agreement invariant (skipped without it)."""
    out: list[Violation] = []
    s = result.signals
    robot = mission.robot
    top = float(np.max(s["speed_m_per_s"]))
    if top > SPEED_FACTOR * robot.max_speed_m_per_s:
        where = float(s["position_m"][int(np.argmax(s["speed_m_per_s"]))])
        out.append(
            Violation(
                "speed",
                f"{top:.3f} m/s at {where:.0f} m > {SPEED_FACTOR} × {robot.max_speed_m_per_s} m/s",
            )
        )
    for kind in (EventKind.WINDING_LIMIT_EXCEEDED, EventKind.ENCODER_LIMIT_EXCEEDED):
        for ev in result.events_of(kind):
            out.append(Violation("temperatures", f"{kind} at {ev.position_m:.0f} m: {ev.detail}"))
    resistor_c = float(np.max(s["brake_resistor_temperature_c"]))
    if resistor_c > robot.brake_chopper.resistor_max_temperature_c:
        where = float(s["position_m"][int(np.argmax(s["brake_resistor_temperature_c"]))])
        out.append(
            Violation(
                "temperatures",
                f"brake resistor {resistor_c:.1f} °C at {where:.0f} m > its limit "
                f"{robot.brake_chopper.resistor_max_temperature_c:g} °C",
            )
        )
    audit = result.audit
    for name, flows in (("run", audit.total), *audit.per_span):
        residual = EnergyAudit.residual_percent(flows)
        if not abs(residual) <= AUDIT_TOLERANCE_PERCENT:
            out.append(
                Violation(
                    "energy_audit",
                    f"{name}: residual {residual:.3f} % of {EnergyAudit.exchanged_j(flows):.0f} J",
                )
            )
    if result.events_of(EventKind.BATTERY_EMPTY):
        out.append(Violation("battery", "the battery ran empty"))
    if check is not None:
        out.extend(_agreement(result, check))
    return out


def _agreement(result: SimulationResult, check: CheckResult) -> list[Violation]:
    out = []
    for ev in result.events:
        kinds = EXPLAINED_BY.get(EventKind(ev.kind))
        if kinds is None:
            continue
        listed = [
            st
            for st in check.stretches
            if st.kind in kinds
            and st.start_m - POSITION_SLACK_M <= ev.position_m <= st.end_m + POSITION_SLACK_M
        ]
        if not listed:
            out.append(
                Violation(
                    "check_agreement",
                    f"{ev.kind} at {ev.position_m:.1f} m ({ev.detail}) is in no listed stretch",
                )
            )
    s = result.signals
    pos = s["position_m"]
    code = s["escalation_code"]
    ended = float(pos[-1])
    for st in check.stretches:
        if not st.reached or st.start_m > ended:
            continue
        inside = (pos >= st.start_m) & (pos <= min(st.end_m, ended))
        if st.kind in (EventKind.ABOVE_RATING, EventKind.POWERED_BRAKING):
            least = 1 if st.kind == EventKind.ABOVE_RATING else 2
            if inside.any() and not (code[inside] >= least).any():
                out.append(
                    Violation(
                        "check_agreement",
                        f"listed {st.kind} {st.start_m:.0f}-{st.end_m:.0f} m not seen in the run",
                    )
                )
        elif st.kind == EventKind.CANNOT_PROCEED:
            halts = [
                ev
                for ev in result.events_of(EventKind.CANNOT_PROCEED)
                if st.start_m - POSITION_SLACK_M - 1.0 <= ev.position_m <= st.start_m
            ]
            if not halts:
                out.append(
                    Violation(
                        "check_agreement",
                        f"listed cannot_proceed at {st.start_m:.0f} m: no halt before it",
                    )
                )
    return out
