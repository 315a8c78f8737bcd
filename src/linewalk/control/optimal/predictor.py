"""The plans' predictor: both motors' windings and housings along the route ahead for a given
front-current offset (:meth:`Predictor.rollout`), and the front current's window on one braking
segment (:meth:`Predictor.segment_window`)."""

from __future__ import annotations

import math

import numpy as np

from linewalk.control.braking import BrakingModel
from linewalk.control.optimal.chopper import CHOPPER_TABLE_STEP_K, ChopperTable, ChopperTables
from linewalk.control.optimal.limits import adhesion_currents_a
from linewalk.control.optimal.plan_state import PlanState
from linewalk.control.optimal.propagator import Propagator
from linewalk.control.optimal.records import Prediction, SegmentWindow
from linewalk.control.optimal.route import Route
from linewalk.control.servo_split import balancing_share
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.models.channels import (
    converter_zero_power_current_a,
    front_max_power_current_a,
    regen_circuit_current_a,
)
from linewalk.core.models.gearhead import (
    braking_current_a,
    braking_force_n,
    braking_force_per_shaft_torque_per_m,
)
from linewalk.core.models.motor import winding_resistance_ohm
from linewalk.core.models.thermal import heat_input_w, held_loss_step
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.params.safety import SafetyLimits
from linewalk.core.units import GRAVITY_M_PER_S2
from linewalk.core.vocabulary import Binding

#: the first (partly travelled) segment is predicted in multiples of 1/FRACTION_STEPS of it
FRACTION_STEPS = 16


