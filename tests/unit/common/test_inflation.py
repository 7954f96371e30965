"""The grids kept up to date where the map changed are the grids rebuilt from the whole map,
byte for byte, whatever the changes."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from common.grid import Cell, GridGeometry
from common.inflation import Inflation
from common.occupancy import STEPS_CAP, blocked_grids

GEOMETRY = GridGeometry(9.0, 7.0, 0.1)  # 90 x 70 cells: several tiles, edges cut
INFLATIONS = (0.25, 0.35)

# a change: a disc of cells (row, column, radius [cells]) set to a state
changes = st.lists(st.tuples(st.integers(0, 69), st.integers(0, 89), st.integers(0, 4),
                             st.sampled_from([Cell.OCCUPIED, Cell.FREE, Cell.UNKNOWN])),
                   min_size=1, max_size=6)


def _apply(states: np.ndarray, change: list) -> None:
    rows, cols = np.mgrid[0:GEOMETRY.ny, 0:GEOMETRY.nx]
    for r, c, radius, state in change:
        states.reshape(GEOMETRY.shape)[np.hypot(rows - r, cols - c) <= radius] = state


# mostly trunks found: updates where the map only grew, with a cell freed now and then
growth = st.lists(st.tuples(st.integers(0, 69), st.integers(0, 89), st.integers(0, 4),
                            st.sampled_from([Cell.OCCUPIED] * 5 + [Cell.FREE])),
                  min_size=1, max_size=8)


@settings(max_examples=40, deadline=None)
@given(st.lists(changes, min_size=1, max_size=5) | st.lists(growth, min_size=1, max_size=8))
def test_every_update_gives_the_whole_map_s_grids(steps: list) -> None:
    inflation = Inflation(GEOMETRY, INFLATIONS)
    states = np.full(GEOMETRY.size, Cell.UNKNOWN, np.uint8)
    for change in [[], *steps]:
        _apply(states, change)
        assert inflation.update(states) == blocked_grids(GEOMETRY, states, INFLATIONS)


def test_a_far_change_leaves_the_far_side_as_it_was_and_steps_stop_at_the_cap() -> None:
    inflation = Inflation(GEOMETRY, INFLATIONS)
    states = np.full(GEOMETRY.size, Cell.FREE, np.uint8)
    states.reshape(GEOMETRY.shape)[10, 10] = Cell.OCCUPIED
    first = inflation.update(states)[0]
    assert max(first.steps) == STEPS_CAP
    states.reshape(GEOMETRY.shape)[60, 80] = Cell.OCCUPIED
    second = inflation.update(states)[0]
    assert second == blocked_grids(GEOMETRY, states, INFLATIONS)[0] != first
    assert second.blocked(8.05, 6.05) and not first.blocked(8.05, 6.05)
