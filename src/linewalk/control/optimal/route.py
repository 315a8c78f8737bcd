"""The ledger ahead as the plans see it: the section cut into segments with the mode, speed and
load the controller expects on each (:func:`build_route`), and the descent speed to command on
it (:func:`route_speed_at`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from linewalk.control.braking import BrakingModel, brake_threshold_n
from linewalk.control.safety.envelope import Means, segment_edges_m, supervisor_envelope
from linewalk.control.servo_split import servo_currents_a, servo_split
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Measurement
from linewalk.core.line.section import LineSection
from linewalk.core.models.motor import no_load_loss_w
from linewalk.core.params.safety import SupervisorParams

#: winding temperature above ambient [K] at which the route judges the channels' capacity
#: (allocator and offline optimum alike)
NOMINAL_WINDING_RISE_K = 0.0


@dataclass(frozen=True)
class Route:
    """The section cut into segments, with what the controller expects on each (arrays).

    ``braking`` segments are descents in unpowered braking; the others are servo segments whose
    currents (signed, > 0 driving) are fixed by the servo model's normal-load split."""

    start_m: np.ndarray
    length_m: np.ndarray
    slope_angle_rad: np.ndarray
    braking: np.ndarray  # bool
    speed_m_per_s: np.ndarray
    duration_s: np.ndarray
    demand_n: np.ndarray  # braking force at that speed (> 0 on braking segments)
    servo_current_front_a: np.ndarray  # at the plant's default (normal-load) split
    servo_current_rear_a: np.ndarray
    servo_share_nominal: np.ndarray  # the normal-load split of the wheel force
    servo_share_min: np.ndarray  # the front share's window (adhesion, amplifier current)
    servo_share_max: np.ndarray
    servo_front_a0: np.ndarray  # I_front = a0 + a1·s, I_rear = b0 + b1·s for front share s [A]
    servo_front_a1: np.ndarray
    servo_rear_a0: np.ndarray
    servo_rear_a1: np.ndarray
    no_load_loss_front_w: np.ndarray
    no_load_loss_rear_w: np.ndarray
    emf_v: np.ndarray
    stretch_end: np.ndarray  # int: index one past the end of the braking/servo run + next run
    next_tower: np.ndarray  # int: index of the first segment of the next span
    halt_m: float = math.inf  # the supervisor halts the robot here (a stretch beyond it ahead)

    def until(self, end_m: float) -> Route:
        """The segments that start before ``end_m`` (indices clipped to them)."""
        n = int(np.searchsorted(self.start_m, end_m, side="left"))
        n = max(n, 1)
        if n >= len(self.start_m):
            return self
        cut = {
            f.name: getattr(self, f.name)[:n]
            for f in fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        }
        cut["stretch_end"] = np.minimum(cut["stretch_end"], n)
        cut["next_tower"] = np.minimum(cut["next_tower"], n)
        return Route(**cut, halt_m=self.halt_m)

    def index_at(self, position_m: float) -> int:
        k = int(np.searchsorted(self.start_m, position_m, side="right")) - 1
        return min(max(k, 0), len(self.start_m) - 1)


def _servo_segment(
    dt: Drivetrain, slope: float, speed: float, adhesion_coefficient: float
) -> tuple[float, float, tuple[float, ...]]:
    """A servo segment's default front and rear currents [A] and its split row (nominal share,
    window, the currents' coefficients in the share)."""
    front_a, rear_a = servo_currents_a(dt, slope, speed)
    sp = servo_split(dt, slope, speed, adhesion_coefficient)
    row = (sp.nominal, sp.lower, sp.upper, sp.front_a0, sp.front_a1, sp.rear_a0, sp.rear_a1)
    return front_a, rear_a, row


