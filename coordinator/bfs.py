"""The paper's multi-drone BFS cell allocation (Section III.B-C), the ``bfs`` allocator.

Faithful to the paper's description: every drone starts at cell (0, 0); one BFS queue (a deque)
is shared by all drones; in turn, each drone takes the next unvisited cell from the queue, so that
every cell is visited once and the drones' cell counts stay close. What the paper leaves open, and
this code does not fix, is whether consecutive cells of one drone are neighbours.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

Cell = tuple[int, int]  # (column, row) of the coverage grid

NEIGHBOURS = ((1, 0), (0, 1), (-1, 0), (0, -1))


@dataclass
class GlobalPlanner:
    """One drone's share of the BFS: its id, the cell it is at and the cells it was given."""

    drone_id: int
    start: Cell
    position: Cell = (0, 0)
    path: list[Cell] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.position = self.start

    def move(self, grid: tuple[int, int], queue: deque[Cell], visited: set[Cell]) -> bool:
        """Take the next unvisited cell of the shared queue, enqueue its unvisited neighbours
        (inside the ``grid`` = (columns, rows)); False when the queue is exhausted."""
        while queue:
            cell = queue.popleft()
            if cell in visited and cell != self.position:
                continue
            visited.add(cell)
            self.path.append(cell)
            self.position = cell
            for dx, dy in NEIGHBOURS:
                nxt = (cell[0] + dx, cell[1] + dy)
                if 0 <= nxt[0] < grid[0] and 0 <= nxt[1] < grid[1] and nxt not in visited \
                        and nxt not in queue:
                    queue.append(nxt)
            return True
        return False


def bfs_multi_drones(grid_size: tuple[int, int], num_drones: int) -> dict[str, list[Cell]]:
    """The paper's allocation: {"Drone 1": [cells...], ...}, every cell of a
    ``grid_size`` = (columns, rows) grid given to exactly one drone."""
    if num_drones < 1 or grid_size[0] < 1 or grid_size[1] < 1:
        raise ValueError("need at least one drone and one cell")
    planners = [GlobalPlanner(i + 1, (0, 0)) for i in range(num_drones)]
    queue: deque[Cell] = deque([(0, 0)])
    visited: set[Cell] = set()
    active = True
    while active:
        active = False
        for planner in planners:  # round robin keeps the counts within one of each other
            active |= planner.move(grid_size, queue, visited)
    return {f"Drone {p.drone_id}": p.path for p in planners}
