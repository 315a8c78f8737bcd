"""Simulation results: labelled signals over time, events with their location, energy audit."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from linewalk.core.units import joules_to_wh
from linewalk.core.vocabulary import RUN_EVENT_KINDS, EventKind
from linewalk.running.plant.simulated import EnergyFlows
from linewalk.running.sim.record import CODE_NAMES, SIGNAL_UNITS

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

#: Event kinds a run can report (one vocabulary with the supervisor and the robot runtime).
EVENT_KINDS = RUN_EVENT_KINDS
#: the kinds that end a run
ENDINGS = frozenset(
    {
        EventKind.MISSION_COMPLETE,
        EventKind.CANNOT_PROCEED,
        EventKind.BATTERY_RESERVE,
        EventKind.BATTERY_EMPTY,
        EventKind.STALLED,
        EventKind.TIMEOUT,
    }
)


@dataclass(frozen=True)
class Event:
    """Something that happened, where and when; ``data`` holds the numbers behind it (an
    escalation's force needed and available, and its cost once it has ended)."""

    kind: EventKind
    time_s: float
    position_m: float
    span: str  # e.g. "#115-#116"
    detail: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "kind": str(self.kind),
            "time_s": round(self.time_s, 3),
            "position_m": round(self.position_m, 3),
            "span": self.span,
            "detail": self.detail,
        }
        if self.data:
            out["data"] = {
                k: (round(v, 6) if isinstance(v, float) else v) for k, v in self.data.items()
            }
        return out


def _flows_wh(flows: EnergyFlows) -> dict[str, float]:
    return {
        f.name.removesuffix("_j") + "_wh": joules_to_wh(getattr(flows, f.name))
        for f in fields(flows)
    }


@dataclass(frozen=True)
class EnergyAudit:
    """Where the energy went, over the run and per span, and how well the balance closes."""

    total: EnergyFlows
    per_span: tuple[tuple[str, EnergyFlows], ...]
    recovered_per_span_j: tuple[float, ...]  # braking energy delivered to the battery bus

    @property
    def recovered_j(self) -> float:
        return sum(self.recovered_per_span_j)

    @staticmethod
    def exchanged_j(flows: EnergyFlows) -> float:
        """The gross energy the run exchanged with the wire and the battery [J]: potential
        energy released and gained, chemical energy drawn from and stored in the battery.
        The audit's normaliser: on a descending line the potential energy dominates it, on a
        climbing one the battery; the potential energy released alone (the normaliser before)
        is tiny on a climbing line and made a residual of a few hundred joules read as −56 %."""
        return (
            flows.potential_released_j
            + flows.potential_gained_j
            + flows.battery_discharged_j
            + flows.battery_stored_j
        )

    @staticmethod
    def residual_percent(flows: EnergyFlows) -> float:
        """(sources − sinks) as a percentage of the energy exchanged (:meth:`exchanged_j`);
        0 when nothing was exchanged."""
        exchanged = EnergyAudit.exchanged_j(flows)
        return 100.0 * (flows.sources_j() - flows.sinks_j()) / exchanged if exchanged > 0.0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "total": {
                **_flows_wh(self.total),
                "recovered_to_battery_wh": joules_to_wh(self.recovered_j),
                "residual_percent": self.residual_percent(self.total),
            },
            "per_span": [
                {
                    "span": name,
                    **_flows_wh(f),
                    "recovered_to_battery_wh": joules_to_wh(rec),
                    "residual_percent": self.residual_percent(f),
                }
                for (name, f), rec in zip(self.per_span, self.recovered_per_span_j, strict=True)
            ],
        }


