"""Exact shortest paths through inflated trunks: the shared benchmark, closed forms, no-path
cases, walls, and paths that are collision-free and as long as their pieces."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from scripts.analysis import optimal
from scripts.analysis.optimal import OptimalPath, sample, separated, shortest_path

PROBLEMS = Path(__file__).resolve().parents[2] / "data" / "planning" / "forest_problems.json"
# The file stores trunks rounded to 0.1 mm, its optimum is from the unrounded ones: moving every
# x, y, r by up to 5e-5 m moves our optimum by up to 2e-6 (S1) and 8e-6 (S2) relative, and the
# file's values lie within that (measured largest gaps: S1 1.2e-6, S2 4.0e-6, S3 2.5e-7).
ROUNDING_REL = 1e-5
CHECK_STEP_M = 0.01


def problems(kind: str) -> list[dict]:
    return [p for p in json.loads(PROBLEMS.read_text())["problems"] if p["name"] == kind]


def solve(p: dict) -> OptimalPath | None:
    return shortest_path(np.asarray(p["trees"], float), tuple(p["start_m"]), tuple(p["goal_m"]),
                         p["inflation_m"], (0.0, 0.0, p["width_m"], p["height_m"]))


def clearance(points: np.ndarray, trees: np.ndarray, inflation: float) -> float:
    """The least distance [m] from the points to an inflated disc's surface (negative: inside)."""
    if len(trees) == 0:
        return math.inf
    gaps = [np.hypot(*(chunk[:, None] - trees[:, :2]).transpose(2, 0, 1)) - trees[:, 2]
            for chunk in np.array_split(points, max(1, len(points) // 2000))]
    return float(min(g.min() for g in gaps)) - inflation


def assert_valid(path: OptimalPath, trees: np.ndarray, inflation: float, start, goal,
                 bounds=None) -> None:
    """Ends right, clear of every inflated disc at 1 cm steps, inside the bounds, and as long as
    its pieces (arcs as 1 mm chords)."""
    assert math.dist(path.vertices[0], start) < 1e-12 and math.dist(path.vertices[-1], goal) < 1e-12
    assert len(path.arcs) == len(path.vertices) - 1
    points = sample(path, CHECK_STEP_M)
    assert clearance(points, np.asarray(trees, float).reshape(-1, 3), inflation) > -1e-7
    if bounds is not None:
        assert (points >= np.asarray(bounds[:2]) - 1e-9).all()
        assert (points <= np.asarray(bounds[2:]) + 1e-9).all()
    fine = sample(path, 0.001)
    assert np.hypot(*np.diff(fine, axis=0).T).sum() == pytest.approx(path.length_m, rel=1e-7)


def around(centre, radius: float, start, goal, side: int) -> float:
    """The tangent-arc-tangent length [m] from start to goal around one disc, on ``side`` (+1 ccw
    from start to goal about the centre, -1 cw)."""
    c = np.asarray(centre, float)
    ds, dg = math.dist(start, c), math.dist(goal, c)
    angle_s = math.atan2(start[1] - c[1], start[0] - c[0])
    angle_g = math.atan2(goal[1] - c[1], goal[0] - c[0])
    sweep = (side * (angle_g - angle_s)) % (2 * math.pi)
    wrapped = sweep - math.acos(radius / ds) - math.acos(radius / dg)
    return math.sqrt(ds ** 2 - radius ** 2) + math.sqrt(dg ** 2 - radius ** 2) + radius * wrapped


def ring(centre, radius: float, count: int, trunk: float, gap_at: float | None = None,
         gap_rad: float = 0.0) -> np.ndarray:
    """Trunks (x, y, r) on a circle, optionally leaving out those within ``gap_rad`` of angle
    ``gap_at`` [rad]."""
    angles = np.linspace(0, 2 * np.pi, count, endpoint=False)
    if gap_at is not None:
        angles = angles[np.abs((angles - gap_at + np.pi) % (2 * np.pi) - np.pi) > gap_rad]
    return np.column_stack([centre[0] + radius * np.cos(angles),
                            centre[1] + radius * np.sin(angles), np.full(len(angles), trunk)])


# --- the shared benchmark -----------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["S1", "S2"])
def test_the_benchmark_optimum_is_matched_and_the_path_is_valid(kind: str) -> None:
    cases = problems(kind)
    assert len(cases) == 10
    for p in cases:
        path = solve(p)
        assert path is not None, (kind, p["seed"])
        assert path.length_m == pytest.approx(p["optimal_length_m"], rel=ROUNDING_REL), p["seed"]
        assert_valid(path, np.asarray(p["trees"]), p["inflation_m"], p["start_m"], p["goal_m"],
                     (0.0, 0.0, p["width_m"], p["height_m"]))


@pytest.mark.parametrize("seed", range(10))
def test_the_large_benchmark_forests_are_solved_exactly(seed: int) -> None:
    """100 m x 100 m, 2,200 trunks: about a second each."""
    p = problems("S3")[seed]
    path = solve(p)
    assert path is not None
    assert path.length_m == pytest.approx(p["optimal_length_m"], rel=ROUNDING_REL)


# --- closed forms -------------------------------------------------------------------------------


def test_without_trees_or_with_a_clear_line_the_path_is_straight() -> None:
    path = shortest_path(np.zeros((0, 3)), (1.0, 2.0), (4.0, 6.0), 0.25, (0.0, 0.0, 10.0, 10.0))
    assert path == OptimalPath(5.0, [(1.0, 2.0), (4.0, 6.0)], [None])
    clear = shortest_path(np.array([[2.5, 4.0, 0.3]]), (1.0, 1.0), (9.0, 1.0), 0.25)
    assert clear is not None and clear.length_m == pytest.approx(8.0, abs=1e-12)
    assert shortest_path(np.zeros((0, 3)), (3.0, 3.0), (3.0, 3.0), 0.25).length_m == 0.0


@pytest.mark.parametrize("offset", [0.0, 0.2, -0.45])
def test_one_disc_in_the_way_gives_tangent_arc_tangent(offset: float) -> None:
    trunk, inflation = 0.4, 0.25
    centre = (5.0, offset)
    start, goal = (0.0, 0.0), (10.0, 0.0)
    radius = trunk + inflation
    expected = min(around(centre, radius, start, goal, +1), around(centre, radius, start, goal, -1))
    path = shortest_path(np.array([[*centre, trunk]]), start, goal, inflation)
    assert path is not None
    assert path.length_m == pytest.approx(expected, rel=1e-12)
    assert len(path.vertices) == 4 and path.arcs[0] is None and path.arcs[2] is None
    cx, cy, r, sweep = path.arcs[1]
    assert (cx, cy) == centre and r == pytest.approx(radius)
    if offset:
        assert np.sign(sweep) == np.sign(offset)  # below a disc above the line is ccw
    assert_valid(path, np.array([[*centre, trunk]]), inflation, start, goal)


def test_two_discs_wrapped_on_opposite_sides_use_an_inner_tangent() -> None:
    trees = np.array([[3.0, 0.3, 0.5], [7.0, -0.3, 0.5]])
    path = shortest_path(trees, (0.0, 0.0), (10.0, 0.0), 0.0)
    assert path is not None and len(path.vertices) == 6
    sides = [np.sign(arc[3]) for arc in path.arcs if arc is not None]
    assert sides == [-1.0, 1.0] or sides == [1.0, -1.0]
    assert_valid(path, trees, 0.0, (0.0, 0.0), (10.0, 0.0))


# --- no path ------------------------------------------------------------------------------------


def test_a_goal_enclosed_by_overlapping_trunks_has_no_path() -> None:
    walls = ring((10.0, 10.0), 2.0, 24, 0.3)  # 0.52 m apart, 1.1 m wide when inflated
    assert shortest_path(walls, (1.0, 1.0), (10.0, 10.0), 0.25, (0.0, 0.0, 20.0, 20.0)) is None
    assert shortest_path(walls, (10.0, 10.0), (1.0, 1.0), 0.25) is None
    assert shortest_path(walls, (10.5, 9.0), (9.2, 10.7), 0.25) is not None  # both inside


def test_a_gap_in_the_ring_lets_the_path_in() -> None:
    walls = ring((10.0, 10.0), 2.0, 24, 0.3, gap_at=np.pi / 2, gap_rad=0.45)
    path = shortest_path(walls, (1.0, 1.0), (10.0, 10.0), 0.25, (0.0, 0.0, 20.0, 20.0))
    assert path is not None
    assert max(y for _, y in path.vertices) > 11.5  # in from the north
    assert_valid(path, walls, 0.25, (1.0, 1.0), (10.0, 10.0), (0.0, 0.0, 20.0, 20.0))


def test_an_end_inside_an_inflated_disc_or_outside_the_bounds_has_no_path() -> None:
    trees = np.array([[5.0, 5.0, 0.3]])
    assert shortest_path(trees, (1.0, 1.0), (5.0, 5.5), 0.25) is None  # 0.2 m off the bark
    assert shortest_path(trees, (5.0, 5.5), (1.0, 1.0), 0.25) is None
    assert shortest_path(trees, (1.0, 1.0), (5.0, 5.56), 0.25) is not None
    assert shortest_path(trees, (-0.1, 1.0), (3.0, 3.0), 0.25, (0.0, 0.0, 10.0, 10.0)) is None


def test_a_chain_of_trunks_from_wall_to_wall_cuts_the_area_but_not_the_plane() -> None:
    chain = np.column_stack([np.full(21, 5.0), np.linspace(0.0, 10.0, 21), np.full(21, 0.2)])
    bounds = (0.0, 0.0, 10.0, 10.0)
    assert shortest_path(chain, (2.0, 5.0), (8.0, 5.0), 0.25, bounds) is None
    around_end = shortest_path(chain, (2.0, 5.0), (8.0, 5.0), 0.25)
    assert around_end is not None and around_end.length_m > 2 * math.hypot(3.0, 5.45)
    assert shortest_path(chain[1:], (2.0, 5.0), (8.0, 5.0), 0.25, bounds) is not None


# --- walls --------------------------------------------------------------------------------------


def test_the_path_stays_inside_the_bounds_and_does_not_slip_past_a_disc_on_the_wall() -> None:
    trunk, inflation = 0.75, 0.25  # inflated disc reaching 0.3 m past the bottom wall
    centre, start, goal = (5.0, 0.7), (1.0, 0.5), (9.0, 0.5)
    trees = np.array([[*centre, trunk]])
    below = around(centre, 1.0, start, goal, +1)
    above = around(centre, 1.0, start, goal, -1)
    assert below < above
    free = shortest_path(trees, start, goal, inflation)
    boxed = shortest_path(trees, start, goal, inflation, (0.0, 0.0, 10.0, 10.0))
    assert free.length_m == pytest.approx(below, rel=1e-12)
    assert boxed.length_m == pytest.approx(above, rel=1e-12)
    assert_valid(boxed, trees, inflation, start, goal, (0.0, 0.0, 10.0, 10.0))


# --- against the unpruned graph -----------------------------------------------------------------


def test_pruning_keeps_the_optimum_and_no_path_is_exactly_a_cut() -> None:
    """Dense random forests (many overlapping discs, cut-off ends): the pruned search and the
    overlap-parity test agree with the whole tangent graph."""
    rng = np.random.default_rng(7)
    cut = joined = 0
    for trial in range(50):
        n = int(rng.integers(35, 75))
        trees = np.column_stack([rng.uniform(-0.3, 6.3, (n, 2)), rng.uniform(0.15, 0.3, n)])
        inflation = 0.25
        bounds = (0.0, 0.0, 6.0, 6.0) if trial % 3 else None
        forest = optimal._Forest(trees[:, :2], trees[:, 2] + inflation, cKDTree(trees[:, :2]),
                                 bounds)
        ends = [p for p in rng.uniform(0.0, 6.0, (60, 2)) if optimal._point_free(forest, p)][:2]
        if len(ends) < 2:
            continue
        whole, _ = optimal._solve(forest, ends[0], ends[1], np.inf, np.inf)
        path = shortest_path(trees, tuple(ends[0]), tuple(ends[1]), inflation, bounds)
        assert separated(forest.centres, forest.radii, ends[0], ends[1], bounds) == (whole is None)
        assert (path is None) == (whole is None), trial
        if path is not None:
            assert path.length_m == pytest.approx(whole.length_m, rel=1e-12), trial
            assert_valid(path, trees, inflation, tuple(ends[0]), tuple(ends[1]), bounds)
        cut += path is None
        joined += path is not None
    assert cut >= 5 and joined >= 30
