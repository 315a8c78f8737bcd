"""The observer says when the robot is not the model (issue 22 item 4): ``model_mismatch`` from
a batch-means t-test on the flange innovations (:mod:`linewalk.control.estimation.mismatch`)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import with_plant_motors

from linewalk.control.estimation.mismatch import InnovationMismatchTest, batch_means_t
from linewalk.core.mission import Mission
from linewalk.core.params.estimation import MismatchSettings
from linewalk.core.vocabulary import RUN_EVENT_KINDS, EventKind
from linewalk.running.sim.simulator import simulate

THERMAL = ("R_th1", "R_th2", "C_w", "C_s")


def _fed(test: InnovationMismatchTest, z: np.ndarray, motor: str = "front") -> None:
    for i, value in enumerate(z):
        test.observe(motor, float(i), 0.0, float(value), 1.0)


def test_white_innovations_raise_nothing_and_a_bias_raises_once() -> None:
    rng = np.random.default_rng(3)
    quiet = InnovationMismatchTest()
    _fed(quiet, rng.normal(0.0, 1.0, 4 * 3600))
    assert quiet.pop_events() == []
    biased = InnovationMismatchTest()
    _fed(biased, rng.normal(0.0, 1.0, 4 * 3600) + 0.2, "rear")
    events = biased.pop_events()
    assert [e.kind for e in events] == [EventKind.MODEL_MISMATCH]  # once, latched
    assert events[0].data["motor"] == "rear" and "rear motor" in events[0].detail
    assert "warmer" in events[0].detail
    # not before the window (20 batches of 120 s) is full
    settings = MismatchSettings()
    assert events[0].time_s >= settings.batches * settings.batch_s


def test_batch_means_t_and_settings() -> None:
    assert batch_means_t([1.0, 1.0, 1.0]) == 0.0  # no spread: no verdict
    assert batch_means_t([0.1, 0.3, 0.1, 0.3]) == pytest.approx(0.2 / np.sqrt(0.02 / 4))
    with pytest.raises(ValueError, match=r"MismatchSettings\.batches = 2"):
        MismatchSettings(batches=2)
    with pytest.raises(ValueError, match=r"MismatchSettings\.t_threshold = -1"):
        MismatchSettings(t_threshold=-1.0)
    assert EventKind.MODEL_MISMATCH in RUN_EVENT_KINDS


def _mismatch_motors(mission: Mission) -> list[str]:
    result = simulate(mission, "paper", ambient_c=25.0, estimator="observer")
    # each motor once: the innovation test names the motor, the learning also each parameter
    return sorted({e.data["motor"] for e in result.events_of(EventKind.MODEL_MISMATCH)})


def test_raised_on_a_robot_20_percent_off_in_opposite_directions(
    reference_mission: Mission,
) -> None:
    hot, cold = dict.fromkeys(THERMAL, 1.2), dict.fromkeys(THERMAL, 0.8)
    assert _mismatch_motors(with_plant_motors(reference_mission, hot, cold)) == ["front", "rear"]


@pytest.mark.slow
def test_not_raised_on_the_datasheet_robot_nor_inside_2_percent(
    reference_mission: Mission,
) -> None:
    assert _mismatch_motors(reference_mission) == []
    rng = np.random.default_rng(22)
    keys = (*THERMAL, "I_0", "R_25")
    for _ in range(3):
        front = {k: float(rng.uniform(0.98, 1.02)) for k in keys}
        rear = {k: float(rng.uniform(0.98, 1.02)) for k in keys}
        assert _mismatch_motors(with_plant_motors(reference_mission, front, rear)) == [], (
            front,
            rear,
        )
