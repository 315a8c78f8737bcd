"""The receding-horizon planner (``planner = "nlp"``): the offline optimum's NLP
(:class:`linewalk.control.optimal.window_nlp.WindowNLP`, the same model and the same constraints) over
the next stretch of the route from the allocator's thermal state, warm-started from the
previous solve shifted on; the front current it plans for the robot's segment is the plan.

The window starts at the robot's segment (its remaining fraction only) and reaches the farther
of ``nlp_horizon_m`` ahead and the end of the first climb (servo run) after the current
descent, at most :data:`HORIZON_CAP` × ``nlp_horizon_m``, and to the end of the route at most;
its length is rounded up to a multiple of :data:`LENGTH_STEP` segments so that a few NLPs,
each built once, serve every window. The bound held is the other planners' (the bound less
``bound_margin_k``, :func:`bound_target_k`)."""

from __future__ import annotations

import math
import weakref
from dataclasses import replace

import numpy as np

from linewalk.control.optimal.core import OptimalAllocator
from linewalk.control.optimal.predictor import Prediction
from linewalk.control.optimal.search import Plan, bound_target_k, infeasible_binding
from linewalk.control.optimal.window_nlp import WindowNLP
from linewalk.control.optimal.window_table import (
    SegmentTable,
    WindowLimits,
    WindowSolution,
    charge_power_w,
    segment_table,
)
from linewalk.core.vocabulary import Binding

#: the window is never longer than this many times ``nlp_horizon_m``
HORIZON_CAP = 3.0
#: window lengths are rounded up to a multiple of this many segments (one NLP per length)
LENGTH_STEP = 8
#: IPOPT's iteration cap and tolerance online (a failed solve returns None: the caller keeps
#: its previous plan)
MAX_ITERATIONS = 150
TOLERANCE = 1e-6
#: start IPOPT from the previous solution's multipliers too (its warm-start options)
WARM_MULTIPLIERS = True
#: a slack or a constraint counts as active beyond this [K]
ACTIVE_K = 1e-3


