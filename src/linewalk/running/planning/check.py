"""The check before departure: what a mission needs that the robot's unpowered braking alone
cannot give, and what it cannot do at all.

Two sources, one answer:

- the speed envelope (:mod:`linewalk.control.safety.envelope`), the same map the supervisor escalates
  by: stretches above the continuous rating, stretches that need powered braking and stretches
  no means holds (the robot halts before the first of them: ``cannot_proceed``). This part is
  physics at the envelope's conservative corner (1.1 × the reference speed; the servo means
  with the windings at their limit) and needs no simulation; whether unpowered braking holds
  a stretch is taken at the bound on the windings the twin run's supervisor used there (its
  estimate plus ``winding_bound_margin_k`` and the preview's heating; the limit without a
  twin run), so that the stretches listed are the escalations the run makes;
- a run of the digital twin with the mission's strategy: where the robot must pause to cool
  (``thermal_stop``, with the predicted peaks), whether the battery lasts (``battery_reserve``
  where it would not), where the rear chopper's brake resistor R_Z runs within the
  supervisor's ``brake_resistor_front_margin_k`` of its ``resistor_max_temperature_c`` or
  above it (``brake_resistor_limit``: the stretch where its guard moves braking to the front,
  brakes powered or stops; the twin's resistor temperature and the guard's events decide it),
  and the energy figures.

With a ``[weather]`` forecast the envelope keeps the design point (the worst of the forecast
over the mission's expected time, whenever the robot gets to a stretch within it), and the twin
runs in the forecast as a robot up to ``late_s`` late would meet it at the worst
(:func:`linewalk.core.weather.forecast.worst_within`; by default the expected time's allowance for
stops, :func:`forecast_lateness_s`): a robot slower than the twin reaches the afternoon's
sections later and hotter, and the check must not promise it a cool passage. docs/models.md
has the reasoning.

``linewalk check`` prints it and writes ``check.json``; the robot runtime runs it before it
moves, ``linewalk plan`` and ``linewalk simulate`` report it, and the benchmarks use it to
leave out what no strategy can do. Exit codes: :data:`EXIT_FEASIBLE` (0),
:data:`EXIT_NEEDS_HELP` (3: feasible only with powered braking, thermal stops or the brake
resistor's guard) and
:data:`EXIT_NOT_FEASIBLE` (4).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from linewalk.control.assemble import build_controller, controller_setup
from linewalk.control.safety.envelope import MEANS_NAMES, EnvelopeMap, Means, Stretch
from linewalk.core.interface import EventKind
from linewalk.core.mission import Mission
from linewalk.core.models.battery import energy_between_j
from linewalk.core.params.mission import run_ambient_c
from linewalk.core.units import joules_to_wh
from linewalk.core.vocabulary import Binding
from linewalk.core.weather.air import STOP_ALLOWANCE, MotorAir, expected_duration_s
from linewalk.core.weather.forecast import worst_within
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

if TYPE_CHECKING:
    import pandas as pd

EXIT_FEASIBLE = 0
EXIT_NEEDS_HELP = 3
EXIT_NOT_FEASIBLE = 4

#: stretch kinds, mildest first; the last three make a mission infeasible
#: ("encoder_limit": the air is at or above the robot's encoder limit, or the twin run
#: heats a flange past it)
KINDS = (
    "above_rating",
    "powered_braking",
    "thermal_stop",
    "brake_resistor_limit",
    "cannot_proceed",
    "battery_reserve",
    "encoder_limit",
)
NEEDS_HELP = frozenset({"powered_braking", "thermal_stop", "brake_resistor_limit"})
NOT_FEASIBLE = frozenset({"cannot_proceed", "battery_reserve", "encoder_limit"})


@dataclass(frozen=True)
class CheckStretch:
    """One stretch of the line that needs more than unpowered braking, or is beyond the robot."""

    start_m: float
    end_m: float
    span: str  # "#A-#B"
    kind: str  # one of KINDS
    reason: str
    reached: bool = True  # False: beyond a point where the robot halts first
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "start_m": round(self.start_m, 2),
            "end_m": round(self.end_m, 2),
            "span": self.span,
            "kind": self.kind,
            "reason": self.reason,
            "reached": self.reached,
            **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.data.items()},
        }


@dataclass(frozen=True)
class CheckResult:
    mission: str
    strategy: str
    ambient_c: float
    stretches: tuple[CheckStretch, ...]
    prediction: dict[str, Any]  # the twin run's figures (empty if it was not run)
    run: SimulationResult | None = None  # the twin run itself (not exported)
    #: with a ``[plant]`` robot (``--plant-robot``): the same check's exit code with the plant
    #: the robot the controller believes (the datasheet), and the plant robot's name
    datasheet_exit_code: int | None = None
    plant_robot: str | None = None

    @property
    def feasible(self) -> bool:
        return not any(s.kind in NOT_FEASIBLE and s.reached for s in self.stretches)

    @property
    def exit_code(self) -> int:
        if not self.feasible:
            return EXIT_NOT_FEASIBLE
        if any(s.kind in NEEDS_HELP and s.reached for s in self.stretches):
            return EXIT_NEEDS_HELP
        return EXIT_FEASIBLE

    def of_kind(self, kind: str) -> list[CheckStretch]:
        return [s for s in self.stretches if s.kind == kind]

    def to_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "strategy": self.strategy,
            "ambient_temperature_c": self.ambient_c,
            "feasible": self.feasible,
            "exit_code": self.exit_code,
            "prediction": self.prediction,
            "stretches": [s.to_dict() for s in self.stretches],
            **(
                {"plant_robot": self.plant_robot, "datasheet_exit_code": self.datasheet_exit_code}
                if self.datasheet_exit_code is not None
                else {}
            ),
        }

    @property
    def worse_than_the_datasheet(self) -> bool:
        """The plant robot needs more than the datasheet robot (a higher exit code)."""
        return self.datasheet_exit_code is not None and self.exit_code > self.datasheet_exit_code

    def to_dataframe(self) -> pd.DataFrame:
        """One row per stretch: ``start_m``, ``end_m``, ``span``, ``kind`` (a categorical of
        :data:`KINDS`, mildest first), ``reason``, ``reached`` and the numbers behind it
        (``force_needed_n``, ``slope_deg``, …; empty where a kind has none). Needs pandas
        (the ``demo`` extra)."""
        import pandas as pd

        columns = ["start_m", "end_m", "span", "kind", "reason", "reached"]
        rows = [{c: getattr(s, c) for c in columns} | s.data for s in self.stretches]
        frame = pd.DataFrame(rows, columns=None if rows else columns)
        frame["kind"] = pd.Categorical(frame["kind"], categories=KINDS, ordered=True)
        return frame

    def lines(self) -> list[str]:
        """One printable line per stretch, then the verdict."""
        out = []
        for s in self.stretches:
            where = (
                f"{s.start_m:8.0f} m"
                if math.isclose(s.start_m, s.end_m)
                else f"{s.start_m:8.0f}-{s.end_m:.0f} m"
            )
            flag = "" if s.reached else " (not reached: the robot halts before)"
            out.append(f"{where:<18} {s.span:<14} {s.kind:<16} {s.reason}{flag}")
        verdict = {
            EXIT_FEASIBLE: "feasible",
            EXIT_NEEDS_HELP: "feasible only with powered braking or thermal stops",
            EXIT_NOT_FEASIBLE: "not feasible",
        }[self.exit_code]
        if self.exit_code == EXIT_NEEDS_HELP and any(
            s.reached for s in self.of_kind("brake_resistor_limit")
        ):
            verdict += " (and the brake resistor's guard: more to the front, powered braking)"
        out.append(f"verdict: {verdict}")
        if self.datasheet_exit_code is not None:
            out.append(self._plant_line())
        return out

    def _plant_line(self) -> str:
        """What the plant robot changes against the datasheet robot's check."""
        names = {
            EXIT_FEASIBLE: "feasible",
            EXIT_NEEDS_HELP: "needs help",
            EXIT_NOT_FEASIBLE: "not feasible",
        }
        on_sheet = names[self.datasheet_exit_code or EXIT_FEASIBLE]
        here = f"on the robot file (datasheet): {on_sheet} (exit {self.datasheet_exit_code}); "
        here += f"on the plant robot {self.plant_robot}: {names[self.exit_code]} (exit {self.exit_code})"
        if self.worse_than_the_datasheet:
            return here + f" - {on_sheet} on the datasheet but not on this robot"
        return here


