"""The default plan search (``planner = "interval"``): one offset δ up to the worst point of
the first predicted excursion beyond the bound, found by bisection, then refined: split at the
next tower (``split_at_towers``), held over the near window first (``near_window_m``), and
steered toward equal peak temperatures when a winding or housing heads for its limit."""

from __future__ import annotations

from collections.abc import Callable

from linewalk.control.optimal.predictor import Prediction, Predictor
from linewalk.control.optimal.search import IntervalSearch, Plan, bisect, bound_target_k
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.vocabulary import Binding


def plan_interval(
    predictor: Predictor, params: AllocatorParams, position_m: float, previous_a: float = 0.0
) -> Plan:
    """Choose δ for the braking stretch at ``position_m``.

    δ acts from now to the segment where the base plan (δ = 0) violates the bound worst;
    after it the front returns to I_mpp (later violations are later plans' business).
    Feasible: the δ nearest 0 that keeps every predicted |ΔT| ≤ bound − margin. Violated on
    one side whatever δ: the extreme δ that fights it without breaking the other side (the
    least violation first, energy second). Violated on both sides: balance them.
    ``previous_a`` warm-starts the search."""
    k, frac = predictor.segment_at(position_m)
    target = bound_target_k(params, predictor.start.difference_std_k)
    span = predictor.conv_max_a + 1.0  # |δ| beyond this clips every segment at a limit
    tw1, _, tw2, _ = predictor.start.state
    d0 = tw1 - tw2
    n_rec = int(params.recovery_m / params.segment_m)
    predictor.funnel = (max(d0 - target, 0.0), max(-target - d0, 0.0), n_rec)
    try:
        s = IntervalSearch(predictor, params, k, frac, target, span)
        plan = first_plan(s, previous_a)
        if plan.binding.startswith(Binding.BOUND_INFEASIBLE) and params.split_at_towers:
            plan = tower_split(s, plan)
        plan = near_clip(s, plan)
        return thermal_guard(s, plan)
    finally:
        predictor.funnel = (0.0, 0.0, 0)


def first_plan(s: IntervalSearch, previous_a: float) -> Plan:
    """The single offset for the first episode beyond the bound (see :func:`plan_interval`)."""
    k, target, span = s.k, s.target, s.span
    traj: list[float] = []
    base = s.rollout([k], [0.0], traj)
    if base.min_difference_k >= -target and base.max_difference_k <= target:
        return Plan(0.0, "", base)
    # the first episode beyond the bound decides the side; δ acts up to its worst point
    first = next(j for j, d in enumerate(traj) if abs(d) > target)
    need_low = traj[first] < -target
    # ... and extends over later excursions to the same side until the other side is hit
    stop = first
    cap = first + max(int(s.p.episode_m / s.p.segment_m), 1)
    while stop < min(len(traj), cap) and not (
        traj[stop] > target if need_low else traj[stop] < -target
    ):
        stop += 1
    episode = traj[first:stop]
    worst = first + (episode.index(min(episode)) if need_low else episode.index(max(episode)))
    sign = 1.0 if need_low else -1.0
    until = k + worst + 1

    # both judged up to the worst point: later segments are later plans' to shape
    def fixed(p: Prediction) -> bool:  # the violated side is held
        return p.min_before_k >= -target if need_low else p.max_before_k <= target

    def other(p: Prediction) -> bool:  # the other side still holds
        return p.max_before_k <= target if need_low else p.min_before_k >= -target

    ext = s.predict(sign * span, until)
    side = "rear_hotter" if need_low else "front_hotter"
    if not fixed(ext):
        if other(ext):
            return Plan(sign * span, s.reason(ext, side), ext)
        # neither side holds at the extreme: the least worst violation of the two
        return s.balance(until)
    d = s.search(until, sign, 0.0, span, fixed, False, sign * previous_a)
    pred = s.predict(sign * d, until)
    if not other(pred):
        return s.balance(until)
    if s.p.latest_start and until - k > 2:
        later = latest_start(s, until, sign, d, fixed, other)
        if later is not None:
            return later
    return Plan(sign * d, Binding.TEMPERATURE_DIFFERENCE, pred)


