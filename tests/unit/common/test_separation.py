"""The separation rule's value between drones, and its record over a mission."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.separation import SeparationRecord, separation_values

coordinate = st.floats(-50.0, 50.0, allow_nan=False)
height = st.floats(0.31, 10.0, allow_nan=False)


def test_the_value_is_one_on_the_ellipsoid_s_surface() -> None:
    values = separation_values(np.array([[0.0, 0.0, 2.0], [0.5, 0.0, 2.0], [0.0, 0.0, 2.4],
                                         [0.3, 0.4, 2.0]]))
    assert values[0, 1] == pytest.approx(1.0) and values[0, 2] == pytest.approx(1.0)
    assert values[0, 3] == pytest.approx(1.0)  # 0.5 m sideways, in any direction
    assert values[1, 2] == pytest.approx(0.25 / 0.25 + 0.16 / 0.16)


def test_drones_on_the_ground_and_a_drone_with_itself_are_spared() -> None:
    values = separation_values(np.array([[0.0, 0.0, 0.05], [0.1, 0.0, 2.0], [0.0, 0.1, 0.29]]))
    assert np.all(np.isinf(values))


@given(st.lists(st.tuples(coordinate, coordinate, height), min_size=2, max_size=6))
def test_the_value_is_symmetric_and_never_below_the_horizontal_term(points) -> None:
    p = np.array(points)
    values = separation_values(p)
    assert np.array_equal(values, values.T)
    horizontal = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    off = ~np.eye(len(p), dtype=bool)
    assert np.all(values[off] >= horizontal[off] ** 2 / 0.25 - 1e-9)


def test_the_record_keeps_the_lowest_value_its_pair_and_time_and_counts_ticks_below_1() -> None:
    record = SeparationRecord(("d1", "d2", "r1"))
    record.observe(1.0, np.array([[0.0, 0.0, 2.0], [3.0, 0.0, 2.0], [0.0, 0.0, 0.0]]))
    record.observe(2.0, np.array([[0.0, 0.0, 2.0], [0.2, 0.0, 2.0], [0.0, 0.1, 0.0]]))
    record.observe(3.0, np.array([[0.0, 0.0, 2.0], [0.3, 0.0, 2.0], [0.0, 0.1, 2.5]]))
    out = record.results()
    assert out["minimum"] == pytest.approx(0.16) and out["pair"] == ["d1", "d2"]
    assert out["sim_time_s"] == 2.0 and out["violations"] == 2 and out["ticks"] == 3


def test_a_record_of_one_drone_or_none_airborne_has_no_minimum() -> None:
    record = SeparationRecord(("d1",))
    record.observe(1.0, np.array([[0.0, 0.0, 2.0]]))
    assert record.results()["minimum"] is None and record.results()["violations"] == 0
