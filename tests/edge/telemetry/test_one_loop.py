"""One closed loop: the robot runtime on the simulated backend steps exactly as the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from linewalk.control.closed_loop import ClosedLoop
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.mission import load_mission
from linewalk.edge.runtime.hardware import SimHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.telemetry.outbox import Outbox
from linewalk.running.sim.simulator import simulate

REFERENCE = Path(__file__).resolve().parents[3] / "examples" / "reference-114-119.toml"


def test_the_runtime_records_what_the_simulator_records(tmp_path: Path) -> None:
    """Same controller, estimator and plant, same order: every telemetry record of 300 s (one per
    period) carries the simulator's speed, estimate and binding at the same time, to the bit."""
    mission = load_mission(REFERENCE)
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    rt = RobotRuntime(mission, SimHardware(mission), box, "r1", speedup=0, max_time_s=300.0)
    assert rt.run() == "timeout"
    records = [json.loads(p.body) for p in box.pending(0, 1_000_000)]
    telemetry = [r for r in records if r["kind"] == "telemetry"]
    s = simulate(mission).signals
    n = len(telemetry)
    assert n == rt.stats.steps + 1 > 500
    t = np.array([r["time_s"] for r in telemetry])
    assert np.array_equal(t, s["time_s"][:n])
    for name in (
        "speed_m_per_s",
        "estimated_winding_temperature_front_c",
        "estimated_winding_temperature_rear_c",
    ):
        got = np.array([r[name] for r in telemetry], dtype=float)
        assert np.array_equal(got, s[name][:n], equal_nan=True), name
    assert [r["binding"] for r in telemetry] == [str(b) for b in s["binding"][:n]]
    # the brake resistor (issue 24 item 5): the robot sends its supervisor's estimate (null in
    # the record before its first measurement; a record's estimate is its command's, a period
    # before the plant's row), which follows the plant's temperature
    resistor = np.array([r["brake_resistor_temperature_c"] for r in telemetry], dtype=float)
    assert np.isnan(resistor[0])
    resistor = resistor[1:]
    assert np.max(np.abs(resistor - s["brake_resistor_temperature_c"][1:n])) < 0.5
    assert np.max(resistor) > resistor[0] + 1.0  # it warms while the chopper brakes


class _Counting:
    def __init__(self) -> None:
        self.calls: list[tuple[str, float]] = []

    def step(self, t_s: float, *args: object) -> object:
        self.calls.append((type(args[0]).__name__, t_s))
        return Command(Mode.HOLD) if isinstance(args[0], Measurement) else _EST


_EST = WindingEstimate(20.0, 20.0, 20.0, 20.0)


def test_the_order_estimate_after_each_measurement() -> None:
    """The estimator runs once per measurement at its time; the controller sees the estimate
    of the measurement it is given."""
    m0 = Measurement(0.0, 0.0, 0.0, 0.0, *([float("nan")] * 4), 0.0, 0.0, 48.0, 1.0, 20.0, True)
    order: list[str] = []
    controller, estimator = _Counting(), _Counting()

    def actuate(t: float, dt: float, command: Command) -> Measurement:
        order.append(f"actuate {t:g}")
        return m0

    loop = ClosedLoop(controller, estimator, actuate, m0)  # type: ignore[arg-type]
    step = loop.step(0.5)
    step = loop.step(0.5)
    assert step.time_s == loop.time_s == 1.0 and step.estimate is _EST
    assert [t for _, t in estimator.calls] == [0.0, 0.5, 1.0]
    assert [t for _, t in controller.calls] == [0.0, 0.5]
    assert order == ["actuate 0", "actuate 0.5"]
