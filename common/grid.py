"""Grid geometry over the area, shared by the map's owner and every replica. Pure numpy.

Cells are square, ``resolution_m`` wide, row-major: flat index = row * nx + column, row along
world y, column along world x, cell (0, 0) at the area's origin corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

CELL_HALF_DIAGONAL = math.sqrt(2) / 2  # of a square cell, in cells: its centre to a corner


class Cell(IntEnum):
    """What the map knows of a cell."""

    UNKNOWN = 0
    FREE = 1
    OCCUPIED = 2


class CellStatus(IntEnum):
    """What the mission knows of a coverage cell, as ``MissionStatus.cells`` carries it."""

    PENDING = 0
    SCANNED = 1
    UNREACHABLE = 2


@dataclass(frozen=True)
class GridGeometry:
    """A ``width_m`` x ``height_m`` area [m; world] cut into cells of ``resolution_m``."""

    width_m: float
    height_m: float
    resolution_m: float

    @property
    def nx(self) -> int:
        return math.ceil(self.width_m / self.resolution_m - 1e-9)

    @property
    def ny(self) -> int:
        return math.ceil(self.height_m / self.resolution_m - 1e-9)

    @property
    def size(self) -> int:
        return self.nx * self.ny

    @property
    def shape(self) -> tuple[int, int]:
        return self.ny, self.nx

    def index_of(self, xy: np.ndarray) -> np.ndarray:
        """Flat cell index of each point (rows x, y); -1 outside the area."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        col = np.floor(xy[:, 0] / self.resolution_m).astype(np.int64)
        row = np.floor(xy[:, 1] / self.resolution_m).astype(np.int64)
        inside = (col >= 0) & (col < self.nx) & (row >= 0) & (row < self.ny)
        return np.where(inside, row * self.nx + col, -1)

    def centers(self, index: np.ndarray) -> np.ndarray:
        """Centres (rows x, y) [m; world] of flat cell indices."""
        index = np.asarray(index, np.int64)
        row, col = np.divmod(index, self.nx)
        return np.column_stack([(col + 0.5) * self.resolution_m,
                                (row + 0.5) * self.resolution_m])
