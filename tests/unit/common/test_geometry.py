"""Polyline length and the area check."""

from __future__ import annotations

import math

import pytest

from common.geometry import inside_area, path_length


def test_path_length_sums_the_segments_in_2d_and_3d() -> None:
    assert path_length([(0, 0), (3, 4), (3, 5)]) == pytest.approx(6.0)
    assert path_length([(0, 0, 0), (1, 2, 2)]) == pytest.approx(3.0)
    assert path_length([(1, 1)]) == 0.0 and path_length([]) == 0.0


@pytest.mark.parametrize(("points", "margin", "inside"), [
    ([(0, 0), (30, 30)], 0.0, True),
    ([(-0.1, 5)], 0.0, False),
    ([(-0.1, 5)], 0.5, True),
    ([(5, 30.6, 99.0)], 0.5, False),  # y is judged, z is not
    ([(5, 30.4, 99.0)], 0.5, True),
    ([(math.nan, 1)], 1.0, False),
    ([], 0.0, True),
])
def test_inside_area_judges_x_and_y_with_the_margin(points, margin, inside) -> None:
    assert inside_area(points, 30.0, 30.0, margin) is inside
