"""The offline optimum's result: its trajectory on the position grid, and where it holds only
by a slack (re-exported by :mod:`linewalk.control.optimal.offline`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from linewalk.core.line.section import LineSection

if TYPE_CHECKING:
    from linewalk.control.optimal import Route

#: a slack on a hard limit above these makes the plan infeasible: thermal limits [K], the
#: braking demand [N]; the ΔT bound is reported as not held beyond BOUND_SLACK_TOLERANCE_K [K]
HARD_SLACK_TOLERANCE_K = 0.05
SHORTFALL_TOLERANCE_N = 0.5
BOUND_SLACK_TOLERANCE_K = 0.01


@dataclass(frozen=True)
class OfflineResult:
    """The optimum and its trajectory on the position grid (arrays per segment / boundary)."""

    energy_to_battery_wh: float
    bound_k: float
    ambient_c: float
    front_current_a: np.ndarray  # per segment (servo: servo current)
    rear_mean_current_a: np.ndarray
    rear_duty: np.ndarray
    servo_front_share: np.ndarray  # per segment: front share of the wheel force (NaN braking)
    winding_temperature_front_c: np.ndarray  # per boundary (N + 1)
    winding_temperature_rear_c: np.ndarray
    housing_temperature_front_c: np.ndarray
    housing_temperature_rear_c: np.ndarray
    bound_slack_k: np.ndarray  # per boundary: how far |ΔT| exceeds the bound where unavoidable
    shortfall_n: np.ndarray  # per segment
    thermal_limit_slack_k: np.ndarray  # per boundary: > 0 where only a thermal stop would do
    solver_status: str
    solve_time_s: float
    grid_m: float
    route: Route  # the segments, modes and speeds the optimum was planned on (to the halt)
    # the certification (linewalk.running.sim.certify): the plan replayed in the plant, and the
    # NLP's bound tightened where the replay exceeded ``bound_k`` (None: not replayed)
    replay_max_abs_dt_k: float | None = None
    replay_energy_wh: float | None = None
    model_optimum_wh: float | None = None  # the NLP's own optimum at bound_k, untightened
    resolves: int = 0  # solves after the first, each with the bounds tightened
    first_replay_max_abs_dt_k: float | None = None  # the untightened plan's replay
    replay_certified: bool | None = None  # the replay holds the bound (+ 0.02 K)
    nlp_bound_min_k: float | None = None  # the tightest node bound the last solve held

    @property
    def position_m(self) -> np.ndarray:
        """Segment starts [m]."""
        return self.route.start_m

    @property
    def segment_length_m(self) -> np.ndarray:
        return self.route.length_m

    @property
    def braking(self) -> np.ndarray:
        return self.route.braking

    @property
    def speed_m_per_s(self) -> np.ndarray:
        return self.route.speed_m_per_s

    @property
    def mission_time_s(self) -> float:
        """The route's time at its planned speeds, stops not included [s]."""
        return float(np.sum(self.route.duration_s))

    @property
    def max_abs_winding_temperature_difference_k(self) -> float:
        return float(
            np.max(np.abs(self.winding_temperature_front_c - self.winding_temperature_rear_c))
        )

    def segment_index(self, position_m: float) -> int:
        """The index of the segment at ``position_m`` [m] (clipped to the route)."""
        return int(
            np.clip(
                np.searchsorted(self.position_m, position_m, side="right") - 1,
                0,
                len(self.position_m) - 1,
            )
        )

    def front_current_at(self, position_m: float) -> float:
        return float(self.front_current_a[self.segment_index(position_m)])

    def servo_front_share_at(self, position_m: float) -> float:
        """The planned servo split at ``position_m`` (NaN: the amplifiers' default split)."""
        return float(self.servo_front_share[self.segment_index(position_m)])

    def to_columns(self) -> dict[str, np.ndarray]:
        """The trajectory as unit-suffixed columns, one row per segment (boundary values at
        each segment's end), for CSV export by the CLI (``linewalk plan``)."""
        return {
            "position_m": self.position_m,
            "segment_length_m": self.segment_length_m,
            "braking": self.braking.astype(int),
            "speed_m_per_s": self.speed_m_per_s,
            "front_current_a": self.front_current_a,
            "rear_mean_current_a": self.rear_mean_current_a,
            "rear_duty": self.rear_duty,
            "servo_front_share": self.servo_front_share,
            "winding_temperature_front_c": self.winding_temperature_front_c[1:],
            "winding_temperature_rear_c": self.winding_temperature_rear_c[1:],
            "housing_temperature_front_c": self.housing_temperature_front_c[1:],
            "housing_temperature_rear_c": self.housing_temperature_rear_c[1:],
            "winding_temperature_difference_k": (
                self.winding_temperature_front_c - self.winding_temperature_rear_c
            )[1:],
            "bound_slack_k": self.bound_slack_k[1:],
            "thermal_limit_slack_k": self.thermal_limit_slack_k[1:],
            "shortfall_n": self.shortfall_n,
        }

    def _runs(
        self,
        values: np.ndarray,
        tolerance: float,
        line: LineSection,
        what: str,
        unit: str,
        boundary: bool,
    ) -> list[str]:
        """Runs of segments (or boundaries) where ``values`` exceed ``tolerance``, one line each."""
        start = self.route.start_m
        ends = start + self.route.length_m
        over = values[1:] > tolerance if boundary else values > tolerance
        out = []
        k = 0
        ids = line.tower_ids
        while k < len(over):
            if not over[k]:
                k += 1
                continue
            j = k
            while j + 1 < len(over) and over[j + 1]:
                j += 1
            worst = float(np.max(values[1:][k : j + 1] if boundary else values[k : j + 1]))
            span = line.geometry_at(float(start[k]))[0]
            out.append(
                f"{what} by up to {worst:.2f} {unit} at {start[k]:.0f}-{ends[j]:.0f} m "
                f"(#{ids[span]}-#{ids[span + 1]})"
            )
            k = j + 1
        return out

    def infeasibilities(self, line: LineSection) -> list[str]:
        """Where the plan only holds by a slack on a hard limit beyond its tolerance (thermal
        limits, the braking demand), or the solver failed; empty for an honest plan."""
        out = [] if self.solver_status == "Solve_Succeeded" else [f"solver: {self.solver_status}"]
        out += self._runs(
            self.thermal_limit_slack_k,
            HARD_SLACK_TOLERANCE_K,
            line,
            "a winding or housing limit exceeded",
            "K",
            boundary=True,
        )
        out += self._runs(
            self.shortfall_n,
            SHORTFALL_TOLERANCE_N,
            line,
            "the braking demand missed",
            "N",
            boundary=False,
        )
        return out

    def bound_exceptions(self, line: LineSection) -> list[str]:
        """Where the ΔT bound is not held (the only soft limit), one line per run."""
        return self._runs(
            self.bound_slack_k,
            BOUND_SLACK_TOLERANCE_K,
            line,
            "ΔT beyond the bound",
            "K",
            boundary=True,
        )

    def status(self, line: LineSection) -> str:
        bad = self.infeasibilities(line)
        if bad:
            return "infeasible: " + "; ".join(bad)
        held = self.bound_exceptions(line)
        return "optimal" + (", ΔT bound held except: " + "; ".join(held) if held else "")

    def certification(self) -> dict[str, float | int | bool | None]:
        """The replay's figures (None where not replayed): its max |ΔT| [K], the bound's
        remaining gap (bound − replay: ≥ −0.02 K when certified), its energy, the energy gap
        to the NLP's own optimum at the bound (optimum − replay) [Wh], the resolves, the
        tightest node bound and the untightened plan's replay |ΔT| [K]."""
        replay, energy = self.replay_max_abs_dt_k, self.replay_energy_wh
        optimum = self.model_optimum_wh
        return {
            "replay_max_abs_dt_k": replay,
            "replay_bound_gap_k": None if replay is None else self.bound_k - replay,
            "replay_energy_wh": energy,
            "model_optimum_wh": optimum,
            "model_optimum_gap_wh": (
                None if energy is None or optimum is None else optimum - energy
            ),
            "resolves": self.resolves,
            "nlp_bound_min_k": self.nlp_bound_min_k,
            "first_replay_max_abs_dt_k": self.first_replay_max_abs_dt_k,
            "replay_certified": self.replay_certified,
        }

    def summary(self) -> dict[str, float | str | int | bool | None]:
        return {
            "energy_to_battery_wh": self.energy_to_battery_wh,
            "temperature_difference_bound_k": self.bound_k,
            "ambient_c": self.ambient_c,
            "max_abs_winding_temperature_difference_k": self.max_abs_winding_temperature_difference_k,
            "bound_slack_max_k": float(np.max(self.bound_slack_k)),
            "shortfall_max_n": float(np.max(self.shortfall_n)) if self.shortfall_n.size else 0.0,
            "thermal_limit_slack_max_k": float(np.max(self.thermal_limit_slack_k)),
            "peak_winding_temperature_front_c": float(np.max(self.winding_temperature_front_c)),
            "peak_winding_temperature_rear_c": float(np.max(self.winding_temperature_rear_c)),
            "mission_time_s": self.mission_time_s,
            "solver_status": self.solver_status,
            "solve_time_s": self.solve_time_s,
            "grid_m": self.grid_m,
            "planned_to_m": float(self.route.start_m[-1] + self.route.length_m[-1]),
            **self.certification(),
        }
