"""The Kalman filter of one motor's two-node network and the tuning it is built with (the
process model is :mod:`linewalk.core.models.thermal`'s exact step; see
:mod:`linewalk.control.estimation.observer` for the whole observer, which re-exports these)."""

from __future__ import annotations

import dataclasses
import math

from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models import thermal
from linewalk.core.params.estimation import ObserverTuning

Snapshot = tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]


def scaled_unit(unit: MotorUnit, factor: float) -> MotorUnit:
    """``unit`` with every thermal resistance and capacity multiplied by ``factor``."""
    net = unit.thermal
    scaled = dataclasses.replace(
        net,
        winding_housing_resistance_k_per_w=net.winding_housing_resistance_k_per_w * factor,
        housing_ambient_resistance_k_per_w=net.housing_ambient_resistance_k_per_w * factor,
        winding_capacity_j_per_k=net.winding_capacity_j_per_k * factor,
        housing_capacity_j_per_k=net.housing_capacity_j_per_k * factor,
    )
    return dataclasses.replace(unit, thermal=scaled)


class MotorFilter:
    """Kalman filter of one motor: x = (T_w, T_s, T_f) [°C], P its covariance [K²]."""

    __slots__ = ("_cs", "_cw", "_r1", "_r2", "net", "p", "tau_f", "tuning", "unit", "x")

    def __init__(
        self,
        unit: MotorUnit,
        sensor_time_constant_s: float,
        tuning: ObserverTuning,
        winding_c: float,
        housing_c: float,
        sensor_c: float,
    ) -> None:
        self.unit = unit
        self.net = unit.thermal
        self.tau_f = sensor_time_constant_s
        self.tuning = tuning
        self._r1 = self.net.winding_housing_resistance_k_per_w
        self._r2 = self.net.housing_ambient_resistance_k_per_w
        self._cw = self.net.winding_capacity_j_per_k
        self._cs = self.net.housing_capacity_j_per_k
        self.x = [winding_c, housing_c, sensor_c]
        c2 = tuning.initial_common_std_k**2
        self.p = [
            [c2 + tuning.initial_winding_std_k**2, c2, c2],
            [c2, c2 + tuning.initial_housing_std_k**2, c2],
            [c2, c2, c2 + tuning.initial_sensor_std_k**2],
        ]

    def snapshot(self) -> Snapshot:
        return tuple(self.x), tuple(tuple(row) for row in self.p)

    def restore(self, snap: Snapshot) -> None:
        self.x = list(snap[0])
        self.p = [list(row) for row in snap[1]]

    def _network(self, housing_air_factor: float) -> thermal.ThermalNetwork:
        """The network with R_th2 times ``housing_air_factor`` (the weather's wind)."""
        if housing_air_factor == 1.0:
            return self.net
        r2 = self.net.housing_ambient_resistance_k_per_w * housing_air_factor
        return dataclasses.replace(self.net, housing_ambient_resistance_k_per_w=r2)

    def _transition(
        self,
        dt_s: float,
        current_rms_a: float,
        no_load_loss_w: float,
        ambient_c: float,
        housing_air_factor: float = 1.0,
    ) -> tuple[float, float, float, float, float, float, float]:
        """The exact step's (f11, f12, f21, f22, g1, g2) of the two nodes and the sensor lag's
        decay e over ``dt_s``."""
        a11, a12, a21, a22, b1, b2 = thermal.system_matrices(
            self._network(housing_air_factor),
            current_rms_a * current_rms_a,
            no_load_loss_w,
            ambient_c,
        )
        f11, f12, f21, f22, g1, g2 = thermal.transition(a11, a12, a21, a22, b1, b2, dt_s)
        e = math.exp(-dt_s / self.tau_f) if self.tau_f > 0.0 else 0.0
        return f11, f12, f21, f22, g1, g2, e

    def predict(
        self,
        dt_s: float,
        current_rms_a: float,
        no_load_loss_w: float,
        ambient_c: float,
        housing_air_factor: float = 1.0,
    ) -> None:
        """Exact mean step (the network's own discretisation), covariance P ← F·P·Fᵀ + Q;
        ``ambient_c`` the step's (sol-air) ambient, ``housing_air_factor`` the wind's on R_th2."""
        tw, ts, tf = self.x
        f11, f12, f21, f22, g1, g2, e = self._transition(
            dt_s, current_rms_a, no_load_loss_w, ambient_c, housing_air_factor
        )
        mw = f11 * tw + f12 * ts + g1
        ms = f21 * tw + f22 * ts + g2
        g = 1.0 - e
        f31, f32 = g * f21, g * f22
        self.x = [mw, ms, ms + (tf - ms) * e]
        (p11, p12, p13), (_, p22, p23), (_, _, p33) = self.p
        # F·P, F = [[f11, f12, 0], [f21, f22, 0], [f31, f32, e]]
        a1 = (f11 * p11 + f12 * p12, f11 * p12 + f12 * p22, f11 * p13 + f12 * p23)
        a2 = (f21 * p11 + f22 * p12, f21 * p12 + f22 * p22, f21 * p13 + f22 * p23)
        a3 = (
            f31 * p11 + f32 * p12 + e * p13,
            f31 * p12 + f32 * p22 + e * p23,
            f31 * p13 + f32 * p23 + e * p33,
        )
        n11 = a1[0] * f11 + a1[1] * f12
        n12 = a1[0] * f21 + a1[1] * f22
        n13 = a1[0] * f31 + a1[1] * f32 + a1[2] * e
        n22 = a2[0] * f21 + a2[1] * f22
        n23 = a2[0] * f31 + a2[1] * f32 + a2[2] * e
        n33 = a3[0] * f31 + a3[1] * f32 + a3[2] * e
        # process noise on the winding and housing nodes (the sensor state inherits the housing's)
        t = self.tuning
        q_in = thermal.heat_input_w(
            self.unit.resistance_ohm(tw), current_rms_a * current_rms_a, no_load_loss_w
        )
        q12 = (tw - ts) / self._r1
        q2a = (ts - ambient_c) / (self._r2 * housing_air_factor)
        d = t.parameter_uncertainty
        rate_w = (d * (abs(q_in - q12) + abs(q12)) + t.heat_uncertainty * q_in) / self._cw
        rate_s = 2.0 * d * (abs(q12) + abs(q2a)) / self._cs
        scale = dt_s * t.correlation_time_s
        floor = t.process_floor_k_per_s**2
        qw = (rate_w * rate_w + floor) * scale
        qs = (rate_s * rate_s + floor) * scale
        n11 += qw
        n22 += qs
        n23 += g * qs
        n33 += g * g * qs
        self.p = [[n11, n12, n13], [n12, n22, n23], [n13, n23, n33]]

    def predict_mean(
        self,
        dt_s: float,
        current_rms_a: float,
        no_load_loss_w: float,
        ambient_c: float,
        housing_air_factor: float = 1.0,
    ) -> None:
        """The mean step alone (a model-only run)."""
        tw, ts, tf = self.x
        f11, f12, f21, f22, g1, g2, e = self._transition(
            dt_s, current_rms_a, no_load_loss_w, ambient_c, housing_air_factor
        )
        ms = f21 * tw + f22 * ts + g2
        self.x = [f11 * tw + f12 * ts + g1, ms, ms + (tf - ms) * e]

    def innovation(self, noise_var_k2: float) -> tuple[float, float]:
        """(prediction of the reading [°C], innovation variance [K²])."""
        return self.x[2], self.p[2][2] + noise_var_k2

    def update(self, value_c: float, noise_var_k2: float) -> None:
        """Kalman update with a reading of the sensor state, y = T_f + v, var(v) = R [K²]."""
        (p11, p12, p13), (_, p22, p23), (_, _, p33) = self.p
        s = p33 + noise_var_k2
        k1, k2, k3 = p13 / s, p23 / s, p33 / s
        nu = value_c - self.x[2]
        x = self.x
        self.x = [x[0] + k1 * nu, x[1] + k2 * nu, x[2] + k3 * nu]
        n11, n12, n13 = p11 - k1 * p13, p12 - k1 * p23, p13 - k1 * p33
        n22, n23, n33 = p22 - k2 * p23, p23 - k2 * p33, p33 - k3 * p33
        self.p = [[n11, n12, n13], [n12, n22, n23], [n13, n23, n33]]

    def update_winding(self, value_c: float, noise_var_k2: float) -> None:
        """Kalman update with a reading of the winding itself, y = T_w + v (the winding
        thermometer), var(v) = R [K²]."""
        p = self.p
        s = p[0][0] + noise_var_k2
        gain = [p[i][0] / s for i in range(3)]
        nu = value_c - self.x[0]
        self.x = [self.x[i] + gain[i] * nu for i in range(3)]
        self.p = [[p[i][j] - gain[i] * p[0][j] for j in range(3)] for i in range(3)]

    def retune_housing(self, resistance_k_per_w: float) -> None:
        """Step with R_th2,mod = ``resistance_k_per_w`` [K/W] from now on (the adaptation's)."""
        self.net = dataclasses.replace(
            self.net, housing_ambient_resistance_k_per_w=resistance_k_per_w
        )
        self.unit = dataclasses.replace(self.unit, thermal=self.net)
        self._r2 = resistance_k_per_w

    def retune(
        self,
        winding_housing_k_per_w: float,
        housing_ambient_k_per_w: float,
        housing_capacity_j_per_k: float | None = None,
    ) -> None:
        """Step with R_th1, R_th2,mod [K/W] and (if given) C_s [J/K] from now on (the
        learning's values)."""
        cs = housing_capacity_j_per_k
        self.net = dataclasses.replace(
            self.net,
            winding_housing_resistance_k_per_w=winding_housing_k_per_w,
            housing_ambient_resistance_k_per_w=housing_ambient_k_per_w,
            housing_capacity_j_per_k=self.net.housing_capacity_j_per_k if cs is None else cs,
        )
        self.unit = dataclasses.replace(self.unit, thermal=self.net)
        self._r1 = winding_housing_k_per_w
        self._r2 = housing_ambient_k_per_w
        self._cs = self.net.housing_capacity_j_per_k
