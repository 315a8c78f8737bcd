"""The paper strategy's settings (mission key ``[paper]``; the policy is
:class:`linewalk.control.strategies.PaperPolicy`)."""

from __future__ import annotations

from pydantic import Field, model_validator

from linewalk.core.params.base import Record, check


class PaperStrategyParams(Record):
    """Section 5 / Fig. 9 of the paper, with the hysteresis its Fig. 16 shows (8 K → 6 K)."""

    temperature_difference_limit_k: float = Field(default=8.0, gt=0.0, allow_inf_nan=False)
    temperature_difference_release_k: float = Field(default=6.0, ge=0.0, allow_inf_nan=False)
    front_share_rate_per_s: float = Field(default=0.02, gt=0.0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _ordered(self) -> PaperStrategyParams:
        check(
            self.temperature_difference_release_k <= self.temperature_difference_limit_k,
            "temperature_difference_release_k",
            self.temperature_difference_release_k,
            f"at most temperature_difference_limit_k = {self.temperature_difference_limit_k} K",
        )
        return self