def latest_start(
    s: IntervalSearch,
    until: int,
    sign: float,
    d_now: float,
    fixed: Callable[[Prediction], bool],
    other: Callable[[Prediction], bool],
) -> Plan | None:
    """Heat put in long before the worst point has partly flowed away by then: the same
    excursion may be held more cheaply by an offset that starts later. Candidate starts
    between now and the worst point, each with its least offset (bisection); the cost of an
    offset δ over the braking segments it acts on is ∝ δ²·Δt (the recovered power's
    parabola). Returns a zero-offset plan ("wait") when a later start is cheaper, None when
    starting now is."""
    k, frac, span = s.k, s.frac, s.span
    dur, braking = s.predictor.segment_duration_s, s.predictor.segment_braking

    def cost(start: int, delta: float) -> float:
        return (
            delta
            * delta
            * sum(dur[j] * (frac if j == k else 1.0) for j in range(start, until) if braking[j])
        )

    best_cost, best_start = cost(k, d_now), k
    stride = max((until - k) // 8, 1)
    tol = s.p.current_tolerance_a
    for start in range(k + stride, until, stride):

        def at(delta: float, start: int = start) -> Prediction:
            return s.rollout([k, start, until], [0.0, sign * delta, 0.0])

        if not fixed(at(span)):
            break  # later starts only need more

        def held(x: float, at: Callable[[float], Prediction] = at) -> bool:
            return fixed(at(x))

        hi = bisect(0.0, span, held, tol)[1]
        if not other(at(hi)):
            continue
        c = cost(start, hi)
        if c < best_cost:
            best_cost, best_start = c, start
    if best_start == k:
        return None
    return Plan(0.0, Binding.TEMPERATURE_DIFFERENCE, s.predict(0.0, until))


def thermal_guard(s: IntervalSearch, plan: Plan) -> Plan:
    """If the plan lets a winding or housing reach its limit within the horizon, spread
    the heat instead: toward the δ that equalises the two motors' predicted peak excess
    over their limits (the least hot peak the split can give), as far as the ΔT bound
    allows. Beyond that only a thermal stop helps, which stays with the supervisor."""
    pred = s.predict(plan.offset_a)
    if max(pred.thermal_excess_front_k, pred.thermal_excess_rear_k) <= 0.0:
        return plan
    tol = s.p.current_tolerance_a

    def front_worse(x: float) -> bool:  # front excess rises with δ, the rear's falls
        p = s.predict(x)
        return p.thermal_excess_front_k > p.thermal_excess_rear_k

    lo, hi = bisect(-s.span, s.span, front_worse, tol)
    d = 0.5 * (lo + hi)
    # ... but not beyond the ΔT bound: toward d from the plan only as far as it holds
    if not s.holds(s.predict(d)):
        if not s.holds(pred):
            return plan
        # from the plan (holds) toward d (does not), the last δ that holds
        if plan.offset_a < d:
            d = bisect(plan.offset_a, d, lambda x: not s.holds(s.predict(x)), tol)[0]
        else:
            d = bisect(d, plan.offset_a, lambda x: s.holds(s.predict(x)), tol)[1]
    return Plan(d, Binding.THERMAL_LIMIT_AHEAD, s.predict(d))


def tower_split(s: IntervalSearch, plan: Plan) -> Plan:
    """One offset cannot hold the bound across the next tower (the slope, and with it the
    channels' heat, jumps there): plan two, δ_a up to the tower and δ_b after it. δ_a is the
    offset nearest 0 that holds the bound up to the tower, moved toward what the stretch
    after the tower needs only as far as that needs (pre-positioning), never beyond the
    bound before the tower. Returns ``plan`` unchanged when no tower is ahead within the
    horizon or the stretch before it cannot be held either."""
    r = s.predictor.route
    k, target, span = s.k, s.target, s.span
    tower, end = int(r.next_tower[k]), int(r.stretch_end[k])
    if not k < tower < end:
        return plan
    window = _pre_tower_window(s, tower)
    if window is None:
        return plan
    lo_a, hi_a = window

    def post(da: float, db: float) -> Prediction:
        return s.rollout([k, tower, end], [da, db, 0.0])

    da = min(max(0.0, lo_a), hi_a)
    base = post(da, 0.0)
    if s.holds(base):
        return Plan(da, Binding.TEMPERATURE_DIFFERENCE, base)
    low_side = -base.min_difference_k - target > base.max_difference_k - target
    sign = 1.0 if low_side else -1.0

    def fixed(p: Prediction) -> bool:
        return p.min_difference_k >= -target if low_side else p.max_difference_k <= target

    # can the stretch after the tower be held from δ_a with its own (extreme) offset?
    if not fixed(post(da, sign * span)):
        edge = hi_a if low_side else lo_a  # pre-position toward it, within the bound
        if not fixed(post(edge, sign * span)):
            return Plan(
                edge,
                s.reason(post(edge, sign * span), "rear_hotter" if low_side else "front_hotter"),
                post(edge, sign * span),
            )
        if low_side:
            da = _boundary(s, da, edge, True, lambda d: fixed(post(d, span)))
        else:
            da = _boundary(s, edge, da, False, lambda d: fixed(post(d, -span)))
    return Plan(da, Binding.TEMPERATURE_DIFFERENCE, post(da, sign * span))


def _boundary(
    s: IntervalSearch, lo: float, hi: float, good_at_hi: bool, f: Callable[[float], bool]
) -> float:
    """Boundary of a monotone predicate f on [lo, hi] (good at hi if good_at_hi)."""
    lo, hi = bisect(lo, hi, lambda x: f(x) == good_at_hi, s.p.current_tolerance_a)
    return hi if good_at_hi else lo


def _pre_tower_window(s: IntervalSearch, tower: int) -> tuple[float, float] | None:
    """The window [lo_a, hi_a] of offsets that hold the bound before the tower (None: empty)."""
    k, target, span = s.k, s.target, s.span

    def pre(da: float) -> Prediction:
        return s.rollout([k, tower], [da, 0.0])

    if pre(-span).min_before_k < -target:
        lo_a = _boundary(s, -span, span, True, lambda d: pre(d).min_before_k >= -target)
    else:
        lo_a = -span
    if pre(span).max_before_k > target:
        hi_a = _boundary(s, -span, span, False, lambda d: pre(d).max_before_k <= target)
    else:
        hi_a = span
    return None if lo_a > hi_a else (lo_a, hi_a)


def near_clip(s: IntervalSearch, plan: Plan) -> Plan:
    """Hold the bound over the near window first (see :attr:`AllocatorParams.near_window_m`):
    the far plan's δ, moved as little as needed to keep the near segments within it."""
    if s.p.near_window_m <= 0.0:
        return plan
    r = s.predictor.route
    k, target, span = s.k, s.target, s.span
    end = min(
        int(r.next_tower[k]),
        k + max(int(s.p.near_window_m / s.p.segment_m), 1),
        int(r.stretch_end[k]),
    )
    end = max(end, k + 1)
    d = plan.offset_a
    near = s.predict(d, end)
    tol = s.p.current_tolerance_a
    if near.max_before_k > target:  # front too hot soon: less front current
        if s.predict(-span, end).max_before_k > target:
            return plan  # the near bound cannot be held either: the plan's compromise

        new = bisect(-span, d, lambda x: s.predict(x, end).max_before_k > target, tol)[0]
    elif near.min_before_k < -target:  # rear too hot soon: more front current
        if s.predict(span, end).min_before_k < -target:
            return plan
        new = bisect(d, span, lambda x: s.predict(x, end).min_before_k >= -target, tol)[1]
    else:
        return plan
    pred = s.predict(new, end)
    if pred.max_before_k > target or pred.min_before_k < -target:
        # two-sided even near the robot (the windings' fast node makes ΔT very sensitive
        # to δ): the δ that balances the two near violations
        balanced = s.balance(end, before=True)
        new = balanced.offset_a
        if max(balanced.prediction.max_before_k, -balanced.prediction.min_before_k) > target:
            return Plan(new, balanced.binding, plan.prediction)
    return Plan(new, Binding.TEMPERATURE_DIFFERENCE, plan.prediction)