def build_route(
    line: LineSection,
    model: BrakingModel,
    segment_m: float,
    horizon_m: float,
    nominal_winding_c: float,
    adhesion_coefficient: float = 0.6,
    max_descent_speed_m_per_s: float | None = None,
    speed_headroom: float = 0.25,
    supervisor: SupervisorParams | None = None,
) -> Route:
    """Cut ``line`` into segments of about ``segment_m`` and predict mode, speed and load
    (servo segments with their split model, :func:`servo_split`, at ``adhesion_coefficient``).

    Braking segments run at the robot's descent speed; with ``max_descent_speed_m_per_s``
    above it, a segment where both channels together have less than ``speed_headroom`` spare
    capacity at that speed runs at the lowest speed up to the maximum that gives it (the
    channels' capacity grows with the back-EMF), else at the speed with the most spare."""
    dt = model.dt
    edges = segment_edges_m(line, segment_m)
    n = len(edges) - 1
    mids = 0.5 * (edges[:-1] + edges[1:])
    prof = line.profile(mids)
    slopes = prof.slope_angle_rad
    spans = np.asarray(prof.span_index, dtype=int)
    change = np.flatnonzero(np.diff(spans)) + 1
    after = np.searchsorted(change, np.arange(n), side="right")
    next_tower = np.append(change, n)[after]
    loads = _segment_loads(
        model,
        slopes,
        nominal_winding_c,
        adhesion_coefficient,
        max_descent_speed_m_per_s,
        speed_headroom,
    )
    braking, speed, demand, sf, sr, split = loads
    halt = math.inf
    if supervisor is not None:
        halt = _supervised(
            line,
            model,
            supervisor,
            adhesion_coefficient,
            (edges, slopes),
            loads,
            nominal_winding_c + supervisor.winding_bound_margin_k,
        )
    length = np.diff(edges)
    omega = dt.motor_speed_per_speed_rad_per_m * speed
    return Route(
        start_m=edges[:-1],
        length_m=length,
        slope_angle_rad=slopes,
        braking=braking,
        speed_m_per_s=speed,
        duration_s=length / speed,
        demand_n=demand,
        servo_current_front_a=sf,
        servo_current_rear_a=sr,
        servo_share_nominal=split[:, 0],
        servo_share_min=split[:, 1],
        servo_share_max=split[:, 2],
        servo_front_a0=split[:, 3],
        servo_front_a1=split[:, 4],
        servo_rear_a0=split[:, 5],
        servo_rear_a1=split[:, 6],
        no_load_loss_front_w=np.array(
            [no_load_loss_w(dt.front.friction_torque_n_m, float(w)) for w in omega]
        ),
        no_load_loss_rear_w=np.array(
            [no_load_loss_w(dt.rear.friction_torque_n_m, float(w)) for w in omega]
        ),
        emf_v=dt.front.torque_constant_n_m_per_a * omega,
        stretch_end=_stretch_ends(braking, horizon_m, segment_m),
        next_tower=next_tower,
        halt_m=halt,
    )


class _Loads(NamedTuple):
    """Each segment's predicted mode and load: braking, speed [m/s], braking demand [N], the
    servo currents (front, rear) [A] and the ServoSplit fields (zeros on braking segments)."""

    braking: np.ndarray
    speed: np.ndarray
    demand: np.ndarray
    servo_front_a: np.ndarray
    servo_rear_a: np.ndarray
    split: np.ndarray


def _segment_loads(
    model: BrakingModel,
    slopes: np.ndarray,
    nominal_winding_c: float,
    adhesion_coefficient: float,
    max_descent_speed_m_per_s: float | None,
    speed_headroom: float,
) -> _Loads:
    """Mode, speed and load of each segment of ``slopes`` (see :func:`build_route`)."""
    n = len(slopes)
    threshold = brake_threshold_n(model)
    loads = _Loads(
        np.zeros(n, dtype=bool),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros((n, 7)),
    )
    braking, speed, demand, sf, sr, split = loads
    for k, slope in enumerate(slopes):
        ref = model.reference_speed_m_per_s(float(slope))
        need = -model.required_force_n(float(slope), ref)
        if need > threshold:
            braking[k] = True
            v = ref
            top = max_descent_speed_m_per_s or ref
            if top > ref and model.capacity_n(ref, nominal_winding_c) < need * (
                1.0 + speed_headroom
            ):
                v = ref = _lowest_holding_speed(
                    model, float(slope), ref, top, nominal_winding_c, speed_headroom
                )
            speed[k] = v
            demand[k] = -model.required_force_n(float(slope), v)
        else:
            speed[k] = ref
            sf[k], sr[k], split[k] = _servo_segment(
                model.dt, float(slope), ref, adhesion_coefficient
            )
    return loads


