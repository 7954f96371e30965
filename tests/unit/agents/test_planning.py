"""RRT* on inflated grids: valid paths, honest failures, the shared benchmark problems."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.occupancy import blocked_from_circles, nearest_free
from agents.planning import plan
from common.config import ForestConfig, load_config
from common.grid import GridGeometry
from world.forest import generate_forest

PARAMS = load_config().planning
PROBLEMS = Path(__file__).resolve().parents[4] / "shared" / "benchmarks" / "planning" / \
    "forest_problems.json"


def clock_of(ticks: list[float]):
    """A deterministic clock: each call advances 1 ms."""
    def clock() -> float:
        ticks[0] += 1e-3
        return ticks[0]
    return clock


def exact_clearance(path, trees) -> float:
    """The smallest distance [m] of any path point (sampled every cm) to a trunk's skin."""
    worst = math.inf
    for a, b in zip(path, path[1:]):
        pts = np.linspace(a, b, max(2, int(math.dist(a, b) / 0.01) + 1))
        d = np.hypot(pts[:, None, 0] - trees[:, 0], pts[:, None, 1] - trees[:, 1]) - trees[:, 2]
        worst = min(worst, float(d.min()))
    return worst


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), side=st.sampled_from([10.0, 15.0, 20.0]))
def test_every_path_is_valid_in_bounds_and_clear_of_inflated_trunks(seed: int, side: float) -> None:
    cfg = ForestConfig(width_m=side, height_m=side, trees=int(side * side * 0.2),
                       launch_clearance_m=1.5, persons=0)
    forest = generate_forest(cfg, (1.0, 1.0), np.random.default_rng(seed))
    grid = blocked_from_circles(GridGeometry(side, side, 0.1), forest.trees, 0.25)
    goal = nearest_free(grid, side - 1.0, side - 1.0, 1.5)
    if goal is None:
        return
    result = plan(grid, (1.0, 1.0), goal, np.random.default_rng(seed), PARAMS, clock_of([0.0]))
    assert result is not None
    path = result.path
    assert path[0] == (1.0, 1.0) and path[-1] == goal
    assert all(0 <= x <= side and 0 <= y <= side for x, y in path)
    assert all(grid.segment_free(*a, *b) for a, b in zip(path, path[1:]))
    assert exact_clearance(path, forest.trees) >= 0.25
    assert result.length >= math.dist(path[0], path[-1]) - 1e-9


def test_a_goal_walled_off_by_trunks_gives_none_within_the_budget() -> None:
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.column_stack([10 + 2.0 * np.cos(angles), 10 + 2.0 * np.sin(angles),
                            np.full(24, 0.3)])
    grid = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), ring, 0.25)
    params = dataclasses.replace(PARAMS, max_iterations=3000)
    assert plan(grid, (1.0, 1.0), (10.0, 10.0), np.random.default_rng(0), params,
                clock_of([0.0])) is None


def test_a_blocked_start_or_goal_gives_none_at_once() -> None:
    grid = blocked_from_circles(GridGeometry(10.0, 10.0, 0.1), np.array([[5.0, 5.0, 0.5]]), 0.25)
    assert plan(grid, (5.0, 5.0), (1.0, 1.0), np.random.default_rng(0), PARAMS,
                clock_of([0.0])) is None
    assert nearest_free(grid, 5.0, 5.0, 0.5) is None
    free = nearest_free(grid, 5.0, 5.0, 1.5)
    assert free is not None and not grid.blocked(*free)


@pytest.mark.skipif(not PROBLEMS.exists(), reason="shared benchmark problems not present")
def test_the_shared_forest_problems_are_solved_validly_against_the_exact_circles() -> None:
    problems = json.loads(PROBLEMS.read_text())["problems"]
    for p in problems:
        geometry = GridGeometry(p["width_m"], p["height_m"], p["grid_resolution_m"])
        trees = np.asarray(p["trees"], float)
        grid = blocked_from_circles(geometry, trees, p["inflation_m"])
        result = plan(grid, tuple(p["start_m"]), tuple(p["goal_m"]), np.random.default_rng(1),
                      PARAMS, clock_of([0.0]))
        assert result is not None, p["name"]
        assert math.dist(result.path[0], p["start_m"]) < 1e-9
        assert math.dist(result.path[-1], p["goal_m"]) < 1e-9
        assert exact_clearance(result.path, trees) >= p["inflation_m"] - 1e-9, p["name"]
        assert result.length >= p["optimal_length_m"] - 1e-6
