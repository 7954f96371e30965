"""RRT* on inflated grids: valid paths, honest failures, the shared benchmark problems."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents import tree as tree_index
from agents.legs import plan_legs
from agents.planning import plan
from agents.tree import Tree
from common.config import ForestConfig, load_config
from common.grid import Cell, GridGeometry
from common.occupancy import blocked_from_circles, blocked_grids, nearest_free
from world.forest import generate_forest

PARAMS = load_config().planning
PROBLEMS = Path(__file__).resolve().parents[2] / "data" / "planning" / "forest_problems.json"


points = st.lists(st.tuples(st.floats(-5.0, 35.0), st.floats(-5.0, 35.0)), min_size=1,
                  max_size=120)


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


SMALL_INDEX = {"KD_START": 8, "KD_REBUILD": 4, "KD_TAIL": 4, "TAIL_SCAN": 3, "NEAR_SCAN": 5,
               "NEAR_BUCKETS": 4}  # the index's thresholds at sizes a test can afford


@pytest.mark.parametrize("small", [False, True])
@settings(max_examples=40, deadline=None)
@given(nodes=points, later=points, queries=points, cell=st.sampled_from([0.5, 3.0, 20.0]),
       radius=st.floats(0.0, 12.0))
def test_the_tree_index_agrees_with_brute_force(small: bool, nodes, later, queries, cell: float,
                                                 radius: float) -> None:
    """Near sets, single and batched nearest nodes as a scan of all nodes gives them, through
    every path of the index (buckets, scans, the KD-tree with nodes added since)."""
    with mock.patch.multiple(tree_index, **SMALL_INDEX) if small else contextlib.nullcontext():
        _check_index(nodes, later, queries, cell, radius)


def _check_index(nodes, later, queries, cell: float, radius: float) -> None:
    tree = Tree(cell_m=cell)
    for i, (x, y) in enumerate(nodes):
        tree.add(x, y, i - 1, 0.0)
    qx, qy = [q[0] for q in queries], [q[1] for q in queries]
    n0, dists, ids = tree.nearest_many(qx, qy)
    for x, y in later:
        tree.add(x, y, 0, 0.0)
    everything = np.array(list(zip(tree.xs, tree.ys)))
    for k, (x, y) in enumerate(queries):
        d = np.hypot(everything[:, 0] - x, everything[:, 1] - y)
        within = {int(m) for m in np.flatnonzero(d <= radius)}
        found = tree.near_with_distances(x, y, radius)
        assert {m for m, _ in found} ^ within <= {int(m) for m in np.flatnonzero(
            np.abs(d - radius) < 1e-9)}  # (rounding at the rim aside)
        assert all(math.isclose(dm, d[m], abs_tol=1e-9) for m, dm in found)
        assert math.isclose(d[tree.nearest(x, y)], d.min(), abs_tol=1e-12)
        m = tree.nearest_after(x, y, n0, ids[k], dists[k])
        assert math.isclose(d[m], d.min(), abs_tol=1e-12)


def legs_to(grid, check, start, goal):
    """``plan_legs`` from ``start`` to the one ``goal`` with a 0.35 m pass radius, run to its
    end: the legs it planned."""
    job = plan_legs(grid, check, start, [goal], 0, PARAMS, np.random.default_rng(0),
                    clock_of([0.0]), 0.35, False, mock.Mock(plans=[], planning_ms=[]))
    while True:
        try:
            next(job)
        except StopIteration as done:
            return done.value


def _half_seen_trunk(centre: tuple[float, float], radius: float) -> np.ndarray:
    """Map states of a 10 m x 10 m area at 0.1 m where only the west third of a trunk's skin
    is mapped (what a drone sees of it from the west)."""
    geometry = GridGeometry(10.0, 10.0, 0.1)
    states = np.zeros(geometry.shape, np.uint8)
    for a in np.linspace(2 * math.pi / 3, 4 * math.pi / 3, 40):
        x, y = centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a)
        states[int(y / 0.1), int(x / 0.1)] = Cell.OCCUPIED
    return states


def test_a_goal_keeps_the_hidden_margin_from_what_is_mapped_where_there_is_room() -> None:
    geometry = GridGeometry(10.0, 10.0, 0.1)
    centre, radius = (5.0, 5.0), 0.3
    _check, grid = blocked_grids(geometry, _half_seen_trunk(centre, radius), (0.25, 0.35))
    goal = (5.38, 5.0)  # free on the map, 0.08 m from the trunk's unseen east skin
    assert not grid.blocked(*goal) and grid.room(*goal) < PARAMS.hidden_m
    assert nearest_free(grid, *goal, 1.5) == goal
    moved = nearest_free(grid, *goal, 1.5, PARAMS.hidden_m)
    assert moved is not None and grid.room(*moved) >= PARAMS.hidden_m - 1e-9
    assert math.dist(moved, centre) - radius >= 0.15  # the least clearance a drone may have
    assert nearest_free(grid, *goal, 0.05, PARAMS.hidden_m) is None  # no such room so near
    legs = legs_to(grid, _check, (1.0, 5.0), goal)
    end = legs.path[legs.marks[0].row]  # where the leg to the goal ends
    assert grid.room(*end) >= PARAMS.hidden_m - 1e-9 and not legs.marks[0].reason
    assert math.dist(end, centre) - radius >= 0.15


def _seen_from(views: list[tuple[float, float]], centre: tuple[float, float], radius: float,
               geometry: GridGeometry, beams: int = 180, reach: float = 8.0) -> np.ndarray:
    """Map states of one trunk as a lidar of ``beams`` beams maps it from ``views``: free cells
    along each beam up to half a cell before its hit, occupied at the hit."""
    states = np.zeros(geometry.shape, np.uint8)
    res = geometry.resolution_m
    for vx, vy in views:
        for a in np.arange(beams) * 2 * math.pi / beams:
            ux, uy = math.cos(a), math.sin(a)
            fx, fy = vx - centre[0], vy - centre[1]
            b = fx * ux + fy * uy
            disc = b * b - (fx * fx + fy * fy - radius * radius)
            t = -b - math.sqrt(disc) if disc >= 0 else math.inf
            t = t if t > 0 else math.inf  # the trunk behind the beam
            end = min(t, reach)
            s = np.arange(0.0, max(end - res / 2, 0.0), res / 2)
            x, y = vx + s * ux, vy + s * uy
            inside = (x >= 0) & (x < geometry.width_m) & (y >= 0) & (y < geometry.height_m)
            rows, cols = (y[inside] / res).astype(int), (x[inside] / res).astype(int)
            states[rows, cols] = np.where(states[rows, cols] == Cell.OCCUPIED, Cell.OCCUPIED,
                                          Cell.FREE)
            if t <= reach:
                states[int((vy + t * uy) / res), int((vx + t * ux) / res)] = Cell.OCCUPIED
    return states.reshape(-1)


def test_a_goal_inside_a_trunk_seen_from_one_side_is_moved_to_where_it_is_seen() -> None:
    """The default mission's seed 3 on the comb's tours: a cell's centre inside a 0.35 m trunk
    that scout d1 had seen from its south-east only; moved to the nearest free ground with the
    hidden margin, the goal sat 0.08 m from the trunk's unseen north side, and the scout came
    within 0.10 m of it. Out of the trunk's shadow, the goal keeps the inflation."""
    geometry = GridGeometry(10.0, 10.0, 0.1)
    centre, radius = (5.0, 5.0), 0.35
    views = [(6.0, y) for y in np.arange(2.0, 4.95, 0.25)]  # flying north past its east side
    check, grid = blocked_grids(geometry, _seen_from(views, centre, radius, geometry),
                                (PARAMS.inflation_m, PARAMS.inflation_m + PARAMS.slack_m))
    target = (5.2, 5.17)
    near = nearest_free(grid, *target, PARAMS.goal_shift_m, PARAMS.hidden_m)
    assert near is not None and math.dist(near, centre) - radius < 0.15  # the old placement
    legs = legs_to(grid, check, (6.0, 4.9), target)
    end = legs.path[legs.marks[0].row]
    assert not legs.marks[0].reason and math.dist(end, target) <= PARAMS.goal_shift_m
    assert math.dist(end, centre) - radius >= PARAMS.inflation_m
    assert exact_clearance(legs.path, np.array([[*centre, radius]])) >= 0.15
