"""The blocked grids of a growing map, kept up to date where it changed (issue 19).

``blocked_grids`` rebuilds every grid from the whole map: three distance transforms of every
cell each time an occupied cell changes. ``Inflation`` gives the same grids, byte for byte, by
recomputing only around the changed cells, tile by tile: a cell's blocked flag depends only on
the occupied cells within its reach (``inflation + margin``), and its clearance steps, capped
at ``STEPS_CAP`` cells, only on the blocked cells within the cap. So each changed tile's
neighbourhood is transformed alone, on a window wide enough to hold all that it depends on.
Where the map only grew there (the usual case: trunks being found), the new cells alone are
transformed, on a window half as wide: flags can only be set and steps only fall.
Cells are (row, column) = (y, x) in the map's row-major grid.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import binary_dilation, distance_transform_edt, label

from common.grid import Cell, GridGeometry
from common.occupancy import MARGIN_CELLS, STEPS_CAP, BlockedGrid, clearance_steps

TILE = 8  # cells per side of the tiles changes are gathered in
FULL_SHARE = 0.05  # more of the map's cells changed than this: rebuild it all

Box = tuple[slice, slice]


def _clusters(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], reach: int
              ) -> list[tuple[Box, np.ndarray]]:
    """The cells (``rows``, ``cols``) in groups, each with the tight box around it and which of
    the cells it holds: one group per set of ``TILE`` x ``TILE`` tiles holding cells, tiles less
    than ``2 * reach`` cells apart grouped (their boxes grown by ``reach`` would overlap)."""
    tiles = np.zeros((-(-shape[0] // TILE), -(-shape[1] // TILE)), bool)
    tiles[rows // TILE, cols // TILE] = True
    gap = -(-2 * reach // TILE)
    near = binary_dilation(tiles, np.ones((2 * gap + 1, 2 * gap + 1), bool)) if gap else tiles
    labels, count = label(near, structure=np.ones((3, 3), bool))
    of_cell = labels[rows // TILE, cols // TILE]
    groups = []
    for k in range(1, count + 1):
        members = np.flatnonzero(of_cell == k)
        if len(members):
            r, c = rows[members], cols[members]
            groups.append(((slice(int(r.min()), int(r.max()) + 1),
                            slice(int(c.min()), int(c.max()) + 1)), members))
    return groups


def _grown(box: Box, grow: int, shape: tuple[int, ...]) -> Box:
    """``box`` grown by ``grow`` cells on every side, clipped to ``shape``."""
    r, c = box
    return (slice(max(r.start - grow, 0), min(r.stop + grow, shape[0])),
            slice(max(c.start - grow, 0), min(c.stop + grow, shape[1])))


def _inner(outer: Box, inner: Box) -> Box:
    """``inner`` (a box inside ``outer``) in ``outer``'s own coordinates."""
    return (slice(inner[0].start - outer[0].start, inner[0].stop - outer[0].start),
            slice(inner[1].start - outer[1].start, inner[1].stop - outer[1].start))


def _distance(free: np.ndarray) -> np.ndarray:
    """Per cell, the distance [cells] to the nearest False cell of ``free``; inf if none."""
    if free.all():
        return np.full(free.shape, np.inf)
    return distance_transform_edt(free)  # type: ignore[no-any-return]


def _cells_of(mask: np.ndarray, box: Box) -> tuple[np.ndarray, np.ndarray]:
    """The (rows, columns) of the True cells of ``mask``, a window at ``box``, in the map."""
    r, c = np.nonzero(mask)
    return r + box[0].start, c + box[1].start