def _span_name(mission: Mission, index: int) -> str:
    ids = mission.line.tower_ids
    return f"#{ids[index]}-#{ids[index + 1]}"


def forecast_lateness_s(mission: Mission) -> float:
    """How late the check allows the robot to be against its twin run [s]: the expected
    time's allowance beyond driving the line at the slower reference speed
    (:func:`linewalk.core.weather.air.expected_duration_s`)."""
    expected = expected_duration_s(mission.line, mission.robot)
    return expected * (STOP_ALLOWANCE - 1.0) / STOP_ALLOWANCE


def _twin_run(
    mission: Mission, strategy: str, ambient: float, ambient_c: float | None, late_s: float | None
) -> tuple[SimulationResult, float | None]:
    """The twin run the check takes its thermal and energy prediction from, and the lateness
    [s] its ``[weather]`` allowed for (None without one): with a ``[weather]``, the forecast's
    worst over ``late_s`` later (default :func:`forecast_lateness_s`)."""
    air = mission.motor_air(ambient_c)
    lateness = None
    if air is not None:
        lateness = forecast_lateness_s(mission) if late_s is None else late_s
        air = MotorAir(
            worst_within(air.weather, lateness),
            air.surface,
            robot_speed_cooling=air.robot_speed_cooling,
            offset_s=air.offset_s,
        )
    return simulate(mission, strategy, ambient_c=ambient, air=air), lateness


