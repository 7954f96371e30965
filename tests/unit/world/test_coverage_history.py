"""The coverage history: the seen area per drone and in all against sim time."""

from __future__ import annotations

import numpy as np
import pytest

from common.config import SensorConfig
from tests.unit.world.test_ground_coverage import two_drones_observed
from world.coverage import GroundCoverage
from world.forest import Forest

SENSORS = SensorConfig(detector_half_angle_deg=45.0, detector_range_m=8.0)


def coverage(ids=("d1", "d2"), trees=()) -> GroundCoverage:
    forest = Forest(20.0, 20.0, np.array(trees, float).reshape(-1, 3), np.zeros((0, 2)), 8.0)
    return GroundCoverage(forest, SENSORS, 0.25, ids)


def test_an_empty_history_has_empty_columns() -> None:
    h = coverage().history()
    assert sorted(h) == ["all", "d1", "d2", "t"]
    assert all(len(v) == 0 for v in h.values())


def test_the_history_records_each_drone_and_the_union_at_each_time() -> None:
    cov = coverage(trees=[(8.0, 5.0, 0.4)])
    cov.record(0.0)
    cov.update(0, (5.0, 5.0, 2.0))
    cov.record(1.0)
    cov.update(1, (6.0, 5.0, 2.0))  # overlaps d1's footprint
    cov.update(0, (12.0, 12.0, 2.0))
    cov.record(2.0)
    h = cov.history()
    assert np.array_equal(h["t"], [0.0, 1.0, 2.0])
    assert h["all"][0] == h["d1"][0] == h["d2"][0] == 0.0
    assert h["d2"][1] == 0.0 and h["d1"][1] == h["all"][1] > 0
    final = cov.results()
    assert h["all"][-1] == pytest.approx(final["seen_area_m2"])
    for d in ("d1", "d2"):
        assert h[d][-1] == pytest.approx(final["drones"][d]["seen_area_m2"])
        assert np.all(np.diff(h[d]) >= 0)  # seen ground stays seen
    # the union is at least each drone's and at most their sum (they overlap here)
    assert max(h["d1"][-1], h["d2"][-1]) <= h["all"][-1] < h["d1"][-1] + h["d2"][-1]


def test_a_record_at_the_same_time_replaces_the_last_and_time_runs_forward() -> None:
    cov = coverage()
    cov.record(1.0)
    cov.update(0, (5.0, 5.0, 2.0))
    cov.record(1.0)
    h = cov.history()
    assert len(h["t"]) == 1 and h["all"][0] > 0
    with pytest.raises(ValueError, match="forward"):
        cov.record(0.5)


def test_drone_ids_may_not_shadow_the_history_columns() -> None:
    with pytest.raises(ValueError, match="columns"):
        coverage(ids=("d1", "all"))


def test_save_history_writes_the_columns(tmp_path) -> None:
    cov = coverage()
    cov.update(1, (5.0, 5.0, 2.0))
    cov.record(0.5)
    cov.save_history(tmp_path / "coverage_history.npz")
    with np.load(tmp_path / "coverage_history.npz") as data:
        assert sorted(data.files) == ["all", "d1", "d2", "t"]
        assert data["t"].tolist() == [0.5] and data["d1"].tolist() == [0.0]
        assert data["d2"][0] == data["all"][0] > 0


def test_perception_records_once_per_sim_second_and_at_the_end(tmp_path) -> None:
    frames = 3 * 48 + 5  # a little over 3 s at 48 Hz
    perception, dt = two_drones_observed(frames)
    perception.save_arrays(tmp_path)
    with np.load(tmp_path / "coverage_history.npz") as data:
        h = {k: data[k] for k in data.files}
    assert sorted(h) == ["all", "d1", "d2", "t"]
    assert h["t"][:4] == pytest.approx([0.0, 1.0, 2.0, 3.0])
    assert h["t"][-1] == pytest.approx((frames - 1) * dt) and len(h["t"]) == 5
    final = perception.results()["ground_coverage"]
    assert h["all"][-1] == pytest.approx(final["seen_area_m2"])
    assert h["d1"][-1] == pytest.approx(final["drones"]["d1"]["seen_area_m2"])
    assert np.all(np.diff(h["d1"][:4]) > 0)  # d1 flies on and sees new ground every second
    assert np.all(np.diff(h["d2"][1:]) == 0)  # d2 hovers: after its first look, nothing new
