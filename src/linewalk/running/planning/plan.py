"""The plan before departure: what the supervisor will do on the line (the check, without a
twin run), then the offline optimum, the most energy the robot can recover with every limit
and the ΔT bound held (:func:`linewalk.control.optimal.offline.offline_optimum`).

``linewalk plan`` prints and writes it; ``linewalk.plan`` is :func:`plan_mission`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from linewalk.control.optimal.offline_result import OfflineResult
from linewalk.core.mission import Mission
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.params.base import ParameterError, validate_field
from linewalk.running.planning.check import CheckResult, check_mission

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

#: the status of a plan whose robot cannot leave the first tower (nothing to optimise)
NOTHING_TO_PLAN = "nothing to plan: the robot cannot leave the first tower"


@dataclass(frozen=True)
class MissionPlan:
    """The check and the optimum (None when the robot cannot leave the first tower)."""

    mission: str
    bound_k: float  # the front-rear winding temperature bound the optimum held [K]
    check: CheckResult
    optimum: OfflineResult | None
    infeasible: tuple[str, ...]  # where it holds only by a slack on a hard limit
    bound_not_held: tuple[str, ...]  # where the ΔT bound is not held (the soft limit)
    status: str  # "optimal", "optimal, ΔT bound held except: …", "infeasible: …"

    @property
    def feasible(self) -> bool:
        return self.optimum is not None and not self.infeasible

    def summary(self) -> dict[str, Any]:
        """The optimum's figures (:meth:`OfflineResult.summary`, each key spelling its unit)
        with ``status`` and ``feasible``; only those two when there is no optimum."""
        figures: dict[str, Any] = {} if self.optimum is None else dict(self.optimum.summary())
        return {**figures, "status": self.status, "feasible": self.feasible}

    def to_dict(self) -> dict[str, Any]:
        """What ``plan.json`` holds: the summary, where the plan does not hold, the check."""
        return {
            **self.summary(),
            "infeasible": list(self.infeasible),
            "bound_not_held": list(self.bound_not_held),
            "check": self.check.to_dict(),
        }

    def _optimum(self) -> OfflineResult:
        if self.optimum is None:
            raise ValueError(f"{self.mission}: {NOTHING_TO_PLAN} (plan.check says why)")
        return self.optimum

    def to_dataframe(self) -> pd.DataFrame:
        """The optimum's trajectory, one row per segment of the grid (``plan.csv``'s columns,
        :meth:`OfflineResult.to_columns`). Needs pandas (the ``demo`` extra)."""
        import pandas as pd

        return pd.DataFrame(self._optimum().to_columns())

    def to_xarray(self) -> xr.Dataset:
        """The optimum's trajectory as an xarray Dataset along ``position_m`` (segment starts;
        the temperatures at each segment's end). Needs xarray (the ``xarray`` extra)."""
        import xarray as xr

        columns = self._optimum().to_columns()
        position = columns.pop("position_m")
        return xr.Dataset(
            {name: ("position_m", values) for name, values in columns.items()},
            coords={"position_m": ("position_m", position, {"units": "m"})},
            attrs={"mission": self.mission, "bound_k": self.bound_k, "status": self.status},
        )


def plan_mission(
    mission: Mission,
    *,
    ambient_c: float | None = None,
    bound_k: float | None = None,
    grid_m: float = 10.0,
) -> MissionPlan:
    """Plan ``mission`` at ``ambient_c`` [°C] (default: the mission's) with the front-rear
    winding temperature bound ``bound_k`` [K] (default: the mission's ``[optimal]``) on a
    position grid of ``grid_m`` [m]: the check of what the supervisor will do on this line
    (the same as ``linewalk check``'s envelope, no twin run), then the offline optimum unless
    the robot cannot leave the first tower."""
    from linewalk.control.optimal.offline import offline_optimum

    cfg = mission.config
    bound = cfg.optimal.temperature_difference_bound_k
    if bound_k is not None:  # checked as the mission file's [optimal] value is
        bound = float(
            validate_field(
                AllocatorParams, "temperature_difference_bound_k", bound_k, "plan(bound_k=...)"
            )
        )
    if not (math.isfinite(grid_m) and grid_m > 0.0):
        raise ParameterError(f"plan(grid_m={grid_m!r}): expected a positive grid step [m]")
    check = check_mission(
        mission, ambient_c=ambient_c, strategy="offline-optimum", simulate_run=False
    )
    halts = [st for st in check.of_kind("cannot_proceed") if st.reached]
    if halts and halts[0].data.get("halt_m", 0.0) <= 0.0:
        return MissionPlan(cfg.name, bound, check, None, (), (), NOTHING_TO_PLAN)
    optimum = offline_optimum(mission, ambient_c, bound, grid_m)
    return MissionPlan(
        cfg.name,
        bound,
        check,
        optimum,
        tuple(optimum.infeasibilities(mission.line)),
        tuple(optimum.bound_exceptions(mission.line)),
        optimum.status(mission.line),
    )
