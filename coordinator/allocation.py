"""Which allocator splits the coverage cells among the scouts: ``balanced`` (the default,
``coordinator.balanced``: makespan-balanced serpentine regions from wherever the drones are) or
``bfs`` (``coordinator.bfs``: the paper's shared-queue BFS from cell (0, 0))."""

from __future__ import annotations

from coordinator.balanced import balanced_tours
from coordinator.bfs import bfs_multi_drones
from coordinator.coverage import CellId


def allocate(allocator: str, cells: list[CellId], starts: dict[str, tuple[float, float]],
             grid: tuple[int, int], cell_m: float) -> dict[str, list[CellId]]:
    """Tours of ``cells`` for the drones in ``starts`` (drone id -> (x, y) [m; world]) by the
    named allocator; ``cell_m`` [m] is the cell size. The paper's BFS covers the whole ``grid``
    (columns, rows) from cell (0, 0); cells not in ``cells`` are dropped from its tours."""
    if allocator == "bfs":
        wanted = set(cells)
        tours = bfs_multi_drones(grid, len(starts))
        return {d: [c for c in tours[f"Drone {i + 1}"] if c in wanted]
                for i, d in enumerate(starts)}
    return balanced_tours(cells, starts, cell_m)
