"""The kernel's braking model: :class:`linewalk.control.braking.BrakingModel` on one
scenario's parameter row (``rated_f``, ``rated_r``: its rated-current caps; inf for the
supervisor's unrated model), the motors as MotorUnit and ThermalNetwork records, over the
models' functions. Plain Python over arrays: :mod:`.generate` compiles it."""

from __future__ import annotations

from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models.channels import (
    chopper_duty_for_mean,
    chopper_duty_for_rms_a,
    chopper_waveform,
    front_current_limit_a,
    front_max_power_current_a,
)
from linewalk.core.models.gearhead import (
    braking_current_a,
    braking_force_n,
    braking_force_per_shaft_torque_per_m,
)
from linewalk.core.models.motor import winding_resistance_ohm
from linewalk.core.models.robot import resistive_force_n
from linewalk.core.models.thermal import ThermalNetwork
from linewalk.running.batch.layout import (
    B_CAPACITY_SHORTFALL,
    B_FRONT_LIMIT,
    B_NONE,
    B_REAR_DUTY_MAX,
    B_REAR_RATED_CURRENT,
    P_B_RS,
    P_BM_TAU,
    P_C_IMAX,
    P_C_RC,
    P_C_VD,
    P_DESCENT_V,
    P_DRAG_AREA,
    P_F_ALPHA,
    P_F_CS,
    P_F_CW,
    P_F_K,
    P_F_L,
    P_F_R1,
    P_F_R2,
    P_F_RREF,
    P_F_TF,
    P_F_TREF,
    P_F_TWMAX,
    P_G_BACK,
    P_G_RATIO,
    P_M_EFF,
    P_MASS,
    P_R_ALPHA,
    P_R_CS,
    P_R_CW,
    P_R_K,
    P_R_L,
    P_R_R1,
    P_R_R2,
    P_R_RREF,
    P_R_TF,
    P_R_TREF,
    P_R_TWMAX,
    P_RHO,
    P_ROLLING,
    P_SERVO_V,
    P_W_PER_V,
    P_WHEEL_R,
    P_Z_FPWM,
    P_Z_MAXDUTY,
    P_Z_R,
)


def front_network(p):
    """The front motor's ThermalNetwork from the row."""
    return ThermalNetwork(
        p[P_F_RREF], p[P_F_TREF], p[P_F_ALPHA], p[P_F_R1], p[P_F_R2], p[P_F_CW], p[P_F_CS]
    )


def rear_network(p):
    return ThermalNetwork(
        p[P_R_RREF], p[P_R_TREF], p[P_R_ALPHA], p[P_R_R1], p[P_R_R2], p[P_R_CW], p[P_R_CS]
    )


def front_unit(p):
    """The front MotorUnit from the row (no-load current: not used by the kernel)."""
    return MotorUnit(
        p[P_F_K],
        p[P_F_RREF],
        p[P_F_TREF],
        p[P_F_ALPHA],
        p[P_F_L],
        p[P_F_TF],
        p[P_F_TWMAX],
        0.0,
        front_network(p),
    )


def rear_unit(p):
    return MotorUnit(
        p[P_R_K],
        p[P_R_RREF],
        p[P_R_TREF],
        p[P_R_ALPHA],
        p[P_R_L],
        p[P_R_TF],
        p[P_R_TWMAX],
        0.0,
        rear_network(p),
    )


def r_front(p, tw):
    return winding_resistance_ohm(tw, p[P_F_RREF], p[P_F_TREF], p[P_F_ALPHA])


def r_rear(p, tw):
    return winding_resistance_ohm(tw, p[P_R_RREF], p[P_R_TREF], p[P_R_ALPHA])


def force_per_shaft(p):
    return braking_force_per_shaft_torque_per_m(p[P_G_RATIO], p[P_G_BACK], p[P_WHEEL_R])


# ----------------------------------------------------------------------------- braking model
def friction_force_n(p):
    return braking_force_n(0.0, force_per_shaft(p), p[P_F_TF] + p[P_R_TF], 1.0)


def reference_speed(p, slope):
    return p[P_DESCENT_V] if slope < 0.0 else p[P_SERVO_V]


def required_force_n(p, slope, speed):
    return resistive_force_n(p[P_MASS], slope, speed, p[P_ROLLING], p[P_DRAG_AREA], p[P_RHO])


def braking_demand_n(p, slope, speed, reference):
    correction = p[P_M_EFF] * (speed - reference) / p[P_BM_TAU]
    return -required_force_n(p, slope, reference) + correction


