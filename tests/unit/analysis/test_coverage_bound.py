"""The coverage time's lower bound: the swarm's sweep rate, with the transit to far ground."""

from __future__ import annotations

import numpy as np
import pytest

from scripts.analysis.evaluation import coverage_lower_bound

RES = 0.1  # [m] between ground points
W, V = 3.0, 2.0  # swath [m], cruise speed [m/s]


def strip(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """Ground points (k, 2) [m] of the box [x0, x1) x [y0, y1), RES apart."""
    xs, ys = np.meshgrid(np.arange(x0, x1, RES) + RES / 2, np.arange(y0, y1, RES) + RES / 2)
    return np.column_stack([xs.ravel(), ys.ravel()])


def test_near_ground_takes_the_sweep_rate_alone() -> None:
    points = strip(0, 9, 0, 9)  # 81 m² around three scouts at its centre
    bound = coverage_lower_bound(points, RES**2, np.full((3, 2), 4.5), W, V)
    assert bound == pytest.approx(81 / (3 * W * V), rel=1e-3)


def test_far_ground_adds_the_flight_out_to_it() -> None:
    """One scout, a swath-wide strip from 40 m to 70 m away along x: flying out to 40 m - W/2
    and sweeping it once, which no scout can beat and this one can do."""
    points = strip(40, 70, -W / 2, W / 2)
    bound = coverage_lower_bound(points, RES**2, np.zeros((1, 2)), W, V)
    flown = (40 - W / 2 + 30) / V
    assert bound == pytest.approx(flown, rel=2e-3)
    assert bound > points.shape[0] * RES**2 / (W * V)  # the sweep rate alone: 15 s


def test_more_scouts_or_a_nearer_launch_lower_the_bound() -> None:
    points = strip(0, 60, 0, 60)
    one = coverage_lower_bound(points, RES**2, np.array([[1.0, 1.0]]), W, V)
    ten = coverage_lower_bound(points, RES**2, np.tile([1.0, 1.0], (10, 1)), W, V)
    spread = coverage_lower_bound(points, RES**2, np.array([[1.0, 1.0], [59.0, 59.0]] * 5), W, V)
    assert one > ten > spread >= 3600 / (10 * W * V)
    assert coverage_lower_bound(np.zeros((0, 2)), RES**2, np.zeros((1, 2)), W, V) == 0.0
