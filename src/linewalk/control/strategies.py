"""The strategies: servo drive, the unpowered baseline and the paper's section-5 strategy.

A strategy is a small policy object choosing the front regenerative current on descents;
:class:`linewalk.control.controller.MissionController` wraps it with mode switching and the
safety supervisor, and exposes the one step interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from linewalk.control.braking import BrakingModel
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.params.paper import PaperStrategyParams
from linewalk.core.vocabulary import Binding


class NaturalSplitPolicy:
    """Baseline: the front converter runs at its maximum-power current (what the circuit gives
    for the most recovered power), the rear chopper makes up the rest. No thermal logic."""

    name = "baseline"

    def front_target_a(
        self,
        t_s: float,
        dt_s: float,
        m: Measurement,
        est: WindingEstimate,
        model: BrakingModel,
        demand_n: float,
    ) -> tuple[float, str]:
        _, mpp = model.front_limits_a(m.speed_m_per_s, est.winding_front_c)
        return mpp, ""

    def reset(self) -> None:
        """Nothing to reset."""


@dataclass
class PaperPolicy:
    """The paper's ΔT_max rules on the front share λ = T_1/T_total (eq. 17-18, Fig. 9).

    1. ΔT > ΔT_max and T_w1 < T_w2: raise λ (front takes more of the unchanged total).
    2. ΔT > ΔT_max and T_w1 > T_w2: lower λ.
    3. ΔT ≤ ΔT_max: λ pushed (at the same rate) up to the share that is most useful for
       recovery: the front's maximum-power current (beyond it more current returns less energy).
    Once rules 1/2 are active they stay so until ΔT ≤ the release threshold.
    """

    params: PaperStrategyParams
    name: str = "paper"
    front_share: float = math.nan
    balancing: bool = False

    def reset(self) -> None:
        self.balancing = False
        self.front_share = math.nan

    def front_target_a(
        self,
        t_s: float,
        dt_s: float,
        m: Measurement,
        est: WindingEstimate,
        model: BrakingModel,
        demand_n: float,
    ) -> tuple[float, str]:
        spinning = m.speed_m_per_s > 0.0
        hard, mpp = model.front_limits_a(m.speed_m_per_s, est.winding_front_c)
        if demand_n <= 0.0:
            return 0.0, ""
        share_mpp = min(model.front_force_for_current_n(mpp, spinning) / demand_n, 1.0)
        share_hard = min(model.front_force_for_current_n(hard, spinning) / demand_n, 1.0)
        difference = est.winding_front_c - est.winding_rear_c
        p = self.params
        if abs(difference) > p.temperature_difference_limit_k:
            self.balancing = True
        elif abs(difference) <= p.temperature_difference_release_k:
            self.balancing = False
        step = p.front_share_rate_per_s * dt_s
        if math.isnan(self.front_share):
            self.front_share = share_mpp
        if not self.balancing:
            # rule 3: move λ to the maximum-power share at the same rate as rules 1/2, so that
            # releasing the balance does not snap the heat straight back (no limit cycle)
            if self.front_share > share_mpp:
                self.front_share = max(self.front_share - step, share_mpp)
            else:
                self.front_share = min(self.front_share + step, share_mpp)
            self.front_share = min(self.front_share, share_hard)
            return model.front_current_for_force_a(self.front_share * demand_n, spinning), ""
        self.front_share += step if difference < 0.0 else -step
        self.front_share = min(max(self.front_share, 0.0), share_hard)
        target = model.front_current_for_force_a(self.front_share * demand_n, spinning)
        return target, Binding.TEMPERATURE_DIFFERENCE
