"""What the kernel's speed work changed (issue 12), piece by piece, on plain Python: the
chopper duty's Newton (models/channels.py, the reference's too) converges for every request,
rounding-size ones included; the kernel's kept answers (geometry, envelope segment) are the
numbers the full computation gives. The whole kernel against ``simulate()`` at every step is
tests/running/test_batch_agreement.py."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from linewalk.core.models.channels import chopper_duty_for_mean, chopper_waveform
from linewalk.core.params import presets
from linewalk.running.batch import layout as L
from linewalk.running.batch.kernel_loop import env_index, env_index_from
from linewalk.running.batch.line_kernel import (
    forget_geometry,
    geometry_at,
    geometry_kept,
    span_at,
    wheel_slopes,
    wire_energy,
)


@pytest.mark.parametrize("ratio", [0.01, 0.2, 1.0, 10.0])
@pytest.mark.parametrize("request_per_peak", [1e-18, 1e-12, 1e-6, 1e-3, 0.1, 0.5])
def test_duty_for_mean_inverts_the_shape_for_tiny_and_large_requests(ratio, request_per_peak):
    """mean(duty(m)) = m to 1e-13 relative (period 1 s, so ratio = τ); where the request is
    small the duty is the pulse's √(2·τ·m) (mean = a²/2·τ for a = u/τ ≪ 1, hand-derived) to
    the series' next term, a/3 relative."""
    top = chopper_waveform(0.98, ratio, 1.0).mean_per_peak
    if request_per_peak >= top:
        pytest.skip("saturates (test_channels)")
    u = chopper_duty_for_mean(request_per_peak, ratio, 1.0, 0.98)
    assert chopper_waveform(u, ratio, 1.0).mean_per_peak == pytest.approx(
        request_per_peak, rel=1e-13
    )
    pulse = math.sqrt(2.0 * ratio * request_per_peak)
    if pulse / ratio < 1e-3:
        assert u == pytest.approx(pulse, rel=pulse / ratio / 3.0 + 1e-15)


def test_duty_for_mean_of_rounding_noise_is_the_pulse_not_an_unconverged_iterate():
    """A request of 1e-17 (a braking force that rounds to nearly zero) was where the old
    Newton on the cancelling closed form ran out of iterations; it now gives √(2·τ·m)."""
    for m in (5.3e-18, 1.1e-17, 1.6e-16):
        u = chopper_duty_for_mean(m, 0.2, 1.0, 0.98)
        assert u == pytest.approx(math.sqrt(2.0 * 0.2 * m), rel=1e-7)


def test_env_index_from_any_hint_is_env_index():
    """The forward search from any hint finds the binary search's segment, before the first
    start, on the starts themselves, past the last and for NaN."""
    rng = np.random.default_rng(3)
    starts = np.concatenate(([0.0], np.cumsum(rng.uniform(0.5, 12.0, 60))))
    env = np.zeros((len(starts) + 5, L.V_SIZE))  # padded rows as pack() leaves them
    env[: len(starts), L.V_START] = starts
    nseg = len(starts)
    queries = [
        *rng.uniform(-5.0, starts[-1] + 20.0, 300),
        *starts,
        -1.0,
        starts[-1] + 1e3,
        math.nan,
    ]
    for q in queries:
        want = env_index(env, nseg, q)
        for hint in (-1, 0, 7, nseg // 2, nseg - 1, nseg + 2, want, max(want - 1, 0)):
            assert env_index_from(env, nseg, q, hint) == want, (q, hint)


def test_kept_geometry_is_geometry_at_bit_for_bit(reference_mission):
    """geometry_kept through a sequence that repeats positions (as the loop does) answers
    exactly what geometry_at does, for each query."""
    from linewalk.running.batch.pack import pack
    from linewalk.running.batch.scenario import Scenario

    mission = reference_mission
    packed, _ = pack([(0, Scenario(mission, "paper"))])
    line, nspan = packed.line(0), int(packed.nspans[0])
    x = np.zeros(L.X_SIZE)
    forget_geometry(x)
    total = mission.line.total_arc_length_m
    rng = np.random.default_rng(8)
    walk = np.sort(rng.uniform(0.0, total, 200))
    queries = []
    for a, b in itertools.pairwise(walk):
        queries += [0.5 * (a + b), 0.5 * (a + b), b, b, b]
    queries += [0.0, total]
    for q in queries:
        got = geometry_kept(x, line, nspan, float(q))
        assert got == geometry_at(line, nspan, float(q))
        assert got == mission.line.geometry_at(float(q))


def test_the_kernels_loaded_line_is_the_loaded_sections_bit_for_bit(reference_mission):
    """The kernel's line functions on the packed loaded table (numpy arrays) answer exactly
    what LoadedSection's geometry_at, wheel_slopes_at and wire_energy_at do (Python lists,
    the same lookups), at random positions, at the towers and where a wheel crosses one."""
    import dataclasses

    from linewalk.core.line.loaded.section import LoadedSection
    from linewalk.running.batch.pack import pack
    from linewalk.running.batch.scenario import Scenario

    ledger = reference_mission.line
    robot = reference_mission.robot
    loaded = LoadedSection.build(
        ledger,
        robot.mass_kg,
        robot.wheelbase_m,
        presets.load("wire", reference_mission.config.wire),
    )
    mission = dataclasses.replace(reference_mission, line=loaded)
    packed, others = pack([(0, Scenario(mission, "servo"))])
    assert not others
    line, nspan = packed.line(0), int(packed.nspans[0])
    total = loaded.total_arc_length_m
    half = 0.5 * robot.wheelbase_m
    rng = np.random.default_rng(15)
    queries = [0.0, total, *rng.uniform(0.0, total, 400)]
    for tower in loaded.tower_arc_positions_m:
        for q in (tower, tower - half, tower + half, np.nextafter(tower + half, -1.0)):
            if 0.0 <= q <= total:
                queries.append(float(q))
    for q in map(float, queries):
        i, _, slope, _ = got = geometry_at(line, nspan, q)
        assert got == loaded.geometry_at(q), q
        assert i == span_at(line, nspan, q)
        assert wheel_slopes(line, nspan, i, q, slope) == loaded.wheel_slopes_at(q), q
        assert wire_energy(line, i, q) == loaded.wire_energy_at(q), q
