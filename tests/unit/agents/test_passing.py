"""Straightening a path through goals that need only be passed near."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.passing import foot, straighten_through
from common.grid import GridGeometry
from common.occupancy import blocked_from_circles

GEOMETRY = GridGeometry(20.0, 20.0, 0.1)
EMPTY = blocked_from_circles(GEOMETRY, np.zeros((0, 3)), 0.25)


def test_bends_at_goals_near_a_free_straight_line_go() -> None:
    path = [(1.0, 1.0), (4.0, 1.3), (7.0, 0.8), (10.0, 1.0)]
    goals = {1: ((4.0, 1.3), 0.5), 2: ((7.0, 0.8), 0.5)}
    straight, rows = straighten_through(EMPTY, path, goals)
    assert straight[0] == path[0] and straight[-1] == path[-1]
    assert rows[1] < rows[2] and len(straight) == 4  # the goals' feet on one straight line
    for r in (1, 2):
        p = straight[rows[r]]
        assert math.dist(p, goals[r][0]) <= 0.5
        assert math.dist(p, foot(straight[0], straight[-1], p)[1]) < 1e-9  # on the line


def test_a_goal_too_far_from_the_line_keeps_its_bend() -> None:
    path = [(1.0, 1.0), (4.0, 3.0), (7.0, 1.0)]
    straight, rows = straighten_through(EMPTY, path, {1: ((4.0, 3.0), 0.5)})
    assert straight == path and rows == {1: 1}


def test_a_pinned_vertex_and_obstacles_are_respected() -> None:
    trunk = blocked_from_circles(GEOMETRY, np.array([[5.0, 1.0, 0.3]]), 0.25)
    path = [(1.0, 1.0), (5.0, 2.2), (9.0, 1.0)]
    straight, _ = straighten_through(trunk, path, {})
    assert straight == path  # the straight line runs through the trunk
    pinned = [(1.0, 1.0), (4.0, 1.1), (7.0, 1.0)]
    assert straighten_through(EMPTY, pinned, {1: ((4.0, 1.1), 0.0)})[0] == pinned


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(1.0, 19.0), st.floats(1.0, 19.0)), min_size=3,
                max_size=10), st.floats(0.0, 1.0), st.integers(0, 2**16))
def test_every_goal_is_passed_near_enough_in_order_on_free_ground(points, radius, seed) -> None:
    rng = np.random.default_rng(seed)
    trunks = np.column_stack([rng.uniform(0, 20, (8, 2)), rng.uniform(0.1, 0.4, 8)])
    grid = blocked_from_circles(GEOMETRY, trunks, 0.25)
    goals = {r: (points[r], radius) for r in range(1, len(points) - 1) if rng.random() < 0.7}
    straight, rows = straighten_through(grid, points, goals)
    assert straight[0] == points[0] and straight[-1] == points[-1]
    assert sorted(rows) == sorted(goals) and list(rows.values()) == sorted(rows.values())
    for r, (goal, near) in goals.items():
        assert math.dist(straight[rows[r]], goal) <= near + 1e-9
    originals = set(zip(points, points[1:]))
    for a, b in zip(straight, straight[1:]):  # new segments (pieces of free ones) are free
        assert (a, b) in originals or grid.segment_free(*a, *b)
