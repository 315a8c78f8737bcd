"""The wire bends under the robot: the loaded-span model's numbers on the reference line.

For the default robot (40 kg) and the heavy benchmark robot (58 kg, benchmarks/missions/
robot-heavy.toml) on examples/reference-114-119-towers.csv with the 7/3.15 wire preset, prints:
the table's build time and measured errors; the steepest slopes felt (under a wheel, on its
contact tangent, the robot's effective slope) against the unloaded catenary's; per span the
extra sag, the horizontal tension and the energy with the robot at mid-span; the work of the
slope force from tower to tower against m·g·Δh; one load against two; how far the position
drifts from the rolled distance; the agreement with the discretised chain; and the cost of
`LoadedLine.geometry_at` relative to `LineSection.geometry_at` (median of repeats, one core).

    .venv/bin/python benchmarks/loaded_span.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np

from linewalk.core.line import LineSection, load_ledger
from linewalk.core.line.loaded import LoadedLine
from linewalk.core.line.loaded.chain import chain_for_span
from linewalk.core.params import presets
from linewalk.core.params.records import RobotParams, WireParams
from linewalk.core.units import GRAVITY_M_PER_S2 as G

ROOT = Path(__file__).resolve().parents[1]
LEDGER = ROOT / "examples" / "reference-114-119-towers.csv"
HEAVY = ROOT / "benchmarks" / "missions" / "robot-heavy.toml"


def scan_positions(line: LineSection, half_m: float) -> np.ndarray:
    """Every 0.5 m, every 2 cm within 3 m of a tower, and the points where a wheel crosses."""
    total = line.total_arc_length_m
    out = [np.linspace(0.0, total, int(total / 0.5) + 1)]
    for t in line.tower_arc_positions_m:
        out.append(np.clip(np.arange(t - 3.0, t + 3.0, 0.02), 0.0, total))
        out.append(np.clip(np.array([t - half_m, t, t + half_m]), 0.0, total))
    return np.unique(np.concatenate(out))


def gauss_integral(f, a: float, b: float, n: int = 40) -> float:
    nodes, weights = np.polynomial.legendre.leggauss(n)
    xs = 0.5 * (b - a) * nodes + 0.5 * (a + b)
    return 0.5 * (b - a) * float(np.dot(weights, [f(float(x)) for x in xs]))


def deg(rad: float) -> float:
    return math.degrees(rad)


def report(line: LineSection, robot: RobotParams, wire: WireParams, repeats: int) -> None:  # noqa: C901 (a report read top to bottom)
    m, a = robot.mass_kg, robot.wheelbase_m
    weight = m * G
    print(f"\n=== {robot.name}: {m:g} kg, wheelbase {a:g} m ===")
    start = time.perf_counter()
    loaded = LoadedLine(line, m, a, wire)
    build = time.perf_counter() - start
    errors = loaded.table_errors
    err_m = max(v for k, v in errors.items() if k.endswith("_m"))
    err_rad = max(v for k, v in errors.items() if k.endswith("_rad"))
    print(
        f"table: built in {build:.2f} s; largest midpoint error {err_m * 1e3:.4f} mm, "
        f"{deg(err_rad):.6f}°, {errors['delta_tension_n']:.4f} N"
    )

    # --- slopes ---------------------------------------------------------------------------------
    positions = scan_positions(line, 0.5 * a)
    unloaded = np.array([line.geometry_at(float(s))[2] for s in positions])
    states = [loaded.state_at(float(s)) for s in positions]
    effective = np.array([st.slope_angle_rad for st in states])
    sides, contacts = [], []
    for st in states:
        for w in (st.front, st.rear):
            if w.span_index is not None:
                sides += [w.slope_before_rad, w.slope_after_rad]
                contacts.append(w.contact_slope_rad)
    sides_a, contacts_a = np.array(sides), np.array(contacts)
    print("steepest slopes [°]            descent    climb")
    for name, values in (
        ("unloaded catenary", unloaded),
        ("wire just beside a wheel", sides_a),
        ("a wheel's contact tangent", contacts_a),
        ("robot's effective slope", effective),
    ):
        print(f"  {name:28s} {deg(values.min()):8.3f} {deg(values.max()):8.3f}")
    change = effective - unloaded
    k = int(np.argmax(np.abs(change)))
    print(
        f"  largest change of the robot's slope: {deg(change[k]):+.3f}° at {positions[k]:.2f} m "
        f"(unloaded {deg(unloaded[k]):.3f}°)"
    )

    # --- per span, robot mid-span -----------------------------------------------------------------
    print(
        "span  extra sag   ΔH mid-span     max ΔH    strain E  wire grav.  wire E   robot PE "
        "to mid   m·g·(extra sag)   work − m·g·Δh"
    )
    half = 0.5 * a
    for span in line.spans:
        mid = span.start_arc_m + 0.5 * span.arc_length_m
        st = loaded.solve_at(mid)
        h0 = span.catenary_constant_m * wire.weight_n_per_m
        dip = line.geometry_at(mid)[1] - st.elevation_m
        on_span = positions[
            (positions >= span.start_arc_m) & (positions <= mid * 2 - span.start_arc_m)
        ]
        dh_max = max(loaded.horizontal_tension_at(float(s)) for s in on_span[::20]) - h0
        robot_pe = weight * (st.elevation_m - span.start_elevation_m)
        end = span.start_arc_m + span.arc_length_m
        cuts = sorted({span.start_arc_m, span.start_arc_m + half, end - half, end})
        work = weight * sum(
            gauss_integral(lambda s: math.sin(loaded.geometry_at(s)[2]), lo, hi)
            for lo, hi in pairwise(cuts)
        )
        mgdh = weight * (span.end_elevation_m - span.start_elevation_m)
        dh = st.horizontal_tension_n - h0
        print(
            f"{span.from_tower_id}-{span.to_tower_id}  {dip:6.3f} m  {dh:7.1f} N "
            f"({dh / h0 * 100:4.1f} %)  {dh_max:7.1f} N  "
            f"{st.wire_strain_energy_j:7.1f} J  {st.wire_gravity_energy_j:8.1f} J  "
            f"{st.wire_energy_j:6.1f} J  {robot_pe:9.1f} J  {weight * dip:9.1f} J  "
            f"{work - mgdh:+8.3f} J of {mgdh:.0f} J"
        )

    # --- one load or two -------------------------------------------------------------------------
    one = LoadedLine(line, m, 0.0, wire)
    print("one load (wheelbase 0) instead of two, span 1:")
    span = line.spans[0]
    for s in (span.start_arc_m + 5.0, span.start_arc_m + 0.5 * span.arc_length_m):
        two_s, one_s = loaded.solve_at(s), one.solve_at(s)
        higher = two_s.elevation_m - one_s.elevation_m
        tension = two_s.horizontal_tension_n - one_s.horizontal_tension_n
        print(
            f"  at {s:6.1f} m: reference point {1e3 * higher:+.2f} mm higher with two, "
            f"H {tension:+.2f} N, "
            f"robot slope {deg(two_s.slope_angle_rad - one_s.slope_angle_rad):+.4f}°; wheels "
            f"(front, rear) on {deg(two_s.front.contact_slope_rad):.3f}°, "
            f"{deg(two_s.rear.contact_slope_rad):.3f}° vs one load's sides "
            f"{deg(one_s.front.slope_after_rad):.3f}°, {deg(one_s.rear.slope_before_rad):.3f}°"
        )

    # --- position vs rolled distance --------------------------------------------------------------
    ea = wire.axial_stiffness_n
    grid = np.linspace(0.0, line.total_arc_length_m, 5001)
    excess = []
    for s in grid:
        st = loaded.state_at(float(s))
        i = st.span_index
        h0 = line.spans[i].catenary_constant_m * wire.weight_n_per_m
        # the wire between the wheels (or beside the one wheel on this span)
        inner = st.front.slope_before_rad
        if st.front.span_index != i:
            inner = st.rear.slope_after_rad
        t_loaded = st.horizontal_tension_n / math.cos(inner)
        t_unloaded = h0 / math.cos(line.geometry_at(float(s))[2])
        excess.append((t_loaded - t_unloaded) / ea)
    rolled = float(np.trapezoid(excess, grid))
    print(
        f"rolled distance − position over the section: {rolled * 100:.1f} cm in "
        f"{line.total_arc_length_m:.0f} m ({rolled / line.total_arc_length_m:.1e})"
    )

    # --- the discretised chain --------------------------------------------------------------------
    worst_y = worst_slope = worst_h = worst_e = 0.0
    chain_time = 0.0
    for i, span in enumerate(line.spans):
        total = span.arc_length_m
        for local in (0.1, 3.0, 0.25 * total, 0.5 * total, total - 3.0, total - 0.1):
            s = span.start_arc_m + local
            st = loaded.state_at(s)
            wheels = [w for w in (st.front, st.rear) if w.span_index == i]
            loads = [(local, 0.0), *((w.position_m - span.start_arc_m, w.load_n) for w in wheels)]
            t0 = time.perf_counter()
            chain, _ = chain_for_span(span, wire.weight_n_per_m, ea, loads)
            bare, _ = chain_for_span(span, wire.weight_n_per_m, ea)
            chain_time += time.perf_counter() - t0
            nodes = chain.load_nodes
            slopes = chain.link_slopes_rad()
            y0 = span.start_elevation_m
            worst_y = max(worst_y, abs(st.elevation_m - y0 - chain.y_m[nodes[0]]))
            for w, node in zip(wheels, nodes[1:], strict=True):
                worst_y = max(worst_y, abs(w.elevation_m - y0 - chain.y_m[node]))
                worst_slope = max(
                    worst_slope,
                    abs(w.slope_before_rad - slopes[node - 1]),
                    abs(w.slope_after_rad - slopes[node]),
                )
            if st.rear.span_index == st.front.span_index == i:
                h_chain = float(np.median(chain.horizontal_tension_n))
                worst_h = max(worst_h, abs(st.horizontal_tension_n / h_chain - 1.0))
                stored = (chain.energy_gravity_j + chain.energy_strain_j) - (
                    bare.energy_gravity_j + bare.energy_strain_j
                )
                worst_e = max(worst_e, abs(st.wire_energy_j - stored))
    print(
        f"chain (links ≈ 1 m, 2 cm at the wheels; 30 shapes in {chain_time:.1f} s) vs table: "
        f"elevation {worst_y * 1e3:.3f} mm, slope {deg(worst_slope):.5f}°, "
        f"H {worst_h:.1e} relative, wire energy {worst_e:.3f} J"
    )

    # --- lookup cost ------------------------------------------------------------------------------
    rng = np.random.default_rng(1)
    sample = [float(s) for s in rng.uniform(0.0, line.total_arc_length_m, 20000)]

    def once(f) -> float:
        t0 = time.perf_counter()
        for s in sample:
            f(s)
        return (time.perf_counter() - t0) / len(sample)

    # interleaved, so that a change of the machine's load hits both alike
    pairs = [(once(line.geometry_at), once(loaded.geometry_at)) for _ in range(repeats)]
    base = statistics.median(b for b, _ in pairs)
    ours = statistics.median(o for _, o in pairs)
    ratio = statistics.median(o / b for b, o in pairs)
    print(
        f"lookup: LineSection.geometry_at {base * 1e6:.2f} µs, LoadedLine.geometry_at "
        f"{ours * 1e6:.2f} µs: ratio {ratio:.2f} (median of {repeats} interleaved pairs)"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    line = load_ledger(LEDGER)
    wire = presets.load("wire", "gs-7x3.15")
    print(
        f"line {LEDGER.name}: {len(line.spans)} spans, {line.total_arc_length_m:.1f} m; wire "
        f"{wire.name}, w = {wire.weight_n_per_m:.3f} N/m, "
        f"EA = {wire.axial_stiffness_n / 1e6:.2f} MN"
    )
    for robot in (presets.load("robot", "default"), presets.load("robot", HEAVY)):
        report(line, robot, wire, args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