@dataclass(frozen=True)
class SimulationResult:
    """Signals (name with unit → array, all the same length), events, audit and metadata."""

    signals: dict[str, np.ndarray]
    events: tuple[Event, ...]
    audit: EnergyAudit
    metadata: dict[str, Any] = field(default_factory=dict)
    #: the supervisor's speed envelope the run escalated by (linewalk.control.safety.envelope;
    #: each segment's means at the highest bound on the windings the supervisor looked at it
    #: with, the windings' limit where it never did; not exported: the check before departure
    #: lists it)
    envelope: Any = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def end(self) -> str:
        """How the run ended: the last of its ending events (``mission_complete``,
        ``cannot_proceed``, ``battery_reserve``, ``battery_empty``, ``stalled``, ``timeout``)."""
        ends = [e.kind for e in self.events if e.kind in ENDINGS]
        return str(ends[-1]) if ends else ""

    def events_of(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]

    def thermal_stop_time_s(self) -> float:
        stops = self.events_of(EventKind.THERMAL_STOP)
        resumes = self.events_of("thermal_resume")
        end = float(self.signals["time_s"][-1])
        total = 0.0
        for i, stop in enumerate(stops):
            total += (resumes[i].time_s if i < len(resumes) else end) - stop.time_s
        return total

    def summary(self) -> dict[str, Any]:
        s = self.signals
        diff = s["winding_temperature_front_c"] - s["winding_temperature_rear_c"]
        total = self.audit.total
        return {
            "mission": self.metadata.get("mission", ""),
            "strategy": self.metadata.get("strategy", ""),
            "ambient_temperature_c": self.metadata.get("ambient_temperature_c"),
            "step_s": self.metadata.get("step_s"),
            "completed": bool(self.events_of("mission_complete")),
            "peak_winding_temperature_front_c": float(np.max(s["winding_temperature_front_c"])),
            "peak_winding_temperature_rear_c": float(np.max(s["winding_temperature_rear_c"])),
            "peak_housing_temperature_front_c": float(np.max(s["housing_temperature_front_c"])),
            "peak_housing_temperature_rear_c": float(np.max(s["housing_temperature_rear_c"])),
            "peak_brake_resistor_temperature_c": float(np.max(s["brake_resistor_temperature_c"])),
            "max_abs_winding_temperature_difference_k": float(np.max(np.abs(diff))),
            "final_abs_winding_temperature_difference_k": float(abs(diff[-1])),
            "energy_to_battery_wh": joules_to_wh(self.audit.recovered_j),
            "battery_charge_stored_wh": joules_to_wh(total.battery_stored_j),
            "battery_charge_drawn_wh": joules_to_wh(total.battery_discharged_j),
            "energy_dissipated_brake_resistor_wh": joules_to_wh(total.brake_resistor_j),
            "potential_energy_released_wh": joules_to_wh(total.potential_released_j),
            "thermal_stop_count": len(self.events_of(EventKind.THERMAL_STOP)),
            "thermal_stop_time_s": self.thermal_stop_time_s(),
            "mission_time_s": float(s["time_s"][-1]),
            "final_state_of_charge": float(s["state_of_charge"][-1]),
            "energy_audit_residual_percent": EnergyAudit.residual_percent(total),
            "event_counts": {k: len(self.events_of(k)) for k in EVENT_KINDS if self.events_of(k)},
            # a replayed offline optimum's own figures, its certification included
            **(
                {"offline_optimum": offline}
                if (offline := self.metadata.get("offline_optimum"))
                else {}
            ),
            # per motor and parameter: learned value, σ and the robot file's (learning runs)
            **({"learned": self.metadata["learned"]} if "learned" in self.metadata else {}),
        }

    def to_dataframe(self, *, code_names: bool = True) -> pd.DataFrame:
        """The signals as a pandas DataFrame: one row per recorded step, one column per signal,
        each name spelling its unit (``time_s``, ``winding_temperature_front_c``; the units are
        in ``frame.attrs["signal_units"]``, the meanings on the API reference's trace page).

        With ``code_names`` the integer codes ``mode_code``, ``safety_code`` and
        ``escalation_code`` are categoricals of their names (:data:`CODE_NAMES`:
        ``"servo"``, ``"holding"``, ``"powered_braking"``, …; escalation ordered mildest
        first), else integers as in ``trace.csv``. ``span_index`` is an integer, ``binding`` a
        string. Needs pandas (the ``demo`` extra)."""
        import pandas as pd

        columns: dict[str, Any] = {}
        for name, values in self.signals.items():
            if name == "binding":
                columns[name] = pd.Series(
                    ["" if v is None else str(v) for v in values], dtype="string"
                )
            elif (name in CODE_NAMES or name == "span_index") and np.all(np.isfinite(values)):
                codes = np.asarray(values).astype(np.int64)
                columns[name] = (
                    _categorical(name, codes) if code_names and name in CODE_NAMES else codes
                )
            else:
                columns[name] = np.asarray(values, dtype=float)
        frame = pd.DataFrame(columns)
        frame.attrs["signal_units"] = {k: SIGNAL_UNITS.get(k, "") for k in self.signals}
        return frame

    def to_xarray(self) -> xr.Dataset:
        """The signals as an xarray Dataset along ``time_s``, with ``position_m`` and
        ``span_index`` as coordinates too (``ds.swap_dims(time_s="position_m")`` puts the
        trace along the wire). Each variable has its ``units`` (1: dimensionless); the integer
        codes carry CF's ``flag_values`` and ``flag_meanings`` (:data:`CODE_NAMES`). The run's
        scalar metadata (mission, strategy, ambient, step) are the Dataset's attributes.
        Needs xarray (the ``xarray`` extra)."""
        import xarray as xr

        time = np.asarray(self.signals["time_s"], dtype=float)
        variables: dict[str, Any] = {}
        for name, values in self.signals.items():
            if name == "time_s":
                continue
            if name in CODE_NAMES:
                names = CODE_NAMES[name]
                attrs = {
                    "flag_values": sorted(names),
                    "flag_meanings": " ".join(names[k] for k in sorted(names)),
                }
                variables[name] = ("time_s", np.asarray(values).astype(np.int64), attrs)
            elif name == "binding":
                variables[name] = (
                    "time_s",
                    np.asarray(["" if v is None else str(v) for v in values]),
                )
            else:
                unit = SIGNAL_UNITS.get(name, "")
                variables[name] = (
                    "time_s",
                    np.asarray(values, dtype=float),
                    {"units": "1" if unit == "-" else unit},
                )
        coords = {"time_s": ("time_s", time, {"units": "s"})}
        data = xr.Dataset(variables, coords=coords)
        data = data.set_coords([c for c in ("position_m", "span_index") if c in data])
        data.attrs = {k: v for k, v in self.metadata.items() if isinstance(v, (str, int, float))}
        return data


def _categorical(signal: str, codes: np.ndarray) -> Any:
    """A code signal as a pandas Categorical of its names (CODE_NAMES; codes 0, 1, … in order)."""
    import pandas as pd

    names = CODE_NAMES[signal]
    categories = [names[code] for code in range(len(names))]
    return pd.Categorical.from_codes(
        codes, categories=categories, ordered=signal == "escalation_code"
    )