def _envelope_stretches(
    mission: Mission, found: list[Stretch], first_beyond: float, cutoff: float
) -> list[CheckStretch]:
    """The envelope's stretches above the rating as the check lists them; those before
    ``cutoff`` (where the robot stops for good) are reached, the first BEYOND one carries the
    halt point."""
    margin = mission.config.supervisor.stop_margin_m
    stretches = []
    for st in found:
        data: dict[str, Any] = {
            "slope_deg": st.steepest_slope_deg,
            "speed_m_per_s": st.speed_m_per_s,
            "force_needed_n": st.need_n,
            "force_within_rating_n": st.nominal_n,
            "force_unpowered_n": st.unpowered_n,
            "force_servo_n": st.servo_n,
        }
        if math.isfinite(st.winding_bound_c):
            data["winding_bound_c"] = st.winding_bound_c
        if math.isfinite(st.powered_from_c):
            data["powered_from_winding_c"] = st.powered_from_c
        if st.start_m == first_beyond:
            data["halt_m"] = max(first_beyond - margin, 0.0)
        reached = st.start_m < cutoff or st.start_m == first_beyond == cutoff
        stretches.append(
            CheckStretch(
                st.start_m,
                st.end_m,
                _span_name(mission, st.span_index),
                MEANS_NAMES[st.means],
                st.reason,
                reached,
                data,
            )
        )
    return stretches


def _envelope(
    mission: Mission,
    strategy: str,
    ambient: float,
    ambient_c: float | None,
    given: SimulationResult | None,
    run: SimulationResult | None,
) -> EnvelopeMap:
    """The envelope the check lists: a given run's (each segment's means at the bound on the
    windings its supervisor looked at it with), else the map at the forecast's design point
    where the mission has [weather], as the run's controllers, scheduled by the twin run's
    bounds (the windings' limit without a twin run, or where it never looked)."""
    if given is not None and given.envelope is not None:
        return given.envelope
    setup = controller_setup(mission, ambient, None, mission.motor_air(ambient_c), "check")
    env = build_controller(strategy, setup).supervisor.envelope
    twin = None if run is None else run.envelope
    if twin is not None and len(twin.start_m) == len(env.start_m):
        env = env.scheduled(twin.winding_bound_c)
    return env


