"""Flange-sensor fault detection: plausibility and model–sensor disagreement.

The monitor consumes what the observer (:mod:`linewalk.control.estimation.observer`) computes for each new
sample: the reading, the model's prior prediction of it and that prediction's innovation
variance S (model uncertainty + sensor noise + quantisation). It never touches the estimate
itself; the observer decides what to do with a faulted sensor (stop using it and fall back to a
conservative model-only estimate).

Fault kinds and the bound within which each is flagged (``t`` is when the fault appears):

``nan``
    a sample that is not a number (driver CRC error, bus timeout). Flagged at the first such
    sample: within one sample period + one step of ``t``.
``open_short``
    a reading outside what the sensor can report (``plausible_min_c`` … ``plausible_max_c``,
    the DS18B20's measuring range; a disconnected DS18B20 reads −127 °C). Flagged at the first
    such sample. The DS18B20's power-on value 85 °C is inside the range and a real flange
    temperature on a hot descent (the field robot stopped at 80 °C), so it is *not* absurd by
    itself: it is caught as ``disagreement`` when it disagrees with the model.
``stale``
    no new sample for more than ``stale_sample_periods`` sample periods (the sample time does
    not advance). Flagged within ``stale_sample_periods``·max(sample period, step) + one step of
    the last sample.
``stuck``
    the reading repeats exactly. Two rules: (a) when the sensor noise is at least its
    resolution, ``n`` identical consecutive readings are themselves improbable; ``n`` is chosen
    so that a healthy sensor does this with probability ``stuck_false_alarm_probability``
    (13 samples for the default DS18B20: 0.1 K noise, 0.0625 K steps); (b) at least
    ``stuck_min_samples`` identical readings while the model alone predicts a change larger than
    ``stuck_model_change_sigma``·√R. Rule (a) flags within n sample periods of the freeze
    (measured 9–11 s on the reference mission, tested ≤ 14 s); rule (b) covers sensors whose
    noise is below their resolution, as soon as the model has moved enough.
``disagreement``
    ``gate_consecutive`` consecutive samples whose normalised innovation |ν|/√S exceeds
    ``gate_sigma`` (a jump: the 85 °C power-on value, a loose sensor, a step offset). Single
    outliers are rejected without a flag. Flagged within ``gate_consecutive`` samples of a jump
    larger than ``gate_sigma``·√S (≈ 1 K with the default sensor and a converged observer);
    measured: the 85 °C value and a −2 K step are flagged at the second sample (1 s).
``drift``
    a slowly growing bias. Two tests: a two-sided CUSUM of the normalised innovations (slack
    ``cusum_slack``, threshold ``cusum_threshold``), and an envelope: ``band_consecutive``
    readings more than ``band_floor_k`` outside the range of two model-only runs with every
    thermal resistance and capacity at the ends of the observer's parameter uncertainty
    (×(1 − δ) and ×1/(1 − δ), anchored to the observer once it has settled, see
    ``ObserverTuning.band_settle_s``). The filter absorbs much of a ramp as model error (its
    process noise covers ±20 % parameter error), so the envelope usually fires first. With the
    observer's own parameters wrong by ±20 % the clean readings stayed within 0.45 K of the
    envelope over the reference mission (measured), so a drift is flagged before its bias
    exceeds ``band_floor_k`` plus the distance of the true reading from the envelope's edge
    (about δ times the flange's rise above ambient). Measured on the reference mission, onsets
    at 300/900/2000/5800 s: a 1 K/min ramp is flagged after 49–176 s with the winding estimate
    at most 2.0 K cold before the flag (2.8 K with parameters −20 %); 0.25 K/min after 245–388 s,
    at most 1.8 K cold (4.6 K, 995 s, with parameters −20 %). The test bounds: 150 s for
    1 K/min, 600 s for 0.25 K/min, 2.5 K cold. After a drift the observer falls back to a
    model-only run over its whole rollback window (the onset is unknown).
``swapped``
    front and rear sensors exchanged: a CUSUM of the log-likelihood ratio "swapped" vs
    "straight" for the pair of innovations exceeds ``swap_threshold`` (a likelihood ratio of
    e^20). Samples count only when both the readings and the predictions differ by at least
    ``swap_min_difference_k``; a swap of two (nearly) equal temperatures is harmless and cannot
    be seen. Flagged within 5 samples once the flanges differ by that much (tested; measured:
    at the first swapped sample when they already differ by more than 1 K).

Every flag latches until :meth:`FlangeFaultMonitor.reset`: a sensor that has misbehaved is not
trusted again during the mission. Each flag records the time it was raised and, for the
observer's fallback, the time from which the sensor is suspected (``suspect_since_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from linewalk.control.estimation.faults_settings import FaultRecord, identical_run_for_stuck
from linewalk.core.params.estimation import FaultSettings
from linewalk.core.params.records import FlangeSensorParams

MOTORS = ("front", "rear")
FAULT_KINDS = ("nan", "open_short", "stale", "stuck", "disagreement", "drift", "swapped")


@dataclass(slots=True)
class _SensorState:
    last_sample_time_s: float = -math.inf
    watch_start_s: float = math.nan
    last_value_c: float = math.nan
    identical: int = 0
    frozen_since_s: float = math.nan
    model_change_k: float = 0.0
    gated: int = 0
    outside_band: int = 0
    first_gated_s: float = math.nan
    last_good_s: float = math.nan
    cusum_up: float = 0.0
    cusum_down: float = 0.0
    cusum_up_zero_s: float = math.nan
    cusum_down_zero_s: float = math.nan
    kinds: dict[str, float] = field(default_factory=dict)


class FlangeFaultMonitor:
    """Per-sensor fault flags from plausibility and the observer's innovations.

    ``faults`` maps motor → {fault kind: time flagged [s]}; ``log`` lists :class:`FaultRecord`.
    """

    def __init__(self, sensor: FlangeSensorParams, settings: FaultSettings | None = None) -> None:
        self.sensor = sensor
        self.settings = settings or FaultSettings()
        self.noise_var_k2 = sensor.noise_std_k**2 + sensor.resolution_k**2 / 12.0
        self.stuck_run = identical_run_for_stuck(
            sensor.noise_std_k, sensor.resolution_k, self.settings.stuck_false_alarm_probability
        )
        self.reset()

    def reset(self) -> None:
        self._state = {motor: _SensorState() for motor in MOTORS}
        self.log: list[FaultRecord] = []
        self._swap_llr = 0.0
        self._swap_zero_s = math.nan

    # ------------------------------------------------------------------ queries
    @property
    def faults(self) -> dict[str, dict[str, float]]:
        """motor → {kind: time flagged [s]} (copies)."""
        return {motor: dict(st.kinds) for motor, st in self._state.items()}

    def faulted(self, motor: str) -> bool:
        return bool(self._state[motor].kinds)

    def last_good_time_s(self, motor: str) -> float:
        """Time of the last sample accepted as good [s] (NaN if none yet)."""
        return self._state[motor].last_good_s

    def flag(self, motor: str, kind: str, t_s: float, suspect_since_s: float, detail: str) -> None:
        st = self._state[motor]
        if kind in st.kinds:
            return
        st.kinds[kind] = t_s
        self.log.append(FaultRecord(motor, kind, t_s, suspect_since_s, detail))

    # ------------------------------------------------------------------ checks
    def check_timing(self, motor: str, t_s: float, sample_time_s: float, step_s: float) -> bool:
        """Stale test at every step; returns True when a new sample has arrived."""
        st = self._state[motor]
        if math.isnan(st.watch_start_s):
            st.watch_start_s = t_s
        new = sample_time_s != st.last_sample_time_s and math.isfinite(sample_time_s)
        if new:
            st.last_sample_time_s = sample_time_s
        reference = (
            st.last_sample_time_s if math.isfinite(st.last_sample_time_s) else st.watch_start_s
        )
        allowed = self.settings.stale_sample_periods * max(self.sensor.sample_period_s, step_s)
        if t_s - reference > allowed + 1e-9:
            since = st.last_good_s if math.isfinite(st.last_good_s) else st.watch_start_s
            self.flag(
                motor,
                "stale",
                t_s,
                since,
                f"no new sample for {t_s - reference:.1f} s (> {allowed:.1f} s)",
            )
        return new

    def screen(self, motor: str, t_s: float, value_c: float) -> bool:
        """NaN and range tests on a new sample; False if the value cannot be used at all."""
        st = self._state[motor]
        since = st.last_good_s if math.isfinite(st.last_good_s) else t_s
        if math.isnan(value_c):
            self.flag(motor, "nan", t_s, since, "sample is NaN")
            return False
        s = self.settings
        if not s.plausible_min_c <= value_c <= s.plausible_max_c:
            self.flag(
                motor,
                "open_short",
                t_s,
                since,
                f"reads {value_c:.2f} °C, outside {s.plausible_min_c:g} … {s.plausible_max_c:g} °C",
            )
            return False
        return True

    def check_swap(
        self,
        t_s: float,
        values_c: tuple[float, float],
        predicted_c: tuple[float, float],
        variances_k2: tuple[float, float],
    ) -> bool:
        """Sequential test of 'front and rear swapped' on a pair of new samples; True if flagged."""
        s = self.settings
        yf, yr = values_c
        pf, pr = predicted_c
        sf, sr = variances_k2
        if abs(yf - yr) >= s.swap_min_difference_k and abs(pf - pr) >= s.swap_min_difference_k:
            straight = (yf - pf) ** 2 / sf + (yr - pr) ** 2 / sr
            crossed = (yr - pf) ** 2 / sf + (yf - pr) ** 2 / sr
            llr = 0.5 * (straight - crossed)
            if self._swap_llr <= 0.0:
                self._swap_zero_s = t_s
            self._swap_llr = max(0.0, self._swap_llr + llr)
        if self._swap_llr > s.swap_threshold:
            since = self._swap_zero_s - self.sensor.sample_period_s
            for motor in MOTORS:
                self.flag(
                    motor,
                    "swapped",
                    t_s,
                    since,
                    f"log-likelihood ratio swapped/straight {self._swap_llr:.1f} > {s.swap_threshold:g}",
                )
            return True
        return False

    def check_consistency(
        self,
        motor: str,
        t_s: float,
        value_c: float,
        predicted_c: float,
        innovation_var_k2: float,
        model_change_k: float,
        band_c: tuple[float, ...] | None = None,
    ) -> bool:
        """Stuck, gate and drift tests of a plausible sample; True if the observer may use it.

        ``model_change_k`` is the change of the predicted reading since the previous sample
        from the model alone (no correction), for the stuck test. ``band_c`` holds the readings
        that model-only runs with the thermal parameters at both ends of their uncertainty
        predict (None: no band test yet), for slow drifts.
        """
        if self._stuck(motor, t_s, value_c, model_change_k):
            return False
        z = (value_c - predicted_c) / math.sqrt(innovation_var_k2)
        if not self._gate(motor, t_s, z, value_c - predicted_c):
            return False
        if band_c is not None and self._outside_band(motor, t_s, value_c, band_c):
            return False
        if self._cusum(motor, t_s, z):
            return False
        self._state[motor].last_good_s = t_s
        return True

    def _stuck(self, motor: str, t_s: float, value_c: float, model_change_k: float) -> bool:
        """The stuck test: a run of identical readings longer than the noise allows, or while
        the model moved; True if flagged."""
        s = self.settings
        st = self._state[motor]
        if value_c == st.last_value_c:
            st.identical += 1
            st.model_change_k += model_change_k
        else:
            st.identical = 0
            st.model_change_k = 0.0
            st.frozen_since_s = t_s
        st.last_value_c = value_c
        count = st.identical + 1
        by_noise = self.stuck_run is not None and count >= self.stuck_run
        by_model = count >= s.stuck_min_samples and abs(
            st.model_change_k
        ) > s.stuck_model_change_sigma * math.sqrt(self.noise_var_k2)
        if not (by_noise or by_model):
            return False
        why = (
            f"{count} identical readings"
            if by_noise
            else f"{count} identical readings while the model moved {st.model_change_k:+.2f} K"
        )
        self.flag(motor, "stuck", t_s, st.frozen_since_s - self.sensor.sample_period_s, why)
        return True

    def _gate(self, motor: str, t_s: float, z: float, innovation_k: float) -> bool:
        """The gate: a sample ``z`` σ from the prediction beyond the gate is not used, and a run
        of them is a disagreement; True if the sample passes."""
        s = self.settings
        st = self._state[motor]
        if not abs(z) > s.gate_sigma:  # (NaN passes, as a sample inside the gate)
            st.gated = 0
            return True
        if st.gated == 0:
            st.first_gated_s = t_s
        st.gated += 1
        if st.gated >= s.gate_consecutive:
            self.flag(
                motor,
                "disagreement",
                t_s,
                st.first_gated_s - self.sensor.sample_period_s,
                f"{st.gated} samples beyond {s.gate_sigma:g} σ (last {z:+.1f} σ, "
                f"{innovation_k:+.2f} K)",
            )
        return False

    def _outside_band(
        self, motor: str, t_s: float, value_c: float, band_c: tuple[float, ...]
    ) -> bool:
        """Slow drift: the reading leaves the envelope of the model-only runs for a run of
        samples; True if flagged."""
        s = self.settings
        st = self._state[motor]
        low = min(band_c) - s.band_floor_k
        high = max(band_c) + s.band_floor_k
        if low <= value_c <= high:
            st.outside_band = 0
            return False
        st.outside_band += 1
        if st.outside_band < s.band_consecutive:
            return False
        # absorbed by the filter for an unknown time: suspect the whole history
        self.flag(
            motor,
            "drift",
            t_s,
            -math.inf,
            f"{st.outside_band} readings outside the model-only envelope "
            f"{low:.2f} … {high:.2f} °C (last {value_c:.2f} °C)",
        )
        return True

    def _cusum(self, motor: str, t_s: float, z: float) -> bool:
        """Drift: the two-sided CUSUM of the innovations; True if flagged."""
        s = self.settings
        st = self._state[motor]
        if st.cusum_up <= 0.0:
            st.cusum_up_zero_s = t_s
        if st.cusum_down <= 0.0:
            st.cusum_down_zero_s = t_s
        st.cusum_up = max(0.0, st.cusum_up + z - s.cusum_slack)
        st.cusum_down = max(0.0, st.cusum_down - z - s.cusum_slack)
        if not (st.cusum_up > s.cusum_threshold or st.cusum_down > s.cusum_threshold):
            return False
        up = st.cusum_up > s.cusum_threshold
        since = (st.cusum_up_zero_s if up else st.cusum_down_zero_s) - s.cusum_onset_guard_s
        self.flag(
            motor,
            "drift",
            t_s,
            since,
            f"CUSUM of innovations {'upward' if up else 'downward'} "
            f"{max(st.cusum_up, st.cusum_down):.1f} > {s.cusum_threshold:g}",
        )
        return True

    def cusum_statistics(self, motor: str) -> tuple[float, float]:
        """Current (upward, downward) CUSUM values [σ] of a sensor, for diagnostics."""
        st = self._state[motor]
        return st.cusum_up, st.cusum_down

    @property
    def swap_statistic(self) -> float:
        """Current swapped-vs-straight log-likelihood CUSUM."""
        return self._swap_llr
