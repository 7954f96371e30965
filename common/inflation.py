"""The blocked grids of a growing map, kept up to date where it changed (issue 19).

``blocked_grids`` rebuilds every grid from the whole map: three distance transforms of every
cell each time an occupied cell changes. ``Inflation`` gives the same grids, byte for byte, by
recomputing only around the changed cells, tile by tile: a cell's blocked flag depends only on
the occupied cells within its reach (``inflation + margin``), and its clearance steps, capped
at ``STEPS_CAP`` cells, only on the blocked cells within the cap. So each changed tile's
neighbourhood is transformed alone, on a window wide enough to hold all that it depends on.
Cells are (row, column) = (y, x) in the map's row-major grid.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import binary_dilation, distance_transform_edt, find_objects, label

from common.grid import Cell, GridGeometry
from common.occupancy import MARGIN_CELLS, STEPS_CAP, BlockedGrid, clearance_steps

TILE = 16  # cells per side of the tiles changes are gathered in
FULL_SHARE = 0.05  # more of the map's cells changed than this: rebuild it all


def _clusters(changed: np.ndarray, reach: int) -> list[tuple[slice, slice]]:
    """Boxes (rows, columns) covering the True cells of ``changed``, as tight as they go: one
    per group of ``TILE`` x ``TILE`` tiles holding one, tiles less than ``2 * reach`` cells
    apart grouped (their boxes grown by ``reach`` would overlap)."""
    ny, nx = changed.shape
    rows, cols = -(-ny // TILE), -(-nx // TILE)
    padded = np.zeros((rows * TILE, cols * TILE), bool)
    padded[:ny, :nx] = changed
    tiles = padded.reshape(rows, TILE, cols, TILE).any(axis=(1, 3))
    gap = -(-2 * reach // TILE)
    near = binary_dilation(tiles, np.ones((2 * gap + 1, 2 * gap + 1), bool)) if gap else tiles
    labels, _ = label(near, structure=np.ones((3, 3), bool))
    labels[~tiles] = 0
    boxes = []
    for r, c in (box for box in find_objects(labels) if box is not None):
        r0, c0 = r.start * TILE, c.start * TILE
        part = changed[r0:min(r.stop * TILE, ny), c0:min(c.stop * TILE, nx)]
        used_rows, used_cols = np.flatnonzero(part.any(axis=1)), np.flatnonzero(part.any(axis=0))
        boxes.append((slice(r0 + used_rows[0], r0 + used_rows[-1] + 1),
                      slice(c0 + used_cols[0], c0 + used_cols[-1] + 1)))
    return boxes


def _grown(box: tuple[slice, slice], grow: int, shape: tuple[int, ...]) -> tuple[slice, slice]:
    """``box`` grown by ``grow`` cells on every side, clipped to ``shape``."""
    r, c = box
    return (slice(max(r.start - grow, 0), min(r.stop + grow, shape[0])),
            slice(max(c.start - grow, 0), min(c.stop + grow, shape[1])))


def _inner(outer: tuple[slice, slice], inner: tuple[slice, slice]) -> tuple[slice, slice]:
    """``inner`` (a box inside ``outer``) in ``outer``'s own coordinates."""
    return (slice(inner[0].start - outer[0].start, inner[0].stop - outer[0].start),
            slice(inner[1].start - outer[1].start, inner[1].stop - outer[1].start))


def _distance(free: np.ndarray) -> np.ndarray:
    """Per cell, the distance [cells] to the nearest False cell of ``free``; inf if none."""
    if free.all():
        return np.full(free.shape, np.inf)
    return distance_transform_edt(free)  # type: ignore[no-any-return]


class Inflation:
    """The grids of ``blocked_grids(geometry, states, inflations_m)`` for successive maps."""

    def __init__(self, geometry: GridGeometry, inflations_m: tuple[float, ...]) -> None:
        self.geometry = geometry
        res = geometry.resolution_m
        self._reach = [inflation + MARGIN_CELLS * res for inflation in inflations_m]  # [m]
        self._grow = math.ceil(max(self._reach) / res) + 1  # cells a flag depends on
        self._occupied: np.ndarray | None = None
        self._blocked = [np.zeros(geometry.shape, bool) for _ in inflations_m]
        self._steps = [np.full(geometry.shape, STEPS_CAP, np.uint8) for _ in inflations_m]

    def update(self, states: np.ndarray) -> list[BlockedGrid]:
        """The grids for the map of ``Cell`` states ``states`` (row-major, unknown = free)."""
        occupied = np.asarray(states).reshape(self.geometry.shape) == Cell.OCCUPIED
        changed = None if self._occupied is None else occupied != self._occupied
        if changed is None or changed.sum() > FULL_SHARE * occupied.size:
            self._rebuild(occupied)
        elif changed.any():
            moved = [np.zeros(occupied.shape, bool) for _ in self._blocked]
            for box in _clusters(changed, self._grow):
                self._flags_near(box, occupied, moved)
            for k, cells in enumerate(moved):
                for box in _clusters(cells, (STEPS_CAP + 1) // 2):
                    self._steps_near(k, box)
        self._occupied = occupied
        return [self._grid(k) for k in range(len(self._blocked))]

    def _rebuild(self, occupied: np.ndarray) -> None:
        distance = _distance(~occupied) * self.geometry.resolution_m
        for k, reach in enumerate(self._reach):
            self._blocked[k] = distance <= reach
            self._steps[k] = clearance_steps(self._blocked[k])

    def _flags_near(self, box: tuple[slice, slice], occupied: np.ndarray,
                    moved: list[np.ndarray]) -> None:
        """The flags near ``box``, whose occupied cells changed; ``moved[k]`` marks grid k's
        flags that did."""
        near = _grown(box, self._grow, occupied.shape)  # the flags that may change
        window = _grown(near, self._grow, occupied.shape)  # and the cells they depend on
        distance = _distance(~occupied[window])[_inner(window, near)]
        distance = distance * self.geometry.resolution_m
        for k, reach in enumerate(self._reach):
            now = distance <= reach
            moved[k][near] |= now != self._blocked[k][near]
            self._blocked[k][near] = now

    def _steps_near(self, k: int, box: tuple[slice, slice]) -> None:
        """Grid ``k``'s steps near ``box``, whose blocked flags changed."""
        shape = self._blocked[k].shape
        near = _grown(box, STEPS_CAP + 1, shape)
        window = _grown(near, STEPS_CAP + 1, shape)
        self._steps[k][near] = clearance_steps(self._blocked[k][window])[_inner(window, near)]

    def _grid(self, k: int) -> BlockedGrid:
        g = self.geometry
        res = g.resolution_m
        return BlockedGrid(res, g.nx, g.ny, self._blocked[k].astype(np.uint8).tobytes(),
                           self._steps[k].tobytes(), (0.0, 0.0, g.nx * res, g.ny * res))