def _supervised(
    line: LineSection,
    model: BrakingModel,
    supervisor: SupervisorParams,
    adhesion_coefficient: float,
    geometry: tuple[np.ndarray, np.ndarray],
    loads: _Loads,
    winding_bound_c: float,
) -> float:
    """Apply the supervisor's speed envelope for the route's speeds (in place on ``loads``; the
    segments between ``edges``, ``slopes`` at their middles of ``geometry``): where it brakes
    with the servo amplifiers, its means taken at ``winding_bound_c`` [°C] (the supervisor's
    bound with the estimate at the route's nominal winding temperature, before the preview's
    heating), the route is a servo segment; the position where the robot halts [m] (inf:
    nowhere)."""
    edges, slopes = geometry
    braking, speed, demand, sf, sr, split = loads
    n = len(speed)
    mids = 0.5 * (edges[:-1] + edges[1:])
    env = supervisor_envelope(
        line,
        model,
        supervisor,
        adhesion_coefficient,
        lambda x: float(speed[min(max(int(np.searchsorted(edges, x, "right")) - 1, 0), n - 1)]),
    )
    for j in np.flatnonzero(braking):
        if env.means_at(env.index_at(float(mids[j])), winding_bound_c) >= Means.POWERED_BRAKING:
            slope = float(slopes[j])
            braking[j], demand[j] = False, 0.0
            sf[j], sr[j], split[j] = _servo_segment(
                model.dt, slope, float(speed[j]), adhesion_coefficient
            )
    beyond = env.next_beyond(0.0)
    if beyond is None:
        return math.inf
    return max(float(env.start_m[beyond]) - supervisor.stop_margin_m, 0.0)


def _stretch_ends(braking: np.ndarray, horizon_m: float, segment_m: float) -> np.ndarray:
    """Each segment's stretch end: the end of its own run of equal mode plus the run after it,
    at most the horizon's segments ahead."""
    n = len(braking)
    end = np.zeros(n, dtype=int)
    runs = np.flatnonzero(np.diff(braking.astype(int))) + 1
    bounds = np.concatenate(([0], runs, [n]))
    for a_i in range(len(bounds) - 1):
        stop = bounds[min(a_i + 2, len(bounds) - 1)]
        end[bounds[a_i] : bounds[a_i + 1]] = stop
    cap = max(math.ceil(min(horizon_m, 1e9) / segment_m), 1)
    return np.minimum(end, np.arange(n) + cap)


#: how fast a chosen descent speed above the robot's own is approached [m/s²]: a step in the
#: reference from rest or from the inspection speed would overshoot, and above the speed at
#: which the channels' capacity peaks (the rated-current caps) an overshoot runs away
DESCENT_SPEED_RAMP_M_PER_S2 = 0.02


def route_speed_at(
    route: Route, m: Measurement, lead_s: float, reference: float, top: float, period_s: float
) -> float:
    """The speed to command on a descent: the route's on the braking segment a speed-loop
    time constant ``lead_s`` ahead, within [``reference``, ``top``], approached from the
    measured speed at :data:`DESCENT_SPEED_RAMP_M_PER_S2` (servo segments: ``reference``)
    [m/s]. Where the route expects the robot to run faster than ``top`` (the channels cannot
    hold it), physics does that, not the command."""
    end = float(route.start_m[-1] + route.length_m[-1])
    v_now = max(m.speed_m_per_s, 0.0)
    k = route.index_at(min(m.position_m + v_now * lead_s, end))
    if not route.braking[k]:
        return reference
    cap = max(top, reference)
    want = min(max(float(route.speed_m_per_s[k]), reference), cap)
    # a faster segment ahead (the steep top after a tower) is reached at its speed, not a
    # ramp's length after it: the ramp starts early enough (within this braking run)
    a = DESCENT_SPEED_RAMP_M_PER_S2
    v_ref = max(v_now, reference)
    n = len(route.start_m)
    j = k + 1
    while j < n and route.braking[j]:
        ahead = float(route.start_m[j]) - m.position_m - v_now * lead_s
        if ahead > v_ref * (cap - reference) / a:
            break  # beyond the longest ramp
        v_j = min(max(float(route.speed_m_per_s[j]), reference), cap)
        want = max(want, v_j - a * max(ahead, 0.0) / v_ref)
        j += 1
    ramp = v_ref + a * period_s
    return min(want, ramp)


def _lowest_holding_speed(
    model: BrakingModel, slope: float, start: float, top: float, winding_c: float, headroom: float
) -> float:
    """The lowest speed from ``start`` up to ``top`` (steps of 0.01 m/s) at which both channels
    together hold the slope with ``headroom`` (a fraction of the demand) to spare, else the
    speed with the most spare. Capacity is not monotone in speed (the rated-current caps bite
    at high EMF), so the steps are walked, not bisected [m/s]."""
    best_v, best_gap = start, -math.inf
    v = start
    while v <= top + 1e-9:
        spare = model.capacity_n(v, winding_c) + model.required_force_n(slope, v) * (1.0 + headroom)
        if spare >= 0.0:
            return v
        if spare > best_gap:
            best_v, best_gap = v, spare
        v += 0.01
    return best_v
