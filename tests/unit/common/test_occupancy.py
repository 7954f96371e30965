"""The inflation grid's segment check: a walk along a cell border ends, and sees the cells the
segment touches (issue 21: a planning step of an agent never returned)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.grid import Cell, GridGeometry
from common.occupancy import blocked_cells, blocked_from_circles, blocked_from_map

GEOMETRY = GridGeometry(30.0, 30.0, 0.1)
Y0, Y1 = 5.0, 9.5  # [m]


def column_free(flags: np.ndarray, col: int) -> bool:
    """Whether cells of column ``col`` from ``Y0`` to ``Y1`` are all free."""
    return bool((flags[math.floor(Y0 / 0.1):math.floor(Y1 / 0.1) + 1, col] == 0).all())


@pytest.mark.parametrize("x", [4.5, 1.6, 15.0])
@pytest.mark.parametrize("trunk_dx", [-0.64, -0.56, 0.56, 0.6, 0.64, 0.68])
def test_a_segment_on_a_cell_border_one_ulp_off_it_is_walked_to_its_end(x: float,
                                                                      trunk_dx: float) -> None:
    """From a point on the border x = const to one an ulp west of it, past a trunk east or
    west of it, both ways: the walk used to step 1e-9 cells at a time that rounding no longer
    showed in x, for ever. Now it returns, and its answer is that of a column the segment lies
    in within rounding: the west one (where it lies), or the east one where rounding puts its
    points on the border, or both."""
    grid = blocked_from_circles(GEOMETRY, np.array([[x + trunk_dx, 6.0, 0.2]]), 0.25)
    flags = np.frombuffer(grid.flags, np.uint8).reshape(grid.ny, grid.nx)
    col = round(x / grid.res)
    west, east = column_free(flags, col - 1), column_free(flags, col)
    a, b = (x, Y0), (math.nextafter(x, 0.0), Y1)
    for p, q in ((a, b), (b, a)):
        assert grid.segment_free(*p, *q) in {west, east, west and east}
    if west == east:  # the trunk is clear of both columns: one answer
        assert grid.segment_free(*a, *b) == west and grid.segment_free(*b, *a) == west


def test_some_of_these_cases_are_blocked_and_some_free() -> None:
    """The cases above can fail both ways: a trunk west of the border blocks the segment."""
    answers = set()
    for trunk_dx in (-0.56, 0.68):
        grid = blocked_from_circles(GEOMETRY, np.array([[1.6 + trunk_dx, 6.0, 0.2]]), 0.25)
        answers.add(grid.segment_free(1.6, Y0, math.nextafter(1.6, 0.0), Y1))
    assert answers == {True, False}


def test_a_segment_ending_on_a_cell_corner_is_judged_alike_both_ways() -> None:
    """RRT* found this leg (a forest of the planning property test, seed 2512): it ends on the
    corner (14.0, 14.0), and rounding put its last crossing of y = 14.0 a hair before its end,
    so the walk stepped into the blocked cell beside the corner that the segment only touches
    there, and called the leg blocked one way and free the other. A crossing at the end is no
    crossing: the walk ends in the end point's cell."""
    from common.config import ForestConfig
    from world.forest import generate_forest
    side = 15.0
    cfg = ForestConfig(width_m=side, height_m=side, trees=45, launch_clearance_m=1.5,
                       persons=0)
    forest = generate_forest(cfg, (1.0, 1.0), np.random.default_rng(2512))
    grid = blocked_from_circles(GridGeometry(side, side, 0.1), forest.trees, 0.25)
    flags = np.frombuffer(grid.flags, np.uint8).reshape(grid.ny, grid.nx)
    assert flags[140, 139] == 1 and flags[140, 140] == 0  # beside the corner, blocked
    a, b = (13.774405406902394, 13.772587580927095), (14.0, 14.0)
    assert grid.segment_free(*a, *b) and grid.segment_free(*b, *a)


def test_blocked_cells_are_the_flags_of_the_whole_grid() -> None:
    """The reachability's cheaper half: the flags without the clearance steps."""
    g = GridGeometry(6.0, 4.0, 0.1)
    states = np.full(g.size, Cell.FREE, np.uint8)
    assert not blocked_cells(g, states, 0.25).any()
    states.reshape(g.shape)[[5, 20, 33], [7, 40, 58]] = Cell.OCCUPIED
    flags = np.frombuffer(blocked_from_map(g, states, 0.25).flags, np.uint8).reshape(g.shape)
    assert np.array_equal(blocked_cells(g, states, 0.25), flags.astype(bool))
