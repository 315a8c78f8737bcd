"""The braking NLP over a window of route segments, built once per window length and solved
many times: the offline optimum solves it once over the whole mission from its initial
temperatures, the receding-horizon planner (``planner = "nlp"``) every ``replan_period_s``
over the next few hundred metres from the allocator's thermal state.

One graph serves every window of a given length, so nothing about a particular segment is in
its structure. Every segment carries the same decision variables — the rear mean current
i_2, the rear duty u, a force shortfall and the servo front share — and the same constraints;
the segment's data (mode flag, back-EMF, demand, no-load losses, duration, servo split
coefficients, the exact held-loss step coefficients of both motors) are NLP parameters, and
what differs between a braking and a servo segment is carried by the bounds passed at each
solve: on a servo segment u, the shortfall and the front current's limits are void (the duty
and the shortfall fixed at 0, the limits at ±∞) and the share has its window (or is fixed at
0 where the split is not a decision); on a braking segment the share is fixed at 0 and its
current coefficients are 0. The initial state is fixed by the bounds of the first node, the
|ΔT| bound and the thermal limits are the bounds of their rows. Padding segments (beyond the
end of the route) step the state by the identity and carry nothing.

Per segment (:mod:`linewalk.control.optimal.offline` describes the transcription in words):
- braking: I_1 = b·(k_1·I_1 + k_2·i_2 = F/f_ps − T_f1 − T_f2 closed with the shortfall), the
  chopper waveform ties i_2 to u at the rear winding's temperature, eq. 13, the converter's
  zero-power limit, min(converter rating, derated rating, adhesion μ·N_front), charge
  acceptance, rear RMS ≤ derated rating, i_2 ≤ adhesion μ·N_rear;
- servo: I_front = a_0 + a_1·s, I_rear = b_0 + b_1·s for the front share s;
- both: the two-node held-loss step of each motor (:func:`linewalk.core.models.thermal.held_loss_step`);
- per node: T_w1 − T_w2 within ± the bound (an L1-penalised slack), windings and housings
  below their limits (a penalised slack).
Objective: −Σ η·((E − V_d)·I_1 − (R_1 + R_c)·I_1²)·Δt plus the penalties [J].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from linewalk.control.optimal.window_table import (
    IDENTITY_STEP,
    N_ROWS,
    ROWS,
    SegmentTable,
    WindowLimits,
    WindowSolution,
    table_split,
)

# the models' modules, not their functions: every equation is called where it lives (a test
# spies on them)
from linewalk.core.models import channels, gearhead, motor, thermal

if TYPE_CHECKING:
    from linewalk.core.drivetrain import Drivetrain

#: penalty [J per K·node] on the ΔT-bound and thermal-limit slacks, and [J per N·segment] on
#: a force shortfall
BOUND_PENALTY_J_PER_K = 1.0e4
SHORTFALL_PENALTY_J_PER_N = 1.0e4
#: weight of the servo copper loss [J/J] in the objective: a tie-break between torque splits
#: (the objective is the recovered energy; driving losses are not part of it)
SERVO_COPPER_WEIGHT = 1.0e-3

#: constraint rows per segment and per node, and each block's entries per segment or node
_SEGMENT_ROWS, _NODE_ROWS = 10, 6
_VARIABLE_WIDTHS = (4, 1, 1, 1, 1, 1, 1)
_CONSTRAINT_WIDTHS = (_SEGMENT_ROWS, _NODE_ROWS)
#: IPOPT's options for a solve started from a previous solution and its multipliers
WARM_START_OPTIONS: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "mu_init": 1e-4,
}


class _SegmentTerms(NamedTuple):
    """One segment's part of the NLP: its constraint rows, its energy to the battery [J], its
    split's copper penalty, and the front's and the rear's currents [A]."""

    rows: list[Any]
    energy: Any
    split_penalty: Any
    front_a: Any
    rear_a: Any


