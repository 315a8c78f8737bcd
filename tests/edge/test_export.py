"""Tests for linewalk.edge.io.export (and the report): real runs of the reference mission, no mocks.

Layers: hand-computed values (rated current at 25 °C), invariants (recorded resistor power
integrates to the audit's energy; derating falls with ambient; heating settles on the
closed-form steady state), and file round trips (CSV and Parquet give back the trace).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from linewalk.core.drivetrain import motor_unit
from linewalk.core.mission import load_mission
from linewalk.core.models import thermal
from linewalk.core.params import presets
from linewalk.edge.io import export, report
from linewalk.edge.io.plots import cumulative_energy_wh
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

MISSION = Path(__file__).parents[2] / "examples" / "reference-114-119.toml"
STEP_S = 1.0  # coarse step: a whole mission in well under a second
SUMMARY_KEYS = (
    "peak_winding_temperature_front_c",
    "peak_winding_temperature_rear_c",
    "max_abs_winding_temperature_difference_k",
    "final_abs_winding_temperature_difference_k",
    "energy_to_battery_wh",
    "energy_dissipated_brake_resistor_wh",
    "thermal_stop_count",
    "thermal_stop_time_s",
    "mission_time_s",
    "energy_audit_residual_percent",
)


def _strict_json(path: Path) -> object:
    """Parse JSON, failing on NaN/Infinity (which json.loads would otherwise accept)."""

    def reject(token: str) -> None:
        raise ValueError(f"non-finite number {token} in {path}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=reject)


@pytest.fixture(scope="module")
def result() -> SimulationResult:
    return simulate(load_mission(MISSION), "paper", step_s=STEP_S)


@pytest.fixture(scope="module")
def motor():  # type: ignore[no-untyped-def]
    return presets.load("motor", "re40-148877")


# ---------------------------------------------------------------- traces


def test_dataframe_has_every_signal_with_its_type(result: SimulationResult) -> None:
    frame = export.to_dataframe(result)
    assert list(frame.columns) == list(result.signals)
    assert len(frame) == len(result.signals["time_s"])
    assert pd.api.types.is_string_dtype(frame["binding"])
    for name in export.INTEGER_SIGNALS:
        assert pd.api.types.is_integer_dtype(frame[name]), name
    np.testing.assert_array_equal(
        frame["winding_temperature_front_c"], result.signals["winding_temperature_front_c"]
    )
    assert frame.attrs["signal_units"]["time_s"] == "s"


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_trace_round_trip(result: SimulationResult, tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"trace.{suffix}"
    writer = export.write_trace_csv if suffix == "csv" else export.write_trace_parquet
    writer(result, path)
    back = export.read_trace(path)
    frame = export.to_dataframe(result)
    assert back.shape == frame.shape
    assert list(back.columns) == list(frame.columns)
    for name in frame.columns:
        if name in export.TEXT_SIGNALS:
            assert back[name].tolist() == frame[name].tolist()
        else:
            # CSV keeps 10 significant digits; Parquet is exact
            np.testing.assert_allclose(
                back[name].to_numpy(float),
                frame[name].to_numpy(float),
                rtol=1e-9 if suffix == "csv" else 0.0,
                atol=1e-12,
                equal_nan=True,
                err_msg=name,
            )
    # a plain reader sees the same table shape
    plain = pd.read_csv(path) if suffix == "csv" else pd.read_parquet(path)
    assert plain.shape == frame.shape


def test_write_run_writes_all_files(result: SimulationResult, tmp_path: Path) -> None:
    written = export.write_run(result, tmp_path / "run")
    assert set(written) == {
        "trace.csv",
        "trace.parquet",
        "summary.json",
        "events.json",
        "audit.json",
    }
    for name, path in written.items():
        assert path == tmp_path / "run" / name
        assert path.stat().st_size > 0
    events = _strict_json(written["events.json"])
    assert events == [e.to_dict() for e in result.events]
    audit = _strict_json(written["audit.json"])
    assert isinstance(audit, dict)
    assert [s["span"] for s in audit["per_span"]] == result.metadata["span_names"]


def test_write_run_without_pyarrow_writes_the_csv_trace_only(
    result: SimulationResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The lean install (`make demo`, the demo extra) has no pyarrow: the run's files without
    trace.parquet, the rest as always."""
    find_spec = export.importlib.util.find_spec

    def without_pyarrow(name: str, *args: object) -> object:
        return None if name == "pyarrow" else find_spec(name, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(export.importlib.util, "find_spec", without_pyarrow)
    assert not export.parquet_available()
    written = export.write_run(result, tmp_path / "run")
    assert set(written) == {"trace.csv", "summary.json", "events.json", "audit.json"}
    assert not (tmp_path / "run" / "trace.parquet").exists()
    assert export.read_trace(written["trace.csv"]).shape[0] == len(result.signals["time_s"])


def test_summary_json_is_complete_and_finite(result: SimulationResult, tmp_path: Path) -> None:
    doc = _strict_json(export.write_summary_json(result, tmp_path / "summary.json"))
    assert isinstance(doc, dict)
    assert set(doc) == {"summary", "events", "audit", "metadata"}
    summary = doc["summary"]
    for key in SUMMARY_KEYS:
        assert isinstance(summary[key], (int, float)) and math.isfinite(summary[key]), key
    assert summary["completed"] is True
    assert summary["event_counts"]["mission_complete"] == 1
    assert doc["events"][-1]["kind"] == "mission_complete"
    assert doc["metadata"]["strategy"] == "paper"
    assert doc["metadata"]["span_names"] == result.metadata["span_names"]
    assert doc["audit"]["total"]["brake_resistor_wh"] == pytest.approx(
        summary["energy_dissipated_brake_resistor_wh"], rel=1e-12
    )


def test_jsonable_turns_non_finite_into_null() -> None:
    data = {
        "a": float("nan"),
        "b": [np.float64(np.inf), np.int64(3), np.bool_(True)],
        "c": np.array([1.0, np.nan]),
        "d": {"e": -np.inf},
        "f": Path("x"),
    }
    assert export.jsonable(data) == {
        "a": None,
        "b": [None, 3, True],
        "c": [1.0, None],
        "d": {"e": None},
        "f": "x",
    }
    json.dumps(export.jsonable(data), allow_nan=False)


def test_bulky_metadata_is_left_out(result: SimulationResult) -> None:
    bulky = SimulationResult(
        result.signals,
        result.events,
        result.audit,
        {**result.metadata, "big_m": np.zeros(export.MAX_METADATA_ITEMS + 1)},
    )
    light = export.light_metadata(bulky)
    assert "big_m" not in light
    assert light["tower_positions_m"] == pytest.approx(result.metadata["tower_positions_m"])


def test_recorded_resistor_power_integrates_to_the_audit(result: SimulationResult) -> None:
    """Invariant: step-mean power × step, summed, is the audit's resistor energy."""
    energy = cumulative_energy_wh(result, "power_brake_resistor_w")
    assert energy[0] == 0.0
    assert np.all(np.diff(energy) >= -1e-12)
    assert energy[-1] == pytest.approx(
        result.summary()["energy_dissipated_brake_resistor_wh"], rel=1e-9
    )
    assert energy[-1] > 0.1  # the paper strategy does use the resistor on this section


# ---------------------------------------------------------------- comparison report


def test_compare_report(result: SimulationResult, tmp_path: Path) -> None:
    servo = simulate(load_mission(MISSION), "servo", step_s=STEP_S)
    written = report.write_compare_report({"servo": servo, "paper": result}, tmp_path)
    text = written["comparison.md"].read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(rows) == 3  # header + two strategies
    assert rows[1].startswith("| servo |") and rows[2].startswith("| paper |")
    assert all(line.count("|") == rows[0].count("|") for line in rows)
    doc = _strict_json(written["comparison.json"])
    assert isinstance(doc, dict)
    assert [r["strategy"] for r in doc["strategies"]] == ["servo", "paper"]
    assert doc["strategies"][1]["energy_to_battery_wh"] == pytest.approx(
        result.summary()["energy_to_battery_wh"]
    )


# ---------------------------------------------------------------- motor curves


def test_derating_hand_computed_and_normalised(motor) -> None:  # type: ignore[no-untyped-def]
    ambients = np.arange(-30.0, 141.0, 5.0)
    table = export.derating_table(motor, [1.0, 0.5], ambients)
    ref = table[table["housing_ambient_thermal_resistance_factor"] == 1.0]
    at25 = ref[ref["ambient_temperature_c"] == 25.0].iloc[0]
    # hand: P_0 = k_t·I_0·ω_N, I_N = √(((T_max − 25)/ΣR_th − P_0) / R(T_max))
    p0 = 0.0603 * 0.0686 * 733.04
    r_max = 1.13 * (1.0 + 0.0039 * (155.0 - 25.0))
    hand = math.sqrt(((155.0 - 25.0) / (1.93 + 4.65) - p0) / r_max)
    assert at25["rated_current_a"] == pytest.approx(hand, rel=1e-4)
    assert at25["k_a"] == pytest.approx(1.0, abs=1e-9)
    assert at25["k_m"] == pytest.approx(1.0, abs=1e-9)
    # the paper's eq. 9 at 25 °C, datasheet mounting, is the datasheet current by construction
    assert at25["paper_eq9_rated_current_a"] == pytest.approx(motor.nominal_current_a, rel=1e-12)
    for factor in (1.0, 0.5):
        rows = table[table["housing_ambient_thermal_resistance_factor"] == factor]
        k_a = rows["k_a"].to_numpy()
        positive = k_a > 0.0
        assert np.all(np.diff(k_a[positive]) < 0.0)
        assert np.all(np.diff(rows["k_m"].to_numpy()) <= 0.0)
    better = table[table["housing_ambient_thermal_resistance_factor"] == 0.5]["k_a"].to_numpy()
    assert np.all(better >= ref["k_a"].to_numpy())
    assert better[ambients == 25.0][0] > 1.0


def test_datasheet_residual_is_small(motor) -> None:  # type: ignore[no-untyped-def]
    residual = export.motor_datasheet_residual(motor)
    assert abs(residual.relative_residual) < 0.03
    # copper alone (eq. 5 as printed) falls well short of T_max − 25 °C: P_0 is the gap
    assert residual.eq5_right_k < residual.eq5_left_k


def test_heating_settles_on_the_steady_state(motor) -> None:  # type: ignore[no-untyped-def]
    ambient = 25.0
    net = motor_unit(motor).thermal
    runaway = net.runaway_current_a()
    currents = [0.5 * runaway, 1.1 * runaway]
    table = export.heating_table(motor, currents, ambient, 30_000.0, 20.0)
    p0 = motor.friction_torque_n_m * motor.nominal_speed_rad_per_s
    below = table[table["current_a"] == currents[0]]
    steady = thermal.steady_state(net, currents[0], ambient, p0)
    assert steady is not None
    assert below["winding_temperature_c"].iloc[0] == ambient
    assert np.all(np.diff(below["winding_temperature_c"].to_numpy()) >= -1e-9)
    assert abs(below["winding_temperature_c"].iloc[-1] - steady[0]) < 0.5
    assert abs(below["housing_temperature_c"].iloc[-1] - steady[1]) < 0.5
    assert not below["runaway"].any()
    above = table[table["current_a"] == currents[1]]
    assert above["runaway"].all()
    assert above["steady_winding_temperature_c"].isna().all()
    # no steady state: it rises without bound, and the curve ends where it reaches T_max
    assert above["winding_temperature_c"].iloc[-1] == pytest.approx(motor.max_winding_temperature_c)
    assert above["time_s"].iloc[-1] < 30_000.0
    assert np.all(np.diff(above["winding_temperature_c"].to_numpy()) > 0.0)


def test_bad_curve_arguments_are_refused(motor) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="mounting factor"):
        export.derating_table(motor, [0.0], [25.0])
    with pytest.raises(ValueError, match="duration_s"):
        export.heating_table(motor, [1.0], 25.0, 0.0, 1.0)
