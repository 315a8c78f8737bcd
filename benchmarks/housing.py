"""The housing's heat exchange with wind and sun (issue 14): the numbers docs/models.md quotes.

Printed, for the RE 40 (148877) with the bundled housing preset at 25 °C:

- the still-air calibration at the datasheet's nominal point (bare cylinder, area factor k);
- the still-air R_th2 against the housing rise (the nonlinearity a constant R_th2 hides), with
  k and, for comparison, with the same gap closed by a constant parallel conductance instead
  (wind-independent: a lower bound on what the wind does);
- R_th2 at 0, 2, 3 and 5 m/s of wind across the motor axis (along the line), the same wind
  along the axis (across the line), and the robot's own 0.3 m/s in still air;
- the solar gain at 1000 W/m² and the steady housing rise for 3 W of sunshine;
- a clear-sky example (Zürich, 21 June, noon, a line running north) from pvlib;
- what one evaluation of housing_exchange costs.

Run: .venv/bin/python benchmarks/housing.py
"""

from __future__ import annotations

import time
from datetime import UTC, datetime

from linewalk.core.models import housing as h
from linewalk.core.params import presets
from linewalk.core.weather import clear_sky_irradiance_on_housing_w_per_m2

AMBIENT_C = 25.0


def main() -> int:
    motor = presets.load("motor", "re40-148877")
    params = presets.load("housing", "re40")
    surface = h.HousingSurface.calibrated(params, motor)
    bare = h.HousingSurface(
        surface.diameter_m, surface.length_m, surface.emissivity, surface.solar_absorptivity, 1.0
    )
    r_th2 = motor.thermal_resistance_housing_ambient_k_per_w
    rise_n = h.datasheet_housing_rise_k(
        motor.thermal_resistance_winding_housing_k_per_w, r_th2, motor.max_winding_temperature_c
    )
    still = h.air_flow(0.0, 0.0, 0.0, 0.0)

    def r_k(rise: float, flow: h.AirFlow = still) -> float:
        return rise / h.heat_loss_w(surface, AMBIENT_C + rise, AMBIENT_C, flow)

    # the alternative calibration: the gap as a constant conductance beside the bare cylinder
    extra_w_per_k = 1.0 / r_th2 - h.heat_loss_w(bare, AMBIENT_C + rise_n, AMBIENT_C, still) / rise_n

    def r_parallel(rise: float, flow: h.AirFlow = still) -> float:
        loss = h.heat_loss_w(bare, AMBIENT_C + rise, AMBIENT_C, flow) + extra_w_per_k * rise
        return rise / loss

    print(
        f"{motor.name}, housing {params.name}: D = {params.diameter_m * 1e3:g} mm, "
        f"L = {params.length_m * 1e3:g} mm, ε = {params.emissivity:g}, "
        f"α_s = {params.solar_absorptivity:g}; ambient {AMBIENT_C:g} °C, sea level"
    )
    print("\nstill-air calibration at the datasheet's nominal point")
    print(f"  housing rise R_th2/(R_th1+R_th2)·(T_max − 25 °C) = {rise_n:.2f} K")
    bare_r = rise_n / h.heat_loss_w(bare, AMBIENT_C + rise_n, AMBIENT_C, still)
    print(f"  bare cylinder π·D·L, natural convection + radiation: R_th2 = {bare_r:.3f} K/W")
    print(
        f"  area factor k = {surface.area_factor:.4f}: R_th2 = {r_k(rise_n):.4f} K/W "
        f"(datasheet {r_th2:g} K/W, {100 * (r_k(rise_n) / r_th2 - 1):+.2f} %)"
    )
    print(f"  (alternative: a constant parallel {extra_w_per_k * 1e3:.1f} mW/K instead of k)")

    print("\nstill-air R_th2 [K/W] against the housing rise")
    print("  rise [K]    with k   parallel")
    for rise in (1.0, 5.0, 10.0, 20.0, 40.0, 60.0, rise_n, 120.0):
        print(f"  {rise:8.1f}  {r_k(rise):8.3f}  {r_parallel(rise):8.3f}")

    print("\nR_th2 [K/W] in wind (robot at rest)")
    print("  wind [m/s]  across the axis (along the line)       along the axis (across the line)")
    print(f"              at {rise_n:.1f} K   at 40 K  parallel@40 K   at {rise_n:.1f} K   at 40 K")
    for speed in (0.0, 2.0, 3.0, 5.0):
        across = h.air_flow(speed, 0.0, 0.0, 0.0)
        along = h.air_flow(speed, 90.0, 0.0, 0.0)
        print(
            f"  {speed:10.1f}  {r_k(rise_n, across):10.3f}  {r_k(40.0, across):8.3f}"
            f"  {r_parallel(40.0, across):13.3f}  {r_k(rise_n, along):10.3f}"
            f"  {r_k(40.0, along):8.3f}"
        )
    moving = h.air_flow(0.0, 0.0, 0.0, 0.3)
    print(
        f"  robot at 0.3 m/s in still air: {r_k(rise_n, moving):.3f} K/W at {rise_n:.1f} K, "
        f"{r_k(40.0, moving):.3f} K/W at 40 K"
    )
    for rise in (rise_n, 40.0):
        calm = h.housing_exchange(surface, AMBIENT_C + rise, AMBIENT_C, 0.0, 0.0, 0.0, 0.0, 0.0)
        windy = h.housing_exchange(surface, AMBIENT_C + rise, AMBIENT_C, 3.0, 0.0, 0.0, 0.0, 0.0)
        print(
            f"  3 m/s across the axis at {rise:.1f} K: convection ×"
            f"{windy.convection_w / calm.convection_w:.2f}, total loss ×"
            f"{windy.loss_w / calm.loss_w:.2f} of still air"
        )

    gain = h.housing_exchange(surface, 60.0, AMBIENT_C, 0.0, 0.0, 1000.0, 0.0, 0.0).solar_gain_w
    print(f"\nsolar gain at 1000 W/m² (α_s = {params.solar_absorptivity:g}, D·L): {gain:.3f} W")
    print("steady housing rise for 3 W of sunshine (no current)")
    print(f"  constant R_th2 = {r_th2:g} K/W: {3.0 * r_th2:.2f} K")
    for label, flow in (
        ("still air", still),
        ("robot at 0.3 m/s", moving),
        ("2 m/s across the axis", h.air_flow(2.0, 0.0, 0.0, 0.0)),
        ("5 m/s across the axis", h.air_flow(5.0, 0.0, 0.0, 0.0)),
    ):
        print(f"  {label}: {h.steady_housing_rise_k(surface, 3.0, AMBIENT_C, flow):.2f} K")

    noon = datetime(2024, 6, 21, 11, 30, tzinfo=UTC)
    sky = clear_sky_irradiance_on_housing_w_per_m2(47.37, 8.54, 400.0, [noon], 0.0, 0.2)[0]
    sun = h.solar_gain_w_per_m(params.diameter_m, params.solar_absorptivity, sky) * params.length_m
    print(
        f"\nclear sky, Zürich (47.37° N, 8.54° E, 400 m), 2024-06-21 11:30 UTC, line north: "
        f"I_T = {sky:.0f} W/m², absorbed {sun:.2f} W"
    )

    n = 2000
    begin = time.perf_counter()
    for k in range(n):
        h.housing_exchange(surface, 60.0 + 1e-3 * k, AMBIENT_C, 2.0, 30.0, 500.0, 10.0, 0.3)
    cost = (time.perf_counter() - begin) / n
    print(f"\none housing_exchange: {cost * 1e6:.0f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
