"""The plans' thermal step: one motor's two-node network advanced exactly over a segment, with
the step's coefficients from :func:`linewalk.core.models.thermal.held_loss_coefficients`, cached."""

from __future__ import annotations

from typing import NamedTuple

from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models.thermal import held_loss_coefficients


class StepCoefficients(NamedTuple):
    """x⁺ = T_A + Φ·(x − T_A) + Γ·P for x = (T_w, T_s) [°C] and the winding's loss P [W]."""

    phi_11: float
    phi_12: float
    phi_21: float
    phi_22: float
    gamma_1: float  # [K/W]
    gamma_2: float


class Propagator:
    """Exact zero-order-hold step of one motor's network with the copper loss held over a
    segment (R(T_w) evaluated at the segment's start): x⁺ = T_A + Φ·(x − T_A) + Γ·P
    (:func:`~linewalk.core.models.thermal.held_loss_step` applies it)."""

    def __init__(self, unit: MotorUnit) -> None:
        self.network = unit.thermal
        self._cache: dict[float, StepCoefficients] = {}

    def coefficients(self, dt_s: float) -> StepCoefficients:
        """Φ and Γ for a step of ``dt_s`` [s], cached by ``dt_s`` rounded to 1 µs (the first
        step of a rounded length computes them)."""
        key = round(dt_s, 6)
        hit = self._cache.get(key)
        if hit is None:
            hit = StepCoefficients(*held_loss_coefficients(self.network, dt_s))
            self._cache[key] = hit
        return hit

    def retune(self, unit: MotorUnit) -> None:
        """Use ``unit``'s network from now on (the observer's adapted R_th2,mod)."""
        self.network = unit.thermal
        self._cache.clear()
