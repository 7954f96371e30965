"""The paper's multi-drone BFS: what it claims, and what it leaves open (measured)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from coordinator.allocation import bfs_multi_drones


@given(cols=st.integers(1, 15), rows=st.integers(1, 15), drones=st.integers(1, 6))
def test_every_cell_is_given_to_exactly_one_drone_with_close_counts(cols, rows, drones) -> None:
    plan = bfs_multi_drones((cols, rows), drones)
    assert list(plan) == [f"Drone {i + 1}" for i in range(drones)]
    cells = [c for path in plan.values() for c in path]
    assert len(cells) == len(set(cells)) == cols * rows
    assert set(cells) == {(x, y) for x in range(cols) for y in range(rows)}
    counts = [len(p) for p in plan.values()]
    assert max(counts) - min(counts) <= 1  # the spread of the paper's "similar cell counts"


def test_consecutive_cells_of_one_drone_are_often_not_neighbours() -> None:
    """The paper leaves this open; measured on its 10 x 10 grid with 3 drones."""
    plan = bfs_multi_drones((10, 10), 3)
    steps = [(a, b) for path in plan.values() for a, b in zip(path, path[1:])]
    adjacent = sum(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in steps)
    share = adjacent / len(steps)
    assert share < 0.5  # most hops of a drone jump across the grid (0.10 measured)
    print(f"share of a drone's consecutive cells that are neighbours: {share:.2f}")