class Predictor:
    """Predicts both motors from the plan's start state (the estimator's) over the route; the front current on
    braking segments is I_mpp + an offset clipped to the segment's window, the servo segments
    take the balancing split (:func:`balancing_share`). ``funnel`` (excess above, excess below
    the bound now [K], segments) lets an existing excess persist while a plan is searched."""

    def __init__(
        self,
        drivetrain: Drivetrain,
        route: Route,
        params: AllocatorParams,
        model: BrakingModel,
        limits: SafetyLimits,
        start: PlanState,
        propagators: tuple[Propagator, Propagator],
    ) -> None:
        self.dt = drivetrain
        self.route = route
        self.p = params
        self.start = start
        self._prop_f, self._prop_r = propagators
        robot = drivetrain.robot
        g = drivetrain.gearhead
        self.fps = braking_force_per_shaft_torque_per_m(
            g.ratio, g.back_driving_efficiency, robot.wheel_radius_m
        )  # N per N·m
        conv = robot.regen_converter
        self._vd, self._rc = conv.forward_voltage_v, conv.conduction_resistance_ohm
        self._rs = robot.battery.internal_resistance_ohm
        self._conv_max = conv.max_input_current_a
        chop = robot.brake_chopper
        self._rz = chop.resistance_ohm
        top_c = max(drivetrain.rear.max_winding_temperature_c, limits.winding_stop_c) + 20.0
        self.chopper = ChopperTables(drivetrain.rear, chop, start.ambient_c, top_c)
        self.rated_front_a = model.rated_front_a
        self.rated_rear_a = model.rated_rear_a
        self.mu = params.adhesion(robot)
        # what the plans keep the windings and housings below (the supervisor's stop levels,
        # the motors' and the encoder's ratings, less margins) [°C]
        self.winding_limit_c = (
            min(
                drivetrain.front.max_winding_temperature_c,
                drivetrain.rear.max_winding_temperature_c,
                limits.winding_stop_c,
            )
            - params.winding_margin_k
        )
        self.housing_limit_c = (
            min(limits.flange_stop_c, robot.encoder_max_temperature_c) - params.housing_margin_k
        )
        self._weight = robot.mass_kg * GRAVITY_M_PER_S2
        self.predictions = 0
        self.funnel = (0.0, 0.0, 0)
        self._tables()
        for dur in set(route.duration_s.tolist()):  # warm the step-matrix caches
            for q in range(1, FRACTION_STEPS + 1):
                self._prop_f.coefficients(dur * q / FRACTION_STEPS)
                self._prop_r.coefficients(dur * q / FRACTION_STEPS)
        self.refresh_steps()

    def refresh_steps(self) -> None:
        """Each whole segment's step (thermal.held_loss_coefficients, from the propagators'
        caches); again after the propagators are retuned."""
        self._l_step_f = [self._prop_f.coefficients(dur) for dur in self.segment_duration_s]
        self._l_step_r = [self._prop_r.coefficients(dur) for dur in self.segment_duration_s]

    @property
    def conv_max_a(self) -> float:
        """The regenerative converter's largest input current [A]."""
        return self._conv_max

    @property
    def conduction_resistance_ohm(self) -> float:
        """The regenerative converter's conduction resistance R_c [Ω]."""
        return self._rc

    def _rear_mean_cap_a(self, peak_a: float, tab: ChopperTable) -> float:
        """Largest rear mean current: duty cap and derated RMS rating [A] (``tab``: the
        chopper at the rear winding's temperature)."""
        top = tab.mean_top * peak_a
        if peak_a <= 0.0:
            return 0.0
        ratio = (self.rated_rear_a / peak_a) ** 2
        if ratio >= tab.rms_top:
            return top
        return float(np.interp(ratio, tab.rms_sq, tab.mean)) * peak_a

    def segment_window(
        self, emf: float, demand: float, slope: float, tw1: float, tw2: float
    ) -> SegmentWindow:
        """The front current's window for a braking demand [N] at back-EMF ``emf`` [V] on
        ``slope`` [rad] with the windings at ``tw1``, ``tw2`` [°C]."""
        k1 = self.dt.front.torque_constant_n_m_per_a
        k2 = self.dt.rear.torque_constant_n_m_per_a
        tf1 = self.dt.front.friction_torque_n_m
        tf2 = self.dt.rear.friction_torque_n_m
        r1 = self.dt.front.resistance_ohm(tw1)
        r2 = self.dt.rear.resistance_ohm(tw2)
        mpp = front_max_power_current_a(emf, r1, self._vd, self._rc)
        adh_front, adh_rear = adhesion_currents_a(
            self.dt, self.mu, self._weight, self.fps, demand, slope
        )
        limits: tuple[tuple[float, str], ...] = (
            (regen_circuit_current_a(emf, r1, self._rs) if emf > 0 else 0.0, Binding.FRONT_LIMIT),
            (converter_zero_power_current_a(emf, r1, self._vd, self._rc), Binding.FRONT_LIMIT),
            (self._conv_max, Binding.FRONT_LIMIT),
            (self.rated_front_a, Binding.FRONT_RATED_CURRENT),
            (self.start.charge_limit_a, Binding.CHARGE_ACCEPTANCE),
            (adh_front, Binding.ADHESION_FRONT),
        )
        upper, up_name = min(limits)
        peak = emf / (r2 + self._rz)
        tab = self.chopper.at(tw2)
        cap = self._rear_mean_cap_a(peak, tab)
        at_duty = cap >= tab.mean_top * peak * (1 - 1e-9)
        low_name = Binding.REAR_DUTY_MAX if at_duty else Binding.REAR_RATED_CURRENT
        if adh_rear < cap:
            cap, low_name = adh_rear, Binding.ADHESION_REAR
        rear_force_cap = braking_force_n(cap, self.fps, tf2, k2)
        lower = max(braking_current_a(demand - rear_force_cap, self.fps, tf1, k1), 0.0)
        # the front takes all: the rear at zero current brakes with its friction alone
        rear_friction_n = braking_force_n(0.0, self.fps, tf2, k2)
        whole = max(braking_current_a(demand - rear_friction_n, self.fps, tf1, k1), 0.0)
        if whole < upper:
            upper, up_name = whole, "demand"
        return SegmentWindow(mpp, lower, upper, peak, cap, up_name, low_name)

    def _tables(self) -> None:
        """Per-segment route data as lists for the inner loop (no numpy calls per segment)."""
        r = self.route
        self.segment_braking: list[bool] = r.braking.tolist()
        self.segment_duration_s: list[float] = r.duration_s.tolist()
        self._l_emf = r.emf_v.tolist()
        self._l_demand = r.demand_n.tolist()
        self._l_slope = r.slope_angle_rad.tolist()
        self._l_sf = r.servo_current_front_a.tolist()
        self._l_sr = r.servo_current_rear_a.tolist()
        self._l_snom = r.servo_share_nominal.tolist()
        self._l_slo, self._l_shi = r.servo_share_min.tolist(), r.servo_share_max.tolist()
        self._l_sa0, self._l_sa1 = r.servo_front_a0.tolist(), r.servo_front_a1.tolist()
        self._l_sb0, self._l_sb1 = r.servo_rear_a0.tolist(), r.servo_rear_a1.tolist()
        self._l_p0f = r.no_load_loss_front_w.tolist()
        self._l_p0r = r.no_load_loss_rear_w.tolist()
        # adhesion limits and the current for the whole demand do not depend on temperature:
        # precompute per segment
        adh = [
            adhesion_currents_a(self.dt, self.mu, self._weight, self.fps, demand, slope)
            for demand, slope in zip(self._l_demand, self._l_slope, strict=True)
        ]
        self._l_adh_f = [a for a, _ in adh]
        self._l_adh_r = [a for _, a in adh]
        # the front current that takes the whole demand (the rear braking with its friction)
        front, rear = self.dt.front, self.dt.rear
        rear_friction_n = braking_force_n(
            0.0, self.fps, rear.friction_torque_n_m, rear.torque_constant_n_m_per_a
        )
        self._l_whole_f = [
            braking_current_a(
                demand - rear_friction_n,
                self.fps,
                front.friction_torque_n_m,
                front.torque_constant_n_m_per_a,
            )
            for demand in self._l_demand
        ]

    def predict(
        self, index: int, offset_a: float, first_fraction: float = 1.0, until: int | None = None
    ) -> Prediction:
        """Predict both motors from the model state over the route from segment ``index``
        (front current I_mpp + ``offset_a`` clipped to each segment's window on the segments
        before ``until``, I_mpp after)."""
        end = int(self.route.stretch_end[index])
        until = end if until is None else until
        return self.rollout(index, [index, until], [offset_a, 0.0], first_fraction)

    def rollout(
        self,
        index: int,
        edges: list[int],
        offsets: list[float],
        first_fraction: float = 1.0,
        trajectory: list[float] | None = None,
        end: int | None = None,
        state: list[float] | None = None,
    ) -> Prediction:
        """Predict from segment ``index`` with front offset ``offsets[b]`` on the segments from
        ``edges[b]`` to ``edges[b + 1]`` (0 beyond the last edge); append each segment's end
        T_w1 − T_w2 to ``trajectory`` if given. The prediction runs to the segment's stretch
        end (``end``: to that segment instead), from the model state (or ``state``)."""
        self.predictions += 1
        from_nominal = self.p.planner == "qp"
        until, block, nblocks, offset_a = edges[-1], 0, len(offsets), offsets[0]
        est = self.start
        tw1, ts1, tw2, ts2 = est.state if state is None else state
        ta, d0 = est.ambient_c, tw1 - tw2
        e_up, e_lo, n_rec = self.funnel
        dmax, dmin, imax, imin = d0 - e_up, d0 + e_lo, index, index
        wmax, hmax = max(tw1, tw2), max(ts1, ts2)
        wl, hl = self.winding_limit_c, self.housing_limit_c
        xf, xr = max(tw1 - wl, ts1 - hl), max(tw2 - wl, ts2 - hl)
        front, rear = self.dt.front, self.dt.rear
        rf0, af = front.resistance_ref_ohm, front.temperature_coefficient_per_k
        rr0, ar = rear.resistance_ref_ohm, rear.temperature_coefficient_per_k
        tref_f, tref_r = front.reference_temperature_c, rear.reference_temperature_c
        fixed_upper = min(self._conv_max, self.rated_front_a, est.charge_limit_a)
        coef_f, coef_r = self._prop_f.coefficients, self._prop_r.coefficients
        braking, durs = self.segment_braking, self.segment_duration_s
        step_f, step_r = self._l_step_f, self._l_step_r
        end = int(self.route.stretch_end[index]) if end is None else end
        traj, bmax, bmin = [] if trajectory is None else trajectory, dmax, dmin
        ambients = (
            None if est.forecast is None else est.ambients_along(durs, index, first_fraction, end)
        )
        for k in range(index, end):
            if ambients is not None:
                ta = ambients[k - index]
            while block + 1 < nblocks and k >= edges[block + 1]:
                block += 1
                offset_a = offsets[block]
            if k == until:
                offset_a = 0.0
                bmax, bmin = dmax, dmin
            if k == index:
                dur = durs[k] * first_fraction
                cf, cr = coef_f(dur), coef_r(dur)
            else:
                dur, cf, cr = durs[k], step_f[k], step_r[k]
            if dur <= 0.0:
                traj.append(traj[-1] if traj else d0)
                continue
            r1 = winding_resistance_ohm(tw1, rf0, tref_f, af)
            r2 = winding_resistance_ohm(tw2, rr0, tref_r, ar)
            if braking[k]:
                p1, p2 = self._braking_heat(k, r1, r2, tw2, offset_a, fixed_upper, from_nominal)
            else:
                p1, p2 = self._servo_heat(k, (tw1, ts1, tw2, ts2), ta, r1, r2, dur, cf, cr)
            tw1, ts1 = held_loss_step(cf, tw1, ts1, p1, ta)
            tw2, ts2 = held_loss_step(cr, tw2, ts2, p2, ta)
            d = tw1 - tw2
            if n_rec:  # recovery: an existing excess may persist (not grow) for n_rec segments
                w = 1.0 if k - index + 1 < n_rec else 0.0
                du, dl = d - e_up * w, d + e_lo * w
            else:
                du = dl = d
            traj.append(du if d > 0.0 else dl)
            if du > dmax:
                dmax, imax = du, k
            if dl < dmin:
                dmin, imin = dl, k
            wmax, hmax = max(wmax, tw2, tw1), max(hmax, ts2, ts1)
            xf = max(xf, tw1 - wl, ts1 - hl)
            xr = max(xr, tw2 - wl, ts2 - hl)
        if until >= end:
            bmax, bmin = dmax, dmin
        return Prediction(dmax, dmin, imax, imin, wmax, hmax, bmax, bmin, xf, xr)

    def _braking_heat(
        self,
        k: int,
        r1: float,
        r2: float,
        tw2: float,
        offset_a: float,
        fixed_upper: float,
        from_nominal: bool,
    ) -> tuple[float, float]:
        """Both windings' heat input [W] on braking segment ``k``: the front at I_mpp plus
        ``offset_a`` within its window (eq. 13, the converter, the rating, adhesion, the whole
        demand; the QP's offset acts from the clipped I_mpp, no dead zone), the rear the rest
        within its chopper cap."""
        emf, demand = self._l_emf[k], self._l_demand[k]
        fps = self.fps
        front, rear = self.dt.front, self.dt.rear
        k1, k2 = front.torque_constant_n_m_per_a, rear.torque_constant_n_m_per_a
        tf1, tf2 = front.friction_torque_n_m, rear.friction_torque_n_m
        vd, rc = self._vd, self._rc
        mpp = front_max_power_current_a(emf, r1, vd, rc)
        upper = min(
            regen_circuit_current_a(emf, r1, self._rs),
            converter_zero_power_current_a(emf, r1, vd, rc),
            fixed_upper,
            self._l_adh_f[k],
        )
        peak = emf / (r2 + self._rz)
        chop = self.chopper.tables
        jt = int((tw2 - self.chopper.first_c) * (1.0 / CHOPPER_TABLE_STEP_K) + 0.5)
        tab = chop[min(max(jt, 0), len(chop) - 1)]
        cap = min(tab.mean_cap_a(peak, self.rated_rear_a * self.rated_rear_a), self._l_adh_r[k])
        lower = braking_current_a(demand - braking_force_n(cap, fps, tf2, k2), fps, tf1, k1)
        upper = min(upper, self._l_whole_f[k])
        if lower > upper:
            i1, i2 = upper, cap
        else:
            base = (lower if mpp < lower else min(mpp, upper)) if from_nominal else mpp
            i1 = base + offset_a
            i1 = lower if i1 < lower else min(i1, upper)
            i2 = braking_current_a(demand - braking_force_n(i1, fps, tf1, k1), fps, tf2, k2)
            i2 = 0.0 if i2 < 0.0 else (min(i2, cap))
        p1 = heat_input_w(r1, i1 * i1, self._l_p0f[k])
        if i2 > 0.0 and peak > 0.0:
            rms2 = tab.rms_sq_per_peak_sq(i2 / peak)
            return p1, heat_input_w(r2, rms2 * peak * peak, self._l_p0r[k])
        return p1, self._l_p0r[k]

    def _servo_heat(
        self,
        k: int,
        temps: tuple[float, float, float, float],
        ta: float,
        r1: float,
        r2: float,
        dur: float,
        cf: tuple[float, ...],
        cr: tuple[float, ...],
    ) -> tuple[float, float]:
        """Both windings' heat input [W] on servo segment ``k``: the split that balances the
        windings (within its window) when the servo split is on, else the default currents."""
        tw1, ts1, tw2, ts2 = temps
        p0f, p0r = self._l_p0f[k], self._l_p0r[k]
        lo_s, hi_s = self._l_slo[k], self._l_shi[k]
        if self.p.servo_split and lo_s <= hi_s:
            f11, f12, _, _, fg1, _ = cf
            q11, q12, _, _, qg1, _ = cr
            d_free = f11 * (tw1 - ta) + f12 * (ts1 - ta) - q11 * (tw2 - ta) - q12 * (ts2 - ta)
            a0, a1, b0, b1 = self._l_sa0[k], self._l_sa1[k], self._l_sb0[k], self._l_sb1[k]
            sh = balancing_share(
                d_free,
                fg1,
                qg1,
                r1,
                r2,
                p0f,
                p0r,
                (tw1 - tw2) * math.exp(-dur / self.p.servo_balance_time_s),
                lo_s,
                hi_s,
                a0,
                a1,
                b0,
                b1,
                self._l_snom[k],
            )
            i1, i2 = a0 + a1 * sh, b0 + b1 * sh
        else:
            i1, i2 = self._l_sf[k], self._l_sr[k]
        return heat_input_w(r1, i1 * i1, p0f), heat_input_w(r2, i2 * i2, p0r)

    def segment_at(self, position_m: float) -> tuple[int, float]:
        """The route segment at ``position_m`` and the fraction of it still ahead, rounded up
        to a multiple of 1/FRACTION_STEPS (a few cached step matrices)."""
        r = self.route
        k = r.index_at(position_m)
        frac = max(1.0 - (position_m - float(r.start_m[k])) / float(r.length_m[k]), 0.0)
        return k, math.ceil(frac * FRACTION_STEPS) / FRACTION_STEPS

    def peaks_to_end(self, position_m: float, state: list[float]) -> Prediction:
        """Predict the rest of the section from ``position_m`` and the thermal ``state``
        (T_w1, T_s1, T_w2, T_s2) [°C], the front at I_mpp on every braking segment."""
        k, frac = self.segment_at(position_m)
        n = len(self.route.start_m)
        return self.rollout(k, [k, n], [0.0], frac, end=n, state=state)
