"""The route's segments as the window NLP takes them (:mod:`linewalk.control.optimal.window_nlp`):
the per-segment parameter table and bounds, what a solve holds and what it returns."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from linewalk.control.optimal.limits import adhesion_currents_a
from linewalk.core.models import battery, channels, gearhead
from linewalk.core.units import GRAVITY_M_PER_S2

if TYPE_CHECKING:
    from linewalk.control.optimal.route import Route
    from linewalk.core.drivetrain import Drivetrain

#: rows of the per-segment parameter table (:class:`SegmentTable`)
ROWS = (
    "braking",  # 1 on braking segments, 0 on servo and padding segments
    "emf_v",  # back-EMF on braking segments (0 elsewhere) [V]
    "demand_n",  # braking force demand [N]
    "no_load_loss_front_w",
    "no_load_loss_rear_w",
    "duration_s",  # 0 on padding segments
    "servo_front_a0",  # I_front = a0 + a1·s on servo segments (0 on braking segments) [A]
    "servo_front_a1",
    "servo_rear_a0",
    "servo_rear_a1",
    "split_weight",  # 1 where the servo split is a decision (its copper-loss tie-break)
)
N_ROWS = len(ROWS) + 12  # and the six held-loss coefficients of each motor
IDENTITY_STEP = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)


@dataclass(frozen=True)
class SegmentTable:
    """A route's segments as the window NLP takes them: the parameter rows and the per-segment
    bounds, each an array over the route's segments (see :data:`_ROWS`)."""

    data: np.ndarray  # (len(_ROWS), n) without the step coefficients
    share_lower: np.ndarray
    share_upper: np.ndarray
    share_guess: np.ndarray
    max_duty: np.ndarray  # u's upper bound (0 off braking segments)
    rear_cap_a: np.ndarray  # i_2 ≤ adhesion μ·N_rear (∞ off braking segments) [A]
    front_cap_a: np.ndarray  # I_1 ≤ min(converter, derated rating, adhesion μ·N_front) [A]
    guess_i2_a: np.ndarray  # the initial guess: front at I_mpp, rear the rest
    guess_u: np.ndarray

    @property
    def size(self) -> int:
        return int(self.data.shape[1])


def segment_table(
    route: Route,
    drivetrain: Drivetrain,
    ambient_c: float,
    adhesion_coefficient: float,
    rated_front_a: float,
    servo_split: bool,
) -> SegmentTable:
    """The parameter rows and bounds of every segment of ``route`` at ambient ``ambient_c``
    [°C] (the initial guess at the windings 20 K above it)."""
    dt = drivetrain
    robot = dt.robot
    front, rear = dt.front, dt.rear
    k1, k2 = front.torque_constant_n_m_per_a, rear.torque_constant_n_m_per_a
    g = dt.gearhead
    fps = gearhead.braking_force_per_shaft_torque_per_m(
        g.ratio, g.back_driving_efficiency, robot.wheel_radius_m
    )
    conv, chop = robot.regen_converter, robot.brake_chopper
    weight = robot.mass_kg * GRAVITY_M_PER_S2
    mu = adhesion_coefficient
    tau = rear.inductance_h / (rear.resistance_ohm(ambient_c + 30.0) + chop.resistance_ohm)
    period = 1 / chop.pwm_frequency_hz
    r1n = front.resistance_ohm(ambient_c + 20.0)
    r2n = rear.resistance_ohm(ambient_c + 20.0)
    n = len(route.start_m)
    data = np.zeros((len(ROWS), n))
    share_lo, share_hi, share_0 = np.zeros(n), np.zeros(n), np.zeros(n)
    max_duty, rear_cap = np.zeros(n), np.full(n, math.inf)
    front_cap = np.full(n, math.inf)
    guess_i2, guess_u = np.zeros(n), np.zeros(n)
    rows = {name: data[i] for i, name in enumerate(ROWS)}
    rows["no_load_loss_front_w"][:] = route.no_load_loss_front_w
    rows["no_load_loss_rear_w"][:] = route.no_load_loss_rear_w
    rows["duration_s"][:] = route.duration_s
    for k in range(n):
        if route.braking[k]:
            emf = float(route.emf_v[k])
            demand = float(route.demand_n[k])
            rows["braking"][k] = 1.0
            rows["emf_v"][k] = emf
            rows["demand_n"][k] = demand
            max_duty[k] = chop.max_duty
            # the adhesion caps, the wheels braking the whole demand (braking loads the rear)
            slope = float(route.slope_angle_rad[k])
            adh_f, rear_cap[k] = adhesion_currents_a(dt, mu, weight, fps, demand, slope)
            front_cap[k] = min(conv.max_input_current_a, rated_front_a, adh_f)
            d_total = gearhead.braking_current_a(
                demand, fps, front.friction_torque_n_m + rear.friction_torque_n_m, 1.0
            )  # k_1·I_1 + k_2·i_2 [N·m]
            mpp = channels.front_max_power_current_a(
                emf, r1n, conv.forward_voltage_v, conv.conduction_resistance_ohm
            )
            want_i2 = max(d_total - k1 * mpp, 0.0) / k2
            pk = emf / (r2n + chop.resistance_ohm)
            m_req = (
                min(
                    want_i2 / pk,
                    0.9 * channels.chopper_waveform(chop.max_duty, tau, period).mean_per_peak,
                )
                if pk > 0
                else 0.0
            )
            guess_u[k] = channels.chopper_duty_for_mean(m_req, tau, period, chop.max_duty)
            guess_i2[k] = pk * channels.chopper_waveform(guess_u[k], tau, period).mean_per_peak
        elif servo_split and route.servo_share_min[k] <= route.servo_share_max[k]:
            lo, hi = float(route.servo_share_min[k]), float(route.servo_share_max[k])
            share_lo[k], share_hi[k] = lo, hi
            share_0[k] = min(max(float(route.servo_share_nominal[k]), lo), hi)
            rows["servo_front_a0"][k] = route.servo_front_a0[k]
            rows["servo_front_a1"][k] = route.servo_front_a1[k]
            rows["servo_rear_a0"][k] = route.servo_rear_a0[k]
            rows["servo_rear_a1"][k] = route.servo_rear_a1[k]
            rows["split_weight"][k] = 1.0
        else:
            rows["servo_front_a0"][k] = route.servo_current_front_a[k]
            rows["servo_rear_a0"][k] = route.servo_current_rear_a[k]
    return SegmentTable(
        data, share_lo, share_hi, share_0, max_duty, rear_cap, front_cap, guess_i2, guess_u
    )