class Inflation:
    """The grids of ``blocked_grids(geometry, states, inflations_m)`` for successive maps.

    Where the map only grew (cells became occupied, none stopped being), flags and steps are
    brought up to date from the new cells alone: a flag is set where a new cell is within reach,
    a step lowered where a newly blocked cell is nearer than it said; otherwise recomputed
    from everything within reach."""

    def __init__(self, geometry: GridGeometry, inflations_m: tuple[float, ...]) -> None:
        self.geometry = geometry
        res = geometry.resolution_m
        self._reach = [inflation + MARGIN_CELLS * res for inflation in inflations_m]  # [m]
        self._grow = math.ceil(max(self._reach) / res) + 1  # cells a flag depends on
        self._occupied: np.ndarray | None = None
        self._states = b""
        self._blocked = [np.zeros(geometry.shape, np.uint8) for _ in inflations_m]
        self._steps = [np.full(geometry.shape, STEPS_CAP, np.uint8) for _ in inflations_m]

    def update(self, states: np.ndarray) -> list[BlockedGrid]:
        """The grids for the map of ``Cell`` states ``states`` (row-major, unknown = free)."""
        self._states = np.asarray(states, np.uint8).tobytes()
        occupied = np.asarray(states).reshape(self.geometry.shape) == Cell.OCCUPIED
        if self._occupied is None:
            self._rebuild(occupied)
        else:
            rows, cols = np.divmod(np.flatnonzero(occupied != self._occupied), occupied.shape[1])
            if len(rows) > FULL_SHARE * occupied.size:
                self._rebuild(occupied)
            elif len(rows):
                self._update(occupied, rows, cols)
        self._occupied = occupied
        return [self._grid(k) for k in range(len(self._blocked))]

    def _rebuild(self, occupied: np.ndarray) -> None:
        distance = _distance(~occupied) * self.geometry.resolution_m
        for k, reach in enumerate(self._reach):
            blocked = distance <= reach
            self._blocked[k] = blocked.astype(np.uint8)
            self._steps[k] = clearance_steps(blocked)

    def _update(self, occupied: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> None:
        shape = occupied.shape
        moved: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in self._blocked]
        for box, members in _clusters(rows, cols, shape, self._grow):
            grew = bool(occupied[rows[members], cols[members]].all())
            self._flags_near(box, occupied, grew, moved)
        for k, parts in enumerate(moved):
            if not parts:
                continue
            r, c = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
            now = self._blocked[k][r, c].astype(bool)
            for box, members in _clusters(r, c, shape, (STEPS_CAP + 1) // 2):
                if now[members].all():
                    self._steps_lowered(k, box, r[members], c[members])
                else:
                    self._steps_near(k, box)

    def _flags_near(self, box: Box, occupied: np.ndarray, grew: bool,
                    moved: list[list[tuple[np.ndarray, np.ndarray]]]) -> None:
        """The flags near ``box``, whose occupied cells changed (``grew``: they only became
        occupied); ``moved[k]`` gets grid k's flags that changed."""
        assert self._occupied is not None
        near = _grown(box, self._grow, occupied.shape)  # the flags that may change
        if grew:  # only the new cells, all inside ``box``, can set a flag
            distance = _distance(~(occupied[near] & ~self._occupied[near]))
        else:  # everything within reach of the flags
            window = _grown(near, self._grow, occupied.shape)
            distance = _distance(~occupied[window])[_inner(window, near)]
        distance = distance * self.geometry.resolution_m
        for k, reach in enumerate(self._reach):
            was = self._blocked[k][near].astype(bool)
            now = distance <= reach
            if grew:
                now |= was
            changed = now != was
            if changed.any():
                moved[k].append(_cells_of(changed, near))
                self._blocked[k][near] = now

    def _steps_lowered(self, k: int, box: Box, rows: np.ndarray, cols: np.ndarray) -> None:
        """Grid ``k``'s steps near ``box``, where the cells (``rows``, ``cols``) became
        blocked and none stopped being: a step can only fall, to a new cell's distance."""
        near = _grown(box, STEPS_CAP + 1, self._blocked[k].shape)
        fresh = np.zeros((near[0].stop - near[0].start, near[1].stop - near[1].start), bool)
        fresh[rows - near[0].start, cols - near[1].start] = True
        steps = clearance_steps(fresh)
        np.minimum(self._steps[k][near], steps, out=steps)
        self._steps[k][near] = steps

    def _steps_near(self, k: int, box: Box) -> None:
        """Grid ``k``'s steps near ``box``, whose blocked flags changed, from every blocked
        cell within the cap."""
        blocked = self._blocked[k]
        near = _grown(box, STEPS_CAP + 1, blocked.shape)
        window = _grown(near, STEPS_CAP + 1, blocked.shape)
        self._steps[k][near] = clearance_steps(blocked[window].astype(bool))[
            _inner(window, near)]

    def _grid(self, k: int) -> BlockedGrid:
        g = self.geometry
        res = g.resolution_m
        return BlockedGrid(res, g.nx, g.ny, self._blocked[k].tobytes(),
                           self._steps[k].tobytes(), (0.0, 0.0, g.nx * res, g.ny * res),
                           self._states)
