"""Shortest grid paths: valid, honest failures, near the exact optimum on the shared problems."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agents import shortest
from agents.shortest import cell_route, shortest_path
from common.geometry import path_length
from common.grid import GridGeometry
from common.occupancy import BlockedGrid, blocked_from_circles

PROBLEMS = Path(__file__).resolve().parents[2] / "data" / "planning" / "forest_problems.json"


def problems(kind: str) -> list[dict]:
    return [p for p in json.loads(PROBLEMS.read_text())["problems"] if p["name"] == kind]


def problem_grid(p: dict) -> BlockedGrid:
    """The problem's grid in its own frame (S2 trees and points are given in the window's)."""
    geometry = GridGeometry(p["width_m"], p["height_m"], p["grid_resolution_m"])
    return blocked_from_circles(geometry, np.asarray(p["trees"], float), p["inflation_m"])


def assert_valid(grid: BlockedGrid, path, start, goal) -> None:
    assert path[0] == tuple(start) and path[-1] == tuple(goal)
    assert all(grid.segment_free(*a, *b) for a, b in zip(path, path[1:]))


def ratios(kind: str, seeds=None) -> dict[int, float]:
    out = {}
    for p in problems(kind):
        if seeds is not None and p["seed"] not in seeds:
            continue
        grid, start, goal = problem_grid(p), tuple(p["start_m"]), tuple(p["goal_m"])
        path = shortest_path(grid, start, goal)
        assert path is not None, (kind, p["seed"])
        assert_valid(grid, path, start, goal)
        out[p["seed"]] = path_length(path) / p["optimal_length_m"]
    print(f"{kind}: L/L* median {np.median(list(out.values())):.4f} "
          f"max {max(out.values()):.4f}")
    return out


def grid_optimum(grid: BlockedGrid, start, goal) -> float:
    """The exact shortest length [m] through the grid's free cells: a visibility graph
    (``segment_free``) over start, goal and the blocked cells' convex corners, each nudged
    1e-6 m into the free cell diagonally opposite. Quadratic: small grids only."""
    blocked = np.ones((grid.ny + 2, grid.nx + 2), bool)
    blocked[1:-1, 1:-1] = np.frombuffer(grid.flags, np.uint8).reshape(grid.ny, grid.nx) == 1
    quads = np.stack([blocked[:-1, :-1], blocked[:-1, 1:], blocked[1:, :-1], blocked[1:, 1:]])
    rows, cols = np.nonzero(quads.sum(axis=0) == 1)  # vertex (col * res, row * res)
    which = np.argmax(quads[:, rows, cols], axis=0)  # 0: below-left blocked, ... 3: above-right
    sx = np.where(which % 2 == 0, 1e-6, -1e-6)
    sy = np.where(which < 2, 1e-6, -1e-6)
    points = [tuple(start), tuple(goal),
              *zip((cols * grid.res + sx).tolist(), (rows * grid.res + sy).tolist())]
    edges = [(i, j, math.dist(a, b)) for i, a in enumerate(points)
             for j, b in enumerate(points[i + 1:], i + 1) if grid.segment_free(*a, *b)]
    i, j, d = zip(*edges)
    graph = coo_matrix((d, (i, j)), shape=(len(points),) * 2).tocsr()
    return float(dijkstra(graph, directed=False, indices=0)[1])


def test_s1_paths_are_within_2_percent_of_the_exact_optimum() -> None:
    found = ratios("S1")
    assert len(found) == 10
    assert max(found.values()) <= 1.02, found


def test_s2_paths_are_the_grids_shortest_and_within_2_percent_where_the_grid_allows() -> None:
    """The grid's conservative margin (up to ~0.14 m per disc at 0.1 m cells) closes corridors
    narrower than that: there even the grid's exact shortest path exceeds 1.02 L*. Everywhere
    the path is within 0.1 % of that grid optimum, and within 2 % of L* where the grid allows."""
    found = ratios("S2")
    closed = {}
    for p in problems("S2"):
        grid = problem_grid(p)
        best = grid_optimum(grid, p["start_m"], p["goal_m"]) / p["optimal_length_m"]
        assert found[p["seed"]] <= best * 1.001, (p["seed"], found[p["seed"]], best)
        if best > 1.02:
            closed[p["seed"]] = best
        else:
            assert found[p["seed"]] <= 1.02, (p["seed"], found[p["seed"]])
    print(f"S2 where the grid closes the optimal corridor: {closed}")
    # their optimal corridors are 0.12 m and 0.10 m wide, the grid closes any below ~0.14 m
    assert set(closed) == {0, 5}, closed


def test_closed_s2_corridors_open_on_a_finer_grid() -> None:
    for p in problems("S2"):
        if p["seed"] not in (0, 5):
            continue
        geometry = GridGeometry(p["width_m"], p["height_m"], 0.025)
        grid = blocked_from_circles(geometry, np.asarray(p["trees"], float), p["inflation_m"])
        path = shortest_path(grid, tuple(p["start_m"]), tuple(p["goal_m"]))
        assert path is not None
        assert_valid(grid, path, p["start_m"], p["goal_m"])
        assert path_length(path) <= 1.02 * p["optimal_length_m"]


def test_some_s3_paths_are_within_2_percent_of_the_exact_optimum() -> None:
    found = ratios("S3", seeds={0, 1, 2})
    assert len(found) == 3
    assert max(found.values()) <= 1.02, found


def random_discs(seed: int, side: float, count: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0, side, (count, 2)), rng.uniform(0.1, 0.6, count)])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(0, 60))
def test_paths_are_valid_and_found_exactly_when_the_free_cells_connect(seed: int,
                                                                       count: int) -> None:
    side = 10.0
    grid = blocked_from_circles(GridGeometry(side, side, 0.1), random_discs(seed, side, count),
                                0.25)
    rng = np.random.default_rng(seed + 1)
    start, goal = (tuple(rng.uniform(0.0, side, 2).tolist()) for _ in range(2))
    path = shortest_path(grid, start, goal)
    if grid.blocked(*start) or grid.blocked(*goal):
        assert path is None
        return
    free = np.frombuffer(grid.flags, np.uint8).reshape(grid.ny, grid.nx) == 0
    labels, _ = ndimage.label(free)  # 4-connected, as the 16-connected steps need
    same = labels[int(start[1] / 0.1), int(start[0] / 0.1)] == \
        labels[int(goal[1] / 0.1), int(goal[0] / 0.1)]
    assert (path is not None) == same
    if path is not None:
        assert_valid(grid, path, start, goal)
        assert path_length(path) >= math.dist(start, goal) - 1e-9
        assert shortest_path(grid, start, goal) == path  # deterministic


def wall_with_a_far_gap() -> BlockedGrid:
    """A line of trunks along x = 10 from y = 0 up to y = 17, the gap above it."""
    ys = np.arange(0.0, 17.0, 0.4)
    trunks = np.column_stack([np.full(len(ys), 10.0), ys, np.full(len(ys), 0.3)])
    return blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), trunks, 0.25)


def test_a_long_detour_beyond_the_first_windows_is_still_the_shortest(monkeypatch) -> None:
    grid, start, goal = wall_with_a_far_gap(), (8.0, 2.0), (12.0, 2.0)
    path = shortest_path(grid, start, goal)
    assert path is not None
    assert_valid(grid, path, start, goal)
    assert max(y for _, y in path) > 17.0
    assert cell_route(grid, start, goal, 1.5 * math.dist(start, goal) + 5.0) is None
    monkeypatch.setattr(shortest, "WINDOWS", ())
    assert shortest_path(grid, start, goal) == path


@pytest.mark.parametrize("seed", [3, 4, 6, 7, 9, 10, 14, 15])
def test_the_search_windows_do_not_change_the_cell_path_length(seed: int) -> None:
    """Forests (chosen) whose ends are free, with no straight line between them and a cell
    route within the first, tight window: the window's route is as short as the whole grid's."""
    grid = blocked_from_circles(GridGeometry(12.0, 12.0, 0.1), random_discs(seed, 12.0, 40),
                                0.25)
    start, goal = (1.0, 1.0), (11.0, 10.0)
    assert not grid.blocked(*start) and not grid.blocked(*goal)
    assert not grid.segment_free(*start, *goal)
    whole = cell_route(grid, start, goal, math.inf)
    window = cell_route(grid, start, goal, 1.05 * math.dist(start, goal) + 1.0)
    assert whole is not None and window is not None
    assert path_length(window) == pytest.approx(path_length(whole), abs=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 3, 4])
def test_a_windowed_grid_keeps_the_path_inside_its_box(seed: int) -> None:
    """Forests (chosen) where both ends are free and no straight line joins them."""
    grid = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), random_discs(seed, 20.0, 80),
                                0.25)
    box = (4.07, 3.97, 15.06, 14.94)  # not on cell edges
    local = grid.window(*box)
    start, goal = (4.08, 3.98), (15.055, 14.935)  # their cells' centres lie outside the box
    assert not local.blocked(*start) and not local.blocked(*goal)
    assert not local.segment_free(*start, *goal)
    path = shortest_path(local, start, goal)
    assert path is not None
    assert_valid(local, path, start, goal)
    assert all(box[0] <= x < box[2] and box[1] <= y < box[3] for x, y in path)


def test_a_free_straight_line_is_the_path() -> None:
    grid = blocked_from_circles(GridGeometry(10.0, 10.0, 0.1), np.array([[5.0, 8.0, 0.3]]), 0.25)
    assert shortest_path(grid, (1.0, 1.0), (9.0, 2.0)) == [(1.0, 1.0), (9.0, 2.0)]
    assert shortest_path(grid, (1.0, 1.0), (1.0, 1.0)) == [(1.0, 1.0), (1.0, 1.0)]


def test_a_single_trunk_in_the_way_is_passed_close_to_its_exact_tangents() -> None:
    grid = blocked_from_circles(GridGeometry(10.0, 10.0, 0.1), np.array([[5.0, 5.0, 0.5]]), 0.25)
    start, goal = (1.0, 5.0), (9.0, 5.0)
    path = shortest_path(grid, start, goal)
    assert_valid(grid, path, start, goal)
    r, d = 0.75, 4.0  # inflated radius; distance from each end to the centre
    tangent = math.sqrt(d * d - r * r)
    exact = 2 * tangent + r * (math.pi - 2 * math.acos(r / d))
    assert exact <= path_length(path) <= 1.01 * exact


def test_an_enclosed_goal_gives_none() -> None:
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.column_stack([10 + 2.0 * np.cos(angles), 10 + 2.0 * np.sin(angles),
                            np.full(24, 0.3)])
    grid = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), ring, 0.25)
    assert not grid.blocked(10.0, 10.0)
    assert shortest_path(grid, (1.0, 1.0), (10.0, 10.0)) is None
    assert shortest_path(grid, (10.0, 10.0), (1.0, 1.0)) is None
    inside = shortest_path(grid, (10.0, 10.0), (10.5, 9.0))
    assert inside is not None and all(math.dist(q, (10, 10)) < 2.0 for q in inside)


def test_a_blocked_or_outside_end_gives_none() -> None:
    grid = blocked_from_circles(GridGeometry(10.0, 10.0, 0.1), np.array([[5.0, 5.0, 0.5]]), 0.25)
    assert shortest_path(grid, (1.0, 1.0), (5.0, 5.0)) is None
    assert shortest_path(grid, (5.0, 5.0), (1.0, 1.0)) is None
    assert shortest_path(grid, (1.0, 1.0), (10.5, 5.0)) is None
    assert shortest_path(grid, (-0.1, 1.0), (9.0, 9.0)) is None
