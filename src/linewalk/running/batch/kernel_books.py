"""The kernel plant's books: :class:`linewalk.running.plant.simulated_books.PlantBooks`' battery, both
thermal networks' exact steps and the flange sensors, on one scenario's rows (see
:mod:`.kernel_plant`, which calls them in the plant's order). Plain Python over arrays:
:mod:`.generate` compiles it."""

from __future__ import annotations

from linewalk.core.models.battery import (
    open_circuit_voltage_v,
    state_of_charge_after,
)
from linewalk.core.models.brake_resistor import held_power_step_c
from linewalk.core.models.channels import (
    battery_current_for_power_a,
)
from linewalk.core.models.sensors import lag_update, quantise
from linewalk.core.models.thermal import step
from linewalk.running.batch.kernel_braking import (
    front_network,
    rear_network,
)
from linewalk.running.batch.layout import (
    E_AUXILIARY,
    E_BATTERY_DISCHARGED,
    E_BATTERY_INTERNAL,
    E_BATTERY_STORED,
    E_BRAKE_RESISTOR,
    E_COPPER_FRONT,
    E_COPPER_REAR,
    P_AMBIENT,
    P_AUX_W,
    P_B_CAP,
    P_B_CELLS,
    P_B_RS,
    P_B_VE,
    P_B_VF,
    P_F_TF,
    P_R_TF,
    P_S_PERIOD,
    P_S_RES,
    P_S_TAU,
    P_W_PER_V,
    P_ZR_C,
    P_ZR_RTH,
    X_LAGF,
    X_LAGR,
    X_LAST_VOLT,
    X_NEXT_SAMPLE,
    X_NOISE_I,
    X_PENDING_J,
    X_SAMPF,
    X_SAMPR,
    X_SAMPTF,
    X_SAMPTR,
    X_SOC,
    X_TBR,
    X_TSF,
    X_TSR,
    X_TWF,
    X_TWR,
)


def battery_ocv(p, soc):
    return open_circuit_voltage_v(soc, p[P_B_CELLS], p[P_B_VE], p[P_B_VF])


def battery(p, x, fl, h):
    """PlantBooks._battery."""
    aux_j = p[P_AUX_W] * h
    fl[E_AUXILIARY] += aux_j
    terminal_j = x[X_PENDING_J] - aux_j
    x[X_PENDING_J] = 0.0
    ocv = battery_ocv(p, x[X_SOC])
    current = battery_current_for_power_a(terminal_j / h, ocv, p[P_B_RS])
    chemical_j = ocv * current * h
    fl[E_BATTERY_INTERNAL] += p[P_B_RS] * current * current * h
    if chemical_j >= 0.0:
        fl[E_BATTERY_STORED] += chemical_j
    else:
        fl[E_BATTERY_DISCHARGED] -= chemical_j
    x[X_LAST_VOLT] = ocv + p[P_B_RS] * current
    x[X_SOC] = state_of_charge_after(x[X_SOC], current, h, p[P_B_CAP])


def heat(p, x, fl, h, distance, rms_f, rms_r):
    """PlantBooks._thermal: both networks' exact step (thermal.step) and the brake
    resistor's node."""
    w = p[P_W_PER_V] * distance / h
    res = step(front_network(p), x[X_TWF], x[X_TSF], rms_f, p[P_AMBIENT], h, p[P_F_TF] * w)
    x[X_TWF] = res.winding_temperature_c
    x[X_TSF] = res.housing_temperature_c
    fl[E_COPPER_FRONT] = res.copper_loss_j
    res = step(rear_network(p), x[X_TWR], x[X_TSR], rms_r, p[P_AMBIENT], h, p[P_R_TF] * w)
    x[X_TWR] = res.winding_temperature_c
    x[X_TSR] = res.housing_temperature_c
    fl[E_COPPER_REAR] = res.copper_loss_j
    # PlantBooks._resistor_heat: the step's dissipation in R_Z held
    power = fl[E_BRAKE_RESISTOR] / h
    x[X_TBR] = held_power_step_c(x[X_TBR], power, p[P_AMBIENT], p[P_ZR_RTH], p[P_ZR_C], h)


def sensors(p, x, noise, t_s, h):
    """PlantBooks._sensors; False when the noise stream ran out (the run leaves the kernel)."""
    x[X_LAGF] = lag_update(x[X_LAGF], x[X_TSF], h, p[P_S_TAU])
    x[X_LAGR] = lag_update(x[X_LAGR], x[X_TSR], h, p[P_S_TAU])
    if t_s + 1e-9 >= x[X_NEXT_SAMPLE]:
        k = int(x[X_NOISE_I])
        if k + 2 > noise.shape[0]:
            return False
        x[X_SAMPF] = quantise(x[X_LAGF] + noise[k], p[P_S_RES])
        x[X_SAMPR] = quantise(x[X_LAGR] + noise[k + 1], p[P_S_RES])
        x[X_NOISE_I] = k + 2
        x[X_SAMPTF] = t_s
        x[X_SAMPTR] = t_s
        x[X_NEXT_SAMPLE] = max(x[X_NEXT_SAMPLE] + p[P_S_PERIOD], t_s)
    return True
