"""What every plan search shares: the plan record, bisection on a monotone predicate, and
:class:`IntervalSearch`, one search's view of the predictor at the robot's segment (its
predictions, the δ search, the balance of two violations and the ``bound_infeasible`` reason)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from linewalk.control.optimal.predictor import Prediction, Predictor
from linewalk.control.optimal.route import Route
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.vocabulary import InfeasibleReason, bound_infeasible


@dataclass(frozen=True, slots=True)
class Plan:
    offset_a: float  # δ on the front current
    binding: str
    prediction: Prediction


def bisect(
    lo: float, hi: float, upper_side: Callable[[float], bool], tol: float
) -> tuple[float, float]:
    """Bracket [lo, hi] (width ≤ ``tol``) around the boundary of a monotone predicate that
    holds on the upper side of it (``upper_side(x)`` true for x above the boundary)."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if upper_side(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


def bound_target_k(params: AllocatorParams, difference_std_k: float = 0.0) -> float:
    """The |T_w1 − T_w2| the plans hold: the bound less its margin and ``uncertainty_k`` times
    the σ of the estimated difference [K] (a non-finite σ: the tightest), at least half the
    bound [K]."""
    bound = params.temperature_difference_bound_k
    std = difference_std_k if math.isfinite(difference_std_k) else math.inf
    return max(bound - params.bound_margin_k - params.uncertainty_k * std, 0.5 * bound)


def infeasible_binding(route: Route, p: Prediction, side: str) -> str:
    """``bound_infeasible:<reason>`` for a bound ``p`` breaks with the ``side`` motor hotter."""
    worst = p.worst_lower_index if side == "rear_hotter" else p.worst_upper_index
    if not route.braking[worst]:
        return bound_infeasible(InfeasibleReason.SERVO_SPLIT_LIMITED)
    return bound_infeasible(
        InfeasibleReason.FRONT_SATURATED
        if side == "rear_hotter"
        else InfeasibleReason.REAR_SATURATED
    )


class IntervalSearch:
    """One plan's search from segment ``k``, of which the fraction ``frac`` is still ahead:
    ``target`` is the |ΔT| to hold [K], ``span`` the largest |δ| worth trying [A]."""

    __slots__ = ("frac", "k", "p", "predictor", "span", "target")

    def __init__(
        self,
        predictor: Predictor,
        params: AllocatorParams,
        k: int,
        frac: float,
        target: float,
        span: float,
    ) -> None:
        self.predictor = predictor
        self.p = params
        self.k = k
        self.frac = frac
        self.target = target
        self.span = span

    def predict(self, offset_a: float, until: int | None = None) -> Prediction:
        """:meth:`Predictor.predict` from this search's segment."""
        return self.predictor.predict(self.k, offset_a, self.frac, until)

    def rollout(
        self, edges: list[int], offsets: list[float], trajectory: list[float] | None = None
    ) -> Prediction:
        """:meth:`Predictor.rollout` from this search's segment."""
        return self.predictor.rollout(self.k, edges, offsets, self.frac, trajectory)

    def holds(self, p: Prediction) -> bool:
        """Both sides of the bound hold over the whole prediction."""
        return p.max_difference_k <= self.target and p.min_difference_k >= -self.target

    def reason(self, p: Prediction, side: str) -> str:
        return infeasible_binding(self.predictor.route, p, side)

    def search(
        self,
        until: int,
        sign: float,
        lo: float,
        hi: float,
        ok: Callable[[Prediction], bool],
        largest: bool,
        guess: float = 0.0,
    ) -> float:
        """Bisection on |δ| ∈ [lo, hi] (monotone predicate): the smallest |δ| with ok, or with
        ``largest`` the largest |δ| with ok. ``guess`` narrows the bracket first."""
        tol = self.p.current_tolerance_a
        if lo < guess < hi:  # warm start: bracket around the previous solution
            step = 4.0 * tol
            a, b = max(guess - step, lo), min(guess + step, hi)
            good_a = ok(self.predict(sign * a, until))
            good_b = ok(self.predict(sign * b, until))
            if largest:
                good_a, good_b = not good_a, not good_b
            if not good_a and good_b:
                lo, hi = a, b
            elif good_a:
                hi = a
            else:
                lo = b
        lo, hi = bisect(lo, hi, lambda x: ok(self.predict(sign * x, until)) != largest, tol)
        return lo if largest else hi

    def balance(self, until: int | None, before: bool = False) -> Plan:
        """No δ holds the bound on both sides: the δ where the two violations balance, over
        the whole horizon or (``before``) over the segments before ``until``."""

        def extremes(p: Prediction) -> tuple[float, float]:
            if before:
                return p.max_before_k, p.min_before_k
            return p.max_difference_k, p.min_difference_k

        span = self.span
        lo, hi = bisect(
            -span,
            span,  # max + min ΔT is monotone in δ
            lambda x: sum(extremes(self.predict(x, until))) > 0.0,
            self.p.current_tolerance_a,
        )
        d = 0.5 * (lo + hi)
        p = self.predict(d, until)
        high, low = extremes(p)
        return Plan(d, self.reason(p, "rear_hotter" if -low > high else "front_hotter"), p)