class WindowNLP:
    """The NLP over ``segments`` segments for ``drivetrain``, built once (CasADi SX, IPOPT);
    :meth:`solve` sets the window's data, initial state, limits and initial guess."""

    def __init__(
        self,
        drivetrain: Drivetrain,
        rated_front_a: float,
        rated_rear_a: float,
        segments: int,
        max_iterations: int = 500,
        tolerance: float = 1e-7,
        warm_start: bool = False,
    ) -> None:
        import casadi as ca

        self.dt = drivetrain
        self.n = n = segments
        self.rated_rear_a = rated_rear_a
        self._coefficients: dict[tuple[str, float], tuple[float, ...]] = {}
        sym: Any = ca.SX.sym  # (symbols typed Any: the models annotate floats)
        x = sym("x", 4, n + 1)  # T_w1, T_s1, T_w2, T_s2 at the nodes
        i2, u, short, share = sym("i2", n), sym("u", n), sym("short", n), sym("share", n)
        slack, heat = sym("slack", n + 1), sym("heat", n + 1)
        self._blocks = _variable_blocks(n)
        vec = ca.vertcat(ca.vec(x), i2, u, short, share, slack, heat)
        par = sym("p", N_ROWS, n)
        ambient = sym("ambient", n)  # per segment
        energy: Any = 0
        penalty: Any = 0
        g_rows: list[Any] = []
        i1_out, i2_out = [], []
        for k in range(n):
            seg = self._segment(
                par[:, k], x[:, k], x[:, k + 1], i2[k], u[k], short[k], share[k], ambient[k]
            )
            g_rows += seg.rows
            energy = energy + seg.energy
            penalty = penalty + SHORTFALL_PENALTY_J_PER_N * short[k]
            # tie-break among splits that keep the bound: the least driving copper loss
            penalty = penalty + seg.split_penalty
            i1_out.append(seg.front_a)
            i2_out.append(seg.rear_a)
        diff = x[0, :] - x[2, :]
        for j in range(n + 1):
            g_rows += [
                diff[j] - slack[j],
                diff[j] + slack[j],
                x[0, j] - heat[j],
                x[2, j] - heat[j],
                x[1, j] - heat[j],
                x[3, j] - heat[j],
            ]
        penalty = penalty + BOUND_PENALTY_J_PER_K * (ca.sum1(slack) + ca.sum1(heat))
        p_all = ca.vertcat(ca.vec(par), ambient)
        nlp = {"x": vec, "p": p_all, "f": -energy + penalty, "g": ca.vertcat(*g_rows)}
        self._solver = ca.nlpsol(
            "window",
            "ipopt",
            nlp,
            {
                "print_time": False,
                "ipopt": {
                    "print_level": 0,
                    "max_iter": max_iterations,
                    "tol": tolerance,
                    "sb": "yes",
                    "mu_strategy": "adaptive",
                    **(WARM_START_OPTIONS if warm_start else {}),
                },
            },
        )
        self._outputs = ca.Function(
            "outputs", [vec, p_all], [ca.vertcat(*i1_out), ca.vertcat(*i2_out), energy]
        )

    def _segment(
        self,
        par: Any,
        node: Any,
        next_node: Any,
        i2: Any,
        u: Any,
        short: Any,
        share: Any,
        ambient: Any,
    ) -> _SegmentTerms:
        """One segment's constraint rows and terms: the thermal step of both motors from
        ``node`` to ``next_node``, the rear's chopper, the front's current closing the force
        balance (with the rear's and the shortfall's), the converter's output, the channels'
        limits (``par``: the segment's data column)."""
        front, rear = self.dt.front, self.dt.rear
        robot = self.dt.robot
        conv, chop = robot.regen_converter, robot.brake_chopper
        k1, k2 = front.torque_constant_n_m_per_a, rear.torque_constant_n_m_per_a
        tf1, tf2 = front.friction_torque_n_m, rear.friction_torque_n_m
        g = self.dt.gearhead
        fps = gearhead.braking_force_per_shaft_torque_per_m(
            g.ratio, g.back_driving_efficiency, robot.wheel_radius_m
        )
        b, emf, demand, p0f, p0r, dur, a0, a1, c0, c1, w_split = (par[i] for i in range(len(ROWS)))
        cf_k = tuple(par[len(ROWS) + i] for i in range(6))
        cr_k = tuple(par[len(ROWS) + 6 + i] for i in range(6))
        tw1, ts1, tw2, ts2 = node[0], node[1], node[2], node[3]
        r1 = motor.winding_resistance_ohm(
            tw1,
            front.resistance_ref_ohm,
            front.reference_temperature_c,
            front.temperature_coefficient_per_k,
        )
        r2 = motor.winding_resistance_ohm(
            tw2,
            rear.resistance_ref_ohm,
            rear.reference_temperature_c,
            rear.temperature_coefficient_per_k,
        )
        i1 = b * gearhead.braking_current_a(demand - short, fps, tf1 + tf2 + k2 * i2, k1)
        peak = emf / (r2 + chop.resistance_ohm)
        # the chopper's τ/T at the winding's temperature
        ratio = rear.inductance_h * chop.pwm_frequency_hz / (r2 + chop.resistance_ohm)
        mean_pp, rms_pp, _ = channels.chopper_shape(u, ratio)
        out_w = channels.converter_output_power_w(
            emf, i1, r1, conv.forward_voltage_v, conv.conduction_resistance_ohm, conv.efficiency
        )
        cf = a0 + a1 * share
        cr = c0 + c1 * share
        p1 = thermal.heat_input_w(r1, i1 * i1 + cf * cf, p0f)
        p2 = thermal.heat_input_w(r2, peak * peak * rms_pp + cr * cr, p0r)
        tw1n, ts1n = thermal.held_loss_step(cf_k, tw1, ts1, p1, ambient)
        tw2n, ts2n = thermal.held_loss_step(cr_k, tw2, ts2, p2, ambient)
        rows = [
            next_node[0] - tw1n,
            next_node[1] - ts1n,
            next_node[2] - tw2n,
            next_node[3] - ts2n,
            i2 - peak * mean_pp,
            i1,  # within [0, cap] on braking segments
            i1 - channels.regen_circuit_current_a(emf, r1, robot.battery.internal_resistance_ohm),
            i1
            - channels.converter_zero_power_current_a(
                emf, r1, conv.forward_voltage_v, conv.conduction_resistance_ohm
            ),
            out_w,  # charge acceptance
            peak * peak * rms_pp,  # rear RMS² ≤ derated rating²
        ]
        split_penalty = SERVO_COPPER_WEIGHT * w_split * (r1 * cf * cf + r2 * cr * cr) * dur
        return _SegmentTerms(rows, out_w * dur, split_penalty, i1 + cf, i2 + cr)

    def _step_coefficients(self, unit: str, duration_s: float) -> tuple[float, ...]:
        key = (unit, duration_s)
        if key not in self._coefficients:
            motor = self.dt.front if unit == "front" else self.dt.rear
            self._coefficients[key] = (
                thermal.held_loss_coefficients(motor.thermal, duration_s)
                if duration_s > 0.0
                else IDENTITY_STEP
            )
        return self._coefficients[key]

    def guess(self, table: SegmentTable, start: int, state: list[float]) -> np.ndarray:
        """The cold initial guess for a window from segment ``start``: the state held, the
        front at I_mpp and the rear the rest, the shares nominal, no slack."""
        n = self.n
        end = min(start + n, table.size)
        used = end - start
        blocks = [np.tile(np.asarray(state, float), n + 1)]
        for arr in (table.guess_i2_a, table.guess_u):
            v = np.zeros(n)
            v[:used] = arr[start:end]
            blocks.append(v)
        blocks.append(np.zeros(n))
        s = np.zeros(n)
        s[:used] = table.share_guess[start:end]
        blocks += [s, np.zeros(n + 1), np.zeros(n + 1)]
        return np.concatenate(blocks)

    def shifted(self, previous: WindowSolution, shift: int, fresh: np.ndarray) -> np.ndarray:
        """``previous``'s decision vector moved on by ``shift`` segments (the new window starts
        at its segment ``shift``), ``fresh``'s values where it has none."""
        old_n = len(previous.front_current_a)
        return _shift(previous.vector, _variable_blocks(old_n), fresh, self._blocks, shift)

    def shifted_multipliers(
        self, previous: WindowSolution, shift: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``previous``'s multipliers (bounds, constraints) moved on by ``shift`` segments,
        zero where it has none."""
        old_n, n = len(previous.front_current_a), self.n
        lam_x = _shift(
            previous.multipliers_x,
            _variable_blocks(old_n),
            np.zeros(sum(self._blocks)),
            self._blocks,
            shift,
        )
        new_g = _constraint_blocks(n)
        lam_g = _shift(
            previous.multipliers_g, _constraint_blocks(old_n), np.zeros(sum(new_g)), new_g, shift
        )
        return lam_x, lam_g

    def _variable_bounds(
        self, table: SegmentTable, start: int, end: int, state: list[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The decision vector's bounds: the first node's state fixed, the rear's mean current
        within its cap, the duty within the chopper's, a shortfall only where the chopper can
        brake, the shares within their windows, the slacks non-negative."""
        n, used = self.n, end - start
        inf = math.inf
        lbx_b = [np.full(4 * (n + 1), -inf)]
        ubx_b = [np.full(4 * (n + 1), inf)]
        lbx_b[0][:4] = ubx_b[0][:4] = state
        pad = np.zeros(n - used)
        rear_cap = np.concatenate((table.rear_cap_a[start:end], np.full(n - used, inf)))
        lbx_b += [np.full(n, -inf), np.zeros(n), np.zeros(n)]
        short_hi = np.concatenate((np.where(table.max_duty[start:end] > 0, inf, 0.0), pad))
        ubx_b += [rear_cap, np.concatenate((table.max_duty[start:end], pad)), short_hi]
        lbx_b.append(np.concatenate((table.share_lower[start:end], pad)))
        ubx_b.append(np.concatenate((table.share_upper[start:end], pad)))
        lbx_b += [np.zeros(n + 1), np.zeros(n + 1)]
        ubx_b += [np.full(n + 1, inf), np.full(n + 1, inf)]
        return np.concatenate(lbx_b), np.concatenate(ubx_b)

    def _constraint_bounds(
        self,
        table: SegmentTable,
        start: int,
        end: int,
        braking: np.ndarray,
        limits: WindowLimits,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The constraints' bounds: the dynamics exact, the channels' limits on braking
        segments (free elsewhere), the ΔT bound and the thermal limits at every node."""
        n, used = self.n, end - start
        inf = math.inf
        lbg: list[float] = []
        ubg: list[float] = []
        cap = np.concatenate((table.front_cap_a[start:end], np.full(n - used, inf)))
        rated_sq = self.rated_rear_a**2
        for k in range(n):
            on = bool(braking[k])
            lbg += [0.0] * 5 + [0.0 if on else -inf] + [-inf] * 4
            ubg += [0.0] * 5 + [
                cap[k],
                0.0 if on else inf,
                0.0 if on else inf,
                limits.charge_power_w if on else inf,
                rated_sq if on else inf,
            ]
        wl, hl = limits.winding_limit_c, limits.housing_limit_c
        upper, lower = limits.node_bounds_k(start, end, n)
        for j in range(n + 1):
            lbg += [-inf, -float(lower[j]), -inf, -inf, -inf, -inf]
            ubg += [float(upper[j]), inf, wl, wl, hl, hl]
        return np.asarray(lbg), np.asarray(ubg)

    def solve(
        self,
        table: SegmentTable,
        start: int,
        state: list[float],
        limits: WindowLimits,
        first_fraction: float = 1.0,
        initial: np.ndarray | None = None,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> WindowSolution:
        """Solve from segment ``start`` (of which ``first_fraction`` is still ahead) with the
        thermal ``state`` (T_w1, T_s1, T_w2, T_s2) [°C] at its start, over the next
        :attr:`n` segments or to the end of ``table`` (padding after it)."""
        n = self.n
        end = min(start + n, table.size)
        used = end - start
        rows = np.zeros((N_ROWS, n))
        rows[: len(ROWS), :used] = table.data[:, start:end]
        durations = rows[ROWS.index("duration_s")]
        durations[0] *= first_fraction
        for k in range(n):
            rows[len(ROWS) : len(ROWS) + 6, k] = self._step_coefficients("front", durations[k])
            rows[len(ROWS) + 6 :, k] = self._step_coefficients("rear", durations[k])
        p = np.concatenate((rows.ravel(order="F"), limits.ambients_c(start, end, n)))
        lbx, ubx = self._variable_bounds(table, start, end, state)
        braking = rows[0] > 0.5
        lbg, ubg = self._constraint_bounds(table, start, end, braking, limits)
        x0 = self.guess(table, start, state) if initial is None else initial
        duals = {}
        if multipliers is not None:
            duals = {"lam_x0": multipliers[0], "lam_g0": multipliers[1]}
        sol = self._solver(
            **duals,
            x0=x0,
            p=p,
            lbx=lbx,
            ubx=ubx,
            lbg=lbg,
            ubg=ubg,
        )
        stats = self._solver.stats()
        v = np.asarray(sol["x"]).ravel()
        i1, i2_all, energy = self._outputs(v, p)
        parts = np.split(v, np.cumsum(self._blocks)[:-1])
        xs = parts[0].reshape(n + 1, 4).T
        shares = np.where(table_split(rows), parts[4], np.nan)
        return WindowSolution(
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "failed")),
            used=used,
            state=xs,
            front_current_a=np.asarray(i1).ravel(),
            rear_mean_current_a=np.asarray(i2_all).ravel(),
            rear_duty=np.where(braking, parts[2], 0.0),
            servo_front_share=shares,
            shortfall_n=np.where(braking, parts[3], 0.0),
            bound_slack_k=np.maximum(parts[5], 0.0),
            thermal_limit_slack_k=np.maximum(parts[6], 0.0),
            energy_j=float(energy),
            vector=v,
            multipliers_x=np.asarray(sol["lam_x"]).ravel(),
            multipliers_g=np.asarray(sol["lam_g"]).ravel(),
            iterations=int(stats.get("iter_count", 0)),
        )


def _variable_blocks(n: int) -> tuple[int, ...]:
    """The sizes of the decision vector's blocks over ``n`` segments: the states at the nodes,
    i_2, u, shortfall, share, the bound's and the limits' slacks at the nodes."""
    return (4 * (n + 1), n, n, n, n, n + 1, n + 1)


def _constraint_blocks(n: int) -> tuple[int, ...]:
    """The sizes of the constraint rows' blocks: ten per segment, six per node."""
    return (_SEGMENT_ROWS * n, _NODE_ROWS * (n + 1))


def _shift(
    old: np.ndarray,
    old_blocks: tuple[int, ...],
    fresh: np.ndarray,
    new_blocks: tuple[int, ...],
    shift: int,
) -> np.ndarray:
    """``old`` block by block moved on by ``shift`` segments or nodes into the layout of
    ``fresh`` (whose values fill the rest)."""
    olds = np.split(old, np.cumsum(old_blocks)[:-1])
    news = np.split(fresh, np.cumsum(new_blocks)[:-1])
    widths = _VARIABLE_WIDTHS if len(old_blocks) == len(_VARIABLE_WIDTHS) else _CONSTRAINT_WIDTHS
    out = []
    for o, f, width in zip(olds, news, widths, strict=True):
        take = max(min(len(f) // width, len(o) // width - shift), 0)
        v = f.copy()
        v[: take * width] = o[shift * width : (shift + take) * width]
        out.append(v)
    return np.concatenate(out)