def _encoder_stretch(mission: Mission, ambient: float) -> CheckStretch:
    """The whole line beyond the encoder: the flanges cannot cool below the air, so at an
    ambient at or above the encoder's limit every moment of the mission is beyond it, whatever
    the strategy."""
    encoder_c = mission.robot.encoder_max_temperature_c
    return CheckStretch(
        0.0,
        float(mission.line.total_arc_length_m),
        _span_name(mission, 0),
        "encoder_limit",
        f"ambient {ambient:g} °C is at or above the robot's encoder limit "
        f"(encoder_max_temperature_c = {encoder_c:g} °C): the flanges cannot be kept "
        "below it",
        data={"ambient_temperature_c": ambient, "encoder_max_temperature_c": encoder_c},
    )


def check_mission(
    mission: Mission,
    *,
    ambient_c: float | None = None,
    strategy: str | None = None,
    run: SimulationResult | None = None,
    simulate_run: bool = True,
    late_s: float | None = None,
) -> CheckResult:
    """Check ``mission`` with ``strategy`` (default: the mission's) at ``ambient_c``.

    ``run``: a simulation of the same mission, strategy and ambient to take the thermal and
    energy prediction from (else one is made when ``simulate_run``, with a ``[weather]`` in
    the forecast's worst over ``late_s`` [s] later: default :func:`forecast_lateness_s`, 0 for
    the forecast as it is)."""
    cfg = mission.config
    strategy = strategy or cfg.strategy
    ambient = run_ambient_c(cfg, ambient_c, "check_mission(ambient_c=...)")
    given = run
    lateness = None
    if run is None and simulate_run:
        run, lateness = _twin_run(mission, strategy, ambient, ambient_c, late_s)
    env = _envelope(mission, strategy, ambient, ambient_c, given, run)
    found = env.stretches(Means.ABOVE_RATING)
    first_beyond = min((st.start_m for st in found if st.means is Means.BEYOND), default=math.inf)
    cutoff = first_beyond  # the robot never gets past this
    if run is not None and run.events_of(EventKind.BATTERY_RESERVE):
        cutoff = min(cutoff, float(run.signals["position_m"][-1]))
    stretches = _envelope_stretches(mission, found, first_beyond, cutoff)
    too_hot = ambient >= mission.robot.encoder_max_temperature_c
    if too_hot:
        stretches.append(_encoder_stretch(mission, ambient))
    prediction: dict[str, Any] = {}
    if run is not None:
        from_run = _from_run(mission, run)
        if too_hot:  # told once, by the air
            from_run = [s for s in from_run if s.kind != "encoder_limit"]
        stretches.extend(from_run)
        prediction = _prediction(mission, run)
        if lateness is not None:
            prediction["forecast_lateness_s"] = lateness
    stretches.sort(key=lambda s: (s.start_m, KINDS.index(s.kind)))
    result = CheckResult(cfg.name, strategy, ambient, tuple(stretches), prediction, run)
    if mission.plant is None or given is not None or not simulate_run:
        return result
    # issue 22 item 4: the same check with the plant the robot the controller believes
    sheet = check_mission(
        dataclasses.replace(mission, plant=None),
        ambient_c=ambient_c,
        strategy=strategy,
        late_s=late_s,
    )
    return dataclasses.replace(
        result, datasheet_exit_code=sheet.exit_code, plant_robot=mission.robot_names()[1]
    )


