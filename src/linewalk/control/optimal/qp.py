"""The experimental plan search (``planner = "qp"``): offsets on blocks of the horizon, chosen
by a small QP on the linearised bound (OSQP)."""

from __future__ import annotations

import math

import numpy as np

from linewalk.control.optimal.predictor import Predictor
from linewalk.control.optimal.search import Plan, bound_target_k, infeasible_binding
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.vocabulary import Binding

#: most offset blocks in the look-ahead QP
MAX_BLOCKS = 7
#: weight of the worst-case bound violation in the QP [J per K] (dominates the energy terms)
VIOLATION_WEIGHT_J_PER_K = 1.0e6


def solve_offset_qp(
    a: np.ndarray,
    sens: np.ndarray,
    delta0: np.ndarray,
    weights: np.ndarray,
    target: float,
    span: float,
) -> np.ndarray | None:
    """OSQP on the linearised bound (see :func:`plan_qp`); None if it fails."""
    import osqp
    from scipy import sparse

    n, nb = sens.shape
    # variables: δ (nb), t; the prediction is a + S·(δ − δ0)
    offset = a - sens @ delta0
    p_mat = sparse.diags(np.concatenate((2.0 * weights, [1.0])), format="csc")
    q = np.concatenate((np.zeros(nb), [VIOLATION_WEIGHT_J_PER_K]))
    ones = np.ones((n, 1))
    a_mat = sparse.vstack(
        [
            sparse.csc_matrix(np.hstack((sens, -ones))),
            sparse.csc_matrix(np.hstack((sens, ones))),
            sparse.eye(nb + 1, format="csc"),
        ],
        format="csc",
    )
    inf = np.inf
    lower = np.concatenate((np.full(n, -inf), -target - offset, np.full(nb, -span), [0.0]))
    upper = np.concatenate((target - offset, np.full(n, inf), np.full(nb, span), [inf]))
    solver = osqp.OSQP()
    solver.setup(
        p_mat,
        q,
        a_mat,
        lower,
        upper,
        verbose=False,
        eps_abs=1e-6,
        eps_rel=1e-6,
        max_iter=4000,
        polishing=True,
    )
    res = solver.solve()
    if res.x is None or not np.all(np.isfinite(res.x)):
        return None
    return np.clip(res.x[:nb], -span, span)


def plan_qp(predictor: Predictor, params: AllocatorParams, position_m: float) -> Plan:
    """Choose the front offset by a small QP over blocks of the horizon.

    Offsets δ_b on blocks of growing length (the first is applied now); the predicted
    T_w1 − T_w2 at every segment end is linearised in δ (forward differences of the
    rollout; it is monotone in each δ_b), and OSQP solves

        min Σ_b w_b·δ_b² + ρ·t   s.t.  −(B' + t) ≤ ΔT_j(δ) ≤ B' + t,  t ≥ 0,  |δ_b| ≤ δ_max

    with w_b = Σ η·(R_1 + R_c)·Δt over the block's braking segments (the exact energy cost of
    an unclipped offset) and ρ large, so the least worst-case violation comes first and the
    least energy second. Two Gauss-Newton passes absorb the clipping at the limits."""
    r = predictor.route
    k, frac = predictor.segment_at(position_m)
    target = bound_target_k(params, predictor.start.difference_std_k)
    base_traj: list[float] = []
    base = predictor.rollout(k, [k], [0.0], frac, base_traj)
    if base.max_difference_k <= target and base.min_difference_k >= -target:
        return Plan(0.0, "", base)
    edges, weights = _blocks(predictor, k, int(r.stretch_end[k]))
    nb = len(edges)
    span = predictor.conv_max_a + 1.0
    delta = [0.0] * nb
    traj = base_traj
    eps = 0.1
    sens_ok: list[bool] | None = None
    for _ in range(2):
        a = np.asarray(traj)
        sens = np.zeros((a.size, nb))
        for b in range(nb):
            trial = list(delta)
            trial[b] += eps if trial[b] + eps <= span else -eps
            t_traj: list[float] = []
            predictor.rollout(k, edges, trial, frac, t_traj)
            sens[:, b] = (np.asarray(t_traj) - a) / (trial[b] - delta[b])
        sens_ok = [bool(v) for v in (np.abs(sens).max(axis=0) > 1e-6)]
        x = solve_offset_qp(a, sens, np.asarray(delta), np.asarray(weights), target, span)
        if x is None:
            break
        delta = [float(v) for v in x]
        traj = []
        predictor.rollout(k, edges, delta, frac, traj)
    pred = predictor.rollout(k, edges, delta, frac)
    now = delta[0]
    if sens_ok is not None and not sens_ok[0]:  # the route sees no room now: the plant may
        now = next(
            (d for d, ok in zip(delta, sens_ok, strict=False) if ok), 0.0
        )  # act as planned next
    above = pred.max_difference_k - target
    below = -target - pred.min_difference_k
    if max(above, below) > 0.02:
        side = "front_hotter" if above >= below else "rear_hotter"
        return Plan(now, infeasible_binding(r, pred, side), pred)
    return Plan(now, Binding.TEMPERATURE_DIFFERENCE if abs(now) > 1e-4 else "", pred)


def _blocks(predictor: Predictor, k: int, end: int) -> tuple[list[int], list[float]]:
    """The blocks' first segments (growing lengths, at most :data:`MAX_BLOCKS`) and their
    energy weights Σ η·(R_1 + R_c)·Δt over their braking segments [J/A²]."""
    edges = [k]
    size = 2
    while edges[-1] + size < end and len(edges) < MAX_BLOCKS:
        edges.append(edges[-1] + size)
        size = math.ceil(size * 1.7)
    bounds = [*edges[1:], end]
    eta = predictor.dt.robot.regen_converter.efficiency
    r1 = (
        predictor.dt.front.resistance_ohm(predictor.start.state[0])
        + predictor.conduction_resistance_ohm
    )
    dur, braking = predictor.segment_duration_s, predictor.segment_braking
    weights = []
    for b in range(len(edges)):
        seg = range(edges[b], bounds[b])
        w = sum(dur[j] for j in seg if braking[j]) * eta * r1
        weights.append(max(w, 1e-3))
    return edges, weights