def emf_v(p, speed):
    return p[P_F_K] * p[P_W_PER_V] * max(speed, 0.0)


def front_limits_a(p, rated_f, speed, wf):
    emf = emf_v(p, speed)
    r1 = r_front(p, wf)
    hard = front_current_limit_a(emf, r1, p[P_B_RS], p[P_C_VD], p[P_C_RC], p[P_C_IMAX])
    mpp = front_max_power_current_a(emf, r1, p[P_C_VD], p[P_C_RC])
    return min(hard, rated_f), min(mpp, hard, rated_f)


def front_current_for_force_a(p, force, spinning):
    tf = p[P_F_TF] if spinning else 0.0
    return max(braking_current_a(force, force_per_shaft(p), tf, p[P_F_K]), 0.0)


def front_force_for_current_n(p, current, spinning):
    tf = p[P_F_TF] if spinning else 0.0
    return braking_force_n(current, force_per_shaft(p), tf, p[P_F_K])


def rear_peak_a(p, speed, wr):
    loop = r_rear(p, wr) + p[P_Z_R]
    return emf_v(p, speed) / loop, p[P_R_L] / loop


def rear_duty_cap(p, rated_r, peak, tau):
    """BrakingModel._rear_duty_cap, the rear's peak current and time constant given."""
    top = p[P_Z_MAXDUTY]
    duty = chopper_duty_for_rms_a(rated_r, peak, tau, 1.0 / p[P_Z_FPWM], top)
    return duty, (B_REAR_DUTY_MAX if duty == top else B_REAR_RATED_CURRENT)


def rear_force_at(p, duty, speed, peak, tau):
    """BrakingModel._rear_force, the rear's peak current and time constant given."""
    mean = chopper_waveform(duty, tau, 1.0 / p[P_Z_FPWM]).mean_per_peak * peak
    tf = p[P_R_TF] if speed > 0.0 else 0.0
    return braking_force_n(mean, force_per_shaft(p), tf, p[P_R_K])


def rear_force_n(p, duty, speed, wr):
    peak, tau = rear_peak_a(p, speed, wr)
    return rear_force_at(p, duty, speed, peak, tau)


def model_braking_force_n(p, front_a, duty, speed, wr):
    spinning = speed > 0.0
    front = front_force_for_current_n(p, max(front_a, 0.0), spinning)
    return front + rear_force_n(p, duty, speed, wr)


def duty_for_force(p, force, speed, peak, tau):
    """BrakingModel._duty_for_force, the rear's peak current and time constant given."""
    if force <= 0.0:
        return 0.0
    if peak <= 0.0:
        return 0.0
    tf = p[P_R_TF] if speed > 0.0 else 0.0
    mean = braking_current_a(force, force_per_shaft(p), tf, p[P_R_K])
    return chopper_duty_for_mean(mean / peak, tau, 1.0 / p[P_Z_FPWM], p[P_Z_MAXDUTY])


def allocate(p, rated_f, rated_r, demand, target, speed, wf, wr):
    """BrakingModel.allocate: (front current, rear duty, front share, binding). The rear's
    peak current and time constant (the same numbers in each of the reference's calls) are
    computed once."""
    spinning = speed > 0.0
    hard, _ = front_limits_a(p, rated_f, speed, wf)
    i1 = min(max(target, 0.0), hard)
    binding = B_FRONT_LIMIT if target > hard + 1e-12 else B_NONE
    peak, tau = rear_peak_a(p, speed, wr)
    rear_friction = rear_force_at(p, 0.0, speed, peak, tau)
    i1 = min(i1, front_current_for_force_a(p, max(demand - rear_friction, 0.0), spinning))
    f1 = front_force_for_current_n(p, i1, spinning) if i1 > 0.0 else 0.0
    rest = demand - f1
    duty_cap, cap_reason = rear_duty_cap(p, rated_r, peak, tau)
    rear_cap = rear_force_at(p, duty_cap, speed, peak, tau)
    if rest > rear_cap:
        i1 = min(hard, front_current_for_force_a(p, demand - rear_cap, spinning))
        f1 = front_force_for_current_n(p, i1, spinning)
        rest = demand - f1
        binding = cap_reason
        if rest > rear_cap * (1.0 + 1e-9):
            binding = B_CAPACITY_SHORTFALL
    duty = duty_for_force(p, min(rest, rear_cap), speed, peak, tau)
    f1 = front_force_for_current_n(p, i1, spinning)
    f2 = rear_force_at(p, duty, speed, peak, tau)
    total = f1 + f2
    share = f1 / total if total > 0.0 else 0.5
    return i1, duty, share, binding