@dataclass(frozen=True)
class WindowLimits:
    """What a solve holds: the |T_w1 − T_w2| bound [K], the winding and housing limits [°C],
    the converter output the battery accepts [W], ambient [°C]; ``segment_ambient_c``: the
    ambient of each of the table's segments instead [°C] (a forecast over the mission)."""

    bound_k: float
    winding_limit_c: float
    housing_limit_c: float
    charge_power_w: float
    ambient_c: float
    segment_ambient_c: np.ndarray | None = None
    #: per node of the table (its segments + 1): the bound on T_w1 − T_w2 and on T_w2 − T_w1
    #: there instead of ``bound_k`` [K] (the certified offline optimum's tightened bounds)
    node_bound_k: tuple[np.ndarray, np.ndarray] | None = None

    def node_bounds_k(self, start: int, end: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The bounds (on T_w1 − T_w2, on T_w2 − T_w1) [K] at the nodes of segments ``start``
        to ``end``, padded to ``n`` + 1 nodes with ``bound_k``."""
        upper, lower = np.full(n + 1, self.bound_k), np.full(n + 1, self.bound_k)
        if self.node_bound_k is not None:
            used = end - start + 1
            upper[:used] = self.node_bound_k[0][start : end + 1]
            lower[:used] = self.node_bound_k[1][start : end + 1]
        return upper, lower

    def ambients_c(self, start: int, end: int, n: int) -> np.ndarray:
        """The ambient [°C] of segments ``start`` to ``end``, padded to ``n`` with the last."""
        if self.segment_ambient_c is None:
            return np.full(n, self.ambient_c)
        part = self.segment_ambient_c[start:end]
        return np.concatenate((part, np.full(n - len(part), part[-1])))


@dataclass(frozen=True)
class WindowSolution:
    """One solve over ``segments`` segments (padding included; ``used`` of them real)."""

    success: bool
    status: str
    used: int
    state: np.ndarray  # (4, N+1): T_w1, T_s1, T_w2, T_s2 at the nodes [°C]
    front_current_a: np.ndarray  # (N,) I_1 on braking, the servo front current elsewhere
    rear_mean_current_a: np.ndarray
    rear_duty: np.ndarray
    servo_front_share: np.ndarray  # NaN where the share is not a decision
    shortfall_n: np.ndarray
    bound_slack_k: np.ndarray  # (N+1,)
    thermal_limit_slack_k: np.ndarray
    energy_j: float
    vector: np.ndarray  # the decision vector (the next solve's warm start)
    multipliers_x: np.ndarray  # its bounds' multipliers
    multipliers_g: np.ndarray  # the constraints' multipliers
    iterations: int


def charge_power_w(drivetrain: Drivetrain) -> float:
    """Converter output the battery accepts at its initial SOC, auxiliaries included [W]
    (the battery barely moves over a mission)."""
    robot = drivetrain.robot
    bat = robot.battery
    ocv = battery.open_circuit_voltage_v(
        bat.initial_state_of_charge,
        bat.cells_in_series,
        bat.cell_voltage_empty_v,
        bat.cell_voltage_full_v,
    )
    return battery.charge_acceptance_power_w(
        ocv, bat.max_charge_current_a, bat.internal_resistance_ohm, robot.auxiliary_power_w
    )


def table_split(rows: np.ndarray) -> np.ndarray:
    """Where the servo split is a decision in these parameter rows."""
    return np.asarray(rows[ROWS.index("split_weight")] > 0.5)