class RecedingPlanner:
    """The window NLPs of one allocator, its route's parameter table and the last solution."""

    def __init__(self, allocator: OptimalAllocator) -> None:
        self.alloc = allocator
        p = allocator.p
        dt = allocator.dt
        self.table: SegmentTable = segment_table(
            allocator.route,
            dt,
            allocator.ambient_c,
            allocator.mu,
            allocator.model.rated_front_a,
            p.servo_split,
        )
        self.limits = WindowLimits(
            bound_k=bound_target_k(p),
            winding_limit_c=allocator.winding_limit_c,
            housing_limit_c=allocator.housing_limit_c,
            charge_power_w=charge_power_w(dt),
            ambient_c=allocator.ambient_c,
        )
        self._nlps: dict[int, WindowNLP] = {}
        self._last: tuple[int, WindowSolution] | None = None
        self.solves = 0
        self.failures = 0
        # every window length the route asks for, built now (before departure): a build takes
        # ≈ 20 ms per segment, too long for a solve
        for size in sorted(self.window_sizes()):
            self.nlp(size)

    def window_end(self, k: int, position_m: float) -> int:
        """One past the window's last segment from segment ``k`` at ``position_m`` [m]."""
        r = self.alloc.route
        n = len(r.start_m)
        braking = r.braking
        j = k
        while j < n and braking[j] == braking[k]:
            j += 1
        if not braking[k]:  # on a climb: the descent after it, then its climb
            while j < n and braking[j]:
                j += 1
        while j < n and not braking[j]:
            j += 1
        horizon = self.alloc.p.nlp_horizon_m
        climb_end_m = float(r.start_m[j - 1] + r.length_m[j - 1])
        end_m = min(max(position_m + horizon, climb_end_m), position_m + HORIZON_CAP * horizon)
        return max(int(np.searchsorted(r.start_m, end_m, side="left")), k + 1)

    def window_sizes(self) -> set[int]:
        """The NLP lengths the windows along the route need (from either end of a segment)."""
        r = self.alloc.route
        sizes = set()
        for k in range(len(r.start_m)):
            for x in (float(r.start_m[k]), float(r.start_m[k] + r.length_m[k]) - 1e-6):
                sizes.add(_rounded(self.window_end(k, x) - k))
        return sizes

    def nlp(self, segments: int) -> WindowNLP:
        size = _rounded(segments)
        if size not in self._nlps:
            a = self.alloc
            self._nlps[size] = WindowNLP(
                a.dt,
                a.model.rated_front_a,
                a.model.rated_rear_a,
                size,
                MAX_ITERATIONS,
                TOLERANCE,
                warm_start=WARM_MULTIPLIERS,
            )
        return self._nlps[size]

    def solve(
        self, position_m: float, state: list[float] | None = None
    ) -> tuple[int, WindowSolution]:
        """The window NLP from the robot's segment at ``position_m`` [m] and the allocator's
        state (or ``state``, the one a request saw), warm-started from the last solution
        shifted on."""
        predictor = self.alloc.predictor
        k, frac = predictor.segment_at(position_m)
        nlp = self.nlp(self.window_end(k, position_m) - k)
        state = list(self.alloc.state if state is None else state)
        initial = nlp.guess(self.table, k, state)
        multipliers = None
        if self._last is not None and self._last[0] <= k:
            shift = k - self._last[0]
            initial = nlp.shifted(self._last[1], shift, initial)
            if WARM_MULTIPLIERS:
                multipliers = nlp.shifted_multipliers(self._last[1], shift)
        limits = self.limits
        start = self.alloc.start
        if start.forecast is not None:  # the forecast at the window's segments' times
            end = min(k + nlp.n, self.table.size)
            ambients = np.full(self.table.size, math.nan)
            ambients[k:end] = start.ambients_along(predictor.segment_duration_s, k, frac, end)
            limits = replace(limits, segment_ambient_c=ambients)
        sol = nlp.solve(self.table, k, state, limits, frac, initial, multipliers)
        self.solves += 1
        if sol.success:
            self._last = (k, sol)
        else:
            self.failures += 1
            self._last = None
        return k, sol

    def plan(self, position_m: float, state: list[float] | None = None) -> Plan | None:
        """The plan at ``position_m`` [m]: the offset from I_mpp of the front current the
        window plans for the first braking segment in it, and its binding; None when IPOPT
        fails."""
        k, sol = self.solve(position_m, state)
        if not sol.success:
            return None
        r = self.alloc.route
        braking = r.braking[k : k + sol.used]
        first = int(np.argmax(braking)) if braking.any() else 0
        j = k + first
        tw1, _, tw2, _ = self.alloc.state if state is None else state
        offset = 0.0
        if r.braking[j]:
            w = self.alloc.segment_window(
                float(r.emf_v[j]), float(r.demand_n[j]), float(r.slope_angle_rad[j]), tw1, tw2
            )
            planned = float(sol.front_current_a[first])
            offset = planned - w.mpp_a
            # at an edge of the window the plan is that edge, wherever the controller's window
            # (measured speed and slope) puts it: ask for at least I_mpp and let its clip hold
            # the current there (an offset from I_mpp would stop short of it)
            tol = self.alloc.p.current_tolerance_a
            if planned >= w.upper_a - tol:
                offset = max(offset, 0.0)
            elif planned <= w.lower_a + tol:
                offset = min(offset, 0.0)
        used = sol.used + 1
        diff = sol.state[0, :used] - sol.state[2, :used]
        last = len(r.start_m) - 1

        def segment_of(node: int) -> int:  # the segment that ends at a node
            return min(k + max(node - 1, 0), last)

        pred = Prediction(
            max_difference_k=float(diff.max()),
            min_difference_k=float(diff.min()),
            worst_upper_index=segment_of(int(np.argmax(diff))),
            worst_lower_index=segment_of(int(np.argmin(diff))),
            max_winding_c=float(max(sol.state[0, :used].max(), sol.state[2, :used].max())),
            max_housing_c=float(max(sol.state[1, :used].max(), sol.state[3, :used].max())),
            max_before_k=float(diff.max()),
            min_before_k=float(diff.min()),
        )
        return Plan(offset, self._binding(sol, diff, offset, pred), pred)

    def _binding(
        self, sol: WindowSolution, diff: np.ndarray, offset: float, pred: Prediction
    ) -> str:
        slack = sol.bound_slack_k[1 : sol.used + 1]  # the first node is the state now
        if slack.size and slack.max() > ACTIVE_K:
            node = 1 + int(np.argmax(slack))
            side = "front_hotter" if diff[node] > 0 else "rear_hotter"
            return infeasible_binding(self.alloc.route, pred, side)
        if abs(offset) <= self.alloc.p.current_tolerance_a:
            return Binding.NONE
        if np.abs(diff).max() >= self.limits.bound_k - ACTIVE_K:
            return Binding.TEMPERATURE_DIFFERENCE
        nodes = sol.state[:, : sol.used + 1]
        lim = self.limits
        if (
            max(nodes[0].max(), nodes[2].max()) >= lim.winding_limit_c - ACTIVE_K
            or max(nodes[1].max(), nodes[3].max()) >= lim.housing_limit_c - ACTIVE_K
        ):
            return Binding.THERMAL_LIMIT_AHEAD
        return Binding.NONE  # the window's energy optimum itself (R(T_w1) later)


def _rounded(segments: int) -> int:
    return LENGTH_STEP * math.ceil(segments / LENGTH_STEP)


_planners: weakref.WeakKeyDictionary[OptimalAllocator, RecedingPlanner] = (
    weakref.WeakKeyDictionary()
)


def receding_planner(allocator: OptimalAllocator) -> RecedingPlanner:
    """The allocator's receding-horizon planner (built on first use, kept with it)."""
    planner = _planners.get(allocator)
    if planner is None:
        planner = _planners[allocator] = RecedingPlanner(allocator)
    return planner


def plan_nlp(
    allocator: OptimalAllocator, position_m: float, state: list[float] | None = None
) -> Plan | None:
    """The ``nlp`` planner's plan at ``position_m`` [m] from ``allocator.state`` (or ``state``:
    a worker solves the state of its request; see the module's docstring); None when the solver
    fails (the caller keeps its previous plan)."""
    return receding_planner(allocator).plan(position_m, state)