def _from_run(mission: Mission, run: SimulationResult) -> list[CheckStretch]:
    """Thermal stops and a battery reserve halt of the twin run, as stretches."""
    s = run.signals
    out = []
    stops = run.events_of(EventKind.THERMAL_STOP)
    resumes = run.events_of(EventKind.THERMAL_RESUME)
    end = float(s["time_s"][-1])
    for i, ev in enumerate(stops):
        until = resumes[i].time_s if i < len(resumes) else end
        before = s["time_s"] <= ev.time_s
        out.append(
            CheckStretch(
                ev.position_m,
                ev.position_m,
                ev.span,
                "thermal_stop",
                f"{ev.detail.replace('_', ' ')}: stop and cool for {until - ev.time_s:.0f} s",
                data={
                    "stop_s": until - ev.time_s,
                    "peak_winding_c": float(
                        max(
                            s["winding_temperature_front_c"][before].max(),
                            s["winding_temperature_rear_c"][before].max(),
                        )
                    ),
                    "peak_housing_c": float(
                        max(
                            s["housing_temperature_front_c"][before].max(),
                            s["housing_temperature_rear_c"][before].max(),
                        )
                    ),
                },
            )
        )
    encoder_c = mission.robot.encoder_max_temperature_c
    for ev in run.events_of(EventKind.ENCODER_LIMIT_EXCEEDED)[:1]:
        out.append(
            CheckStretch(
                ev.position_m,
                ev.position_m,
                ev.span,
                "encoder_limit",
                f"{ev.detail} reaches the robot's encoder limit "
                f"(encoder_max_temperature_c = {encoder_c:g} °C) after {ev.time_s:.0f} s",
                data={"time_s": ev.time_s, "encoder_max_temperature_c": encoder_c},
            )
        )
    out.extend(_resistor_stretches(mission, run))
    for ev in run.events_of(EventKind.BATTERY_RESERVE):
        out.append(
            CheckStretch(
                ev.position_m,
                float(mission.line.total_arc_length_m),
                ev.span,
                "battery_reserve",
                ev.detail,
                data=dict(ev.data),
            )
        )
    return out


def _runs_of(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) row of each run of True in ``flags``."""
    edges = np.diff(np.concatenate(([0], flags.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def _resistor_stretches(mission: Mission, run: SimulationResult) -> list[CheckStretch]:
    """Where the twin's brake resistor runs within the guard's first margin of its limit (or
    above it), or the guard reshaped a command: one ``brake_resistor_limit`` stretch each."""
    s = run.signals
    limit_c = mission.robot.brake_chopper.resistor_max_temperature_c
    margin_k = mission.config.supervisor.brake_resistor_front_margin_k
    temperature = s["brake_resistor_temperature_c"]
    hot = (temperature >= limit_c - margin_k) | (s["binding"] == Binding.BRAKE_RESISTOR)
    out = []
    for first, last in _runs_of(hot):
        peak = float(temperature[first : last + 1].max())
        over = peak > limit_c
        out.append(
            CheckStretch(
                float(s["position_m"][first]),
                float(s["position_m"][last]),
                _span_name(mission, int(s["span_index"][first])),
                "brake_resistor_limit",
                f"the brake resistor reaches {peak:.1f} °C "
                + (f"above its limit {limit_c:g} °C" if over else f"(limit {limit_c:g} °C)")
                + f" for {float(s['time_s'][last] - s['time_s'][first]):.0f} s: more braking to"
                " the front, powered braking or a stop to cool it",
                data={"peak_brake_resistor_c": peak, "resistor_max_temperature_c": limit_c},
            )
        )
    return out


def _prediction(mission: Mission, run: SimulationResult) -> dict[str, Any]:
    summary = run.summary()
    b = mission.robot.battery

    usable = energy_between_j(
        b.min_state_of_charge,
        b.initial_state_of_charge,
        b.capacity_ah,
        b.cells_in_series,
        b.cell_voltage_empty_v,
        b.cell_voltage_full_v,
    )
    total = run.audit.total
    keys = (
        "completed",
        "peak_winding_temperature_front_c",
        "peak_winding_temperature_rear_c",
        "peak_housing_temperature_front_c",
        "peak_housing_temperature_rear_c",
        "peak_brake_resistor_temperature_c",
        "max_abs_winding_temperature_difference_k",
        "energy_to_battery_wh",
        "thermal_stop_count",
        "thermal_stop_time_s",
        "mission_time_s",
        "final_state_of_charge",
    )
    out = {k: summary[k] for k in keys}
    out["battery_energy_needed_wh"] = joules_to_wh(
        total.battery_discharged_j - total.battery_stored_j
    )
    out["battery_energy_usable_wh"] = joules_to_wh(usable)
    out["ended_at_m"] = float(run.signals["position_m"][-1])
    out["end"] = run.end
    return out
