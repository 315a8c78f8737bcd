"""The robot runtime runs the check before departure and reports the supervisor's escalations
and halts to the ground as alarms (issue 9: a stretch the robot cannot pass ends clamped,
with an alarm the ground station sees)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from linewalk.edge.runtime.hardware import SimHardware
from linewalk.edge.runtime.loop import RobotRuntime
from linewalk.edge.telemetry.outbox import Outbox
from linewalk.edge.telemetry.schema import validate_record


def _ridge(tmp_path: Path):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from conftest import make_mission

    # 19° descents the unpowered channels cannot hold, then a 17° climb beyond the drives (on
    # the ledger's catenary, which the stretches below are; the loaded wire eases the last
    # 10 m before R2 to above_rating)
    return make_mission(
        tmp_path,
        [("R1", 400.0, 500.0), ("R2", 400.0, 390.0), ("R3", 400.0, 280.0), ("R4", None, 370.0)],
        line_model="unloaded",
    )


@pytest.mark.slow
def test_runtime_reports_the_check_and_the_halt(tmp_path: Path):
    mission = _ridge(tmp_path)
    box = Outbox(str(tmp_path / "o.db"), fsync="normal")
    rt = RobotRuntime(
        mission, SimHardware(mission), box, "r1", strategy="paper", speedup=0, max_time_s=6000.0
    )
    rt.run()
    records = [json.loads(p.body) for p in box.pending(0, 1_000_000)]
    for record in records:
        validate_record(record)  # every alarm kind is one the ground accepts
    alarms = [r for r in records if r["kind"] == "alarm"]
    kinds = [a["alarm"] for a in alarms]
    assert kinds[0] == "departure_check"
    assert "verdict: not feasible" in alarms[0]["reason"]
    assert "powered_braking 0-415 m (#R1-#R2)" in alarms[0]["reason"]
    assert "cannot_proceed" in alarms[0]["reason"]
    assert "powered_braking" in kinds and "cannot_proceed" in kinds
    halt = next(a for a in alarms if a["alarm"] == "cannot_proceed")
    assert rt.check_result.exit_code == 4
    listed = next(s for s in rt.check_result.of_kind("cannot_proceed") if s.reached)
    assert listed.span == "#R3-#R4" and "climb of" in halt["reason"]
    assert listed.start_m - 5.0 < halt["position_m"] < listed.start_m
    # the robot waits clamped where it halted: the last telemetry is at rest there
    last = [r for r in records if r["kind"] == "telemetry"][-1]
    assert last["speed_m_per_s"] == 0.0 and last["mode"] == "hold"
    assert abs(last["position_m"] - halt["position_m"]) < 0.1
    assert "overspeed" not in kinds and "battery_empty" not in kinds


@pytest.mark.slow
def test_a_model_mismatch_reaches_the_ground_as_an_alarm(tmp_path: Path):
    """On a robot whose motors are 20 % off their datasheet in opposite directions the observer's
    model_mismatch (issue 22) is an alarm of the robot's telemetry, naming the motor; on the
    datasheet robot none is sent."""
    import dataclasses

    from linewalk.core.mission import PlantRobot, load_mission
    from linewalk.core.params.mismatch import scaled_motor

    root = Path(__file__).resolve().parents[3]
    mission = load_mission(root / "examples" / "reference-114-119.toml")
    mission = dataclasses.replace(
        mission, config=mission.config.model_copy(update={"estimator": "observer"})
    )
    mismatched = dataclasses.replace(
        mission,
        plant=PlantRobot(
            mission.robot,
            scaled_motor(mission.front_motor, dict.fromkeys(("R_th1", "R_th2", "C_w", "C_s"), 1.2)),
            scaled_motor(mission.rear_motor, dict.fromkeys(("R_th1", "R_th2", "C_w", "C_s"), 0.8)),
            mission.gearhead,
        ),
    )
    found = {}
    for name, m in (("datasheet", mission), ("mismatched", mismatched)):
        box = Outbox(str(tmp_path / f"{name}.db"), fsync="normal")
        RobotRuntime(m, SimHardware(m), box, "r1", strategy="paper", speedup=0).run()
        records = [json.loads(p.body) for p in box.pending(0, 1_000_000)]
        for record in records:
            validate_record(record)
        found[name] = [
            r["reason"] for r in records if r["kind"] == "alarm" and r["alarm"] == "model_mismatch"
        ]
    assert found["datasheet"] == []
    # the innovation test names each motor; the online learning (issue 22 item 2) also each
    # parameter it clamped at the tolerance's edge (R_th1 20 % off: outside its ±10 %)
    assert len(found["mismatched"]) >= 2
    assert all("front" in r or "rear" in r for r in found["mismatched"])
    assert any("front" in r for r in found["mismatched"])
    assert any("rear" in r for r in found["mismatched"])
    assert any("front motor R_th1" in r for r in found["mismatched"])
