"""Where a drone's centre may go: the map's occupied cells grown by the drone's size.

The paper "convolves the drone's occupancy over the world map"; here a Euclidean distance
transform gives, per cell, the distance to the nearest occupied cell, and a cell is blocked when
that is within the inflation plus a margin for the grid's coarseness (below). Unknown cells count
as free: the forest is unknown, so every path is checked again as the map grows.

Margin: an obstacle lies anywhere inside its occupied cell (up to res * sqrt(2)/2 from the
centre) and a point in a free cell up to res * sqrt(2)/2 from that cell's centre. Segments are
checked exactly (every cell they pass through), so blocking everything within
``inflation + MARGIN_CELLS * res`` of an occupied centre keeps every point of a checked path at
least ``inflation`` from every obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from common.grid import CELL_HALF_DIAGONAL, Cell, GridGeometry
from common.shadow import Shadow, out_of_shadow

MARGIN_CELLS = 2 * CELL_HALF_DIAGONAL  # the obstacle in its cell, the point in its cell
CIRCLE_MARGIN_CELLS = CELL_HALF_DIAGONAL  # exact circles: only the point in its cell
STEPS_CAP = 16  # clearance steps are capped at this many cells (``room`` reads no further)


@dataclass(frozen=True)
class BlockedGrid:
    """Blocked flags of an ``nx`` x ``ny`` grid of cells of ``res`` [m] from the world origin,
    and ``steps``: per cell, the distance from its centre to the nearest blocked cell's centre
    in whole cells (floored, 0 if blocked, at most ``STEPS_CAP``). Only the box ``bounds`` [m;
    world] may be used; everything outside it counts as blocked (a local map slice is the same
    grid, smaller box). ``states``: the map's ``Cell`` states the grid was inflated from
    (row-major; empty when it was not made from a map), for ``common.shadow``."""

    res: float
    nx: int
    ny: int
    flags: bytes  # row-major, 1 = blocked
    steps: bytes  # row-major clearance in whole cells, capped at STEPS_CAP (0 = blocked)
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax
    states: bytes = b""

    def _inside(self, x: float, y: float) -> bool:
        x0, y0, x1, y1 = self.bounds
        return x0 <= x < x1 and y0 <= y < y1

    def blocked(self, x: float, y: float) -> bool:
        x0, y0, x1, y1 = self.bounds
        if not (x0 <= x < x1 and y0 <= y < y1):
            return True
        return self.flags[math.floor(y / self.res) * self.nx + math.floor(x / self.res)] == 1

    def room(self, x: float, y: float) -> float:
        """How far [m] the cell of (x, y) lies from the nearest blocked cell (centre to centre,
        in whole cells, up to ``STEPS_CAP``); 0 when it is blocked or outside the bounds."""
        if self.blocked(x, y):
            return 0.0
        return self.steps[math.floor(y / self.res) * self.nx + math.floor(x / self.res)] * self.res

    def segment_free(self, ax: float, ay: float, bx: float, by: float) -> bool:
        """True if every cell the segment passes through is free and inside the bounds.

        Exact, so a piece of a free segment is free too. Where there is room it skips ahead by
        the clearance (sphere tracing: every cell within ``clearance - sqrt(2)`` cells of a
        point is free); near obstacles it walks the segment cell by cell (Amanatides & Woo).
        Works in cell units; coordinates inside the bounds are >= 0, so int() is floor."""
        x0, y0, x1, y1 = self.bounds
        if not (x0 <= ax < x1 and y0 <= ay < y1 and x0 <= bx < x1 and y0 <= by < y1):
            return False  # the box is convex: a segment between inside points stays inside
        inv = 1.0 / self.res
        ax, ay, bx, by = ax * inv, ay * inv, bx * inv, by * inv
        nx, ny, clear = self.nx, self.ny, self.steps
        if clear[int((ay + by) * 0.5) * nx + int((ax + bx) * 0.5)] == 0:
            return False  # the midpoint's cell: many blocked segments end here, cheaply
        length = math.hypot(bx - ax, by - ay)
        if length == 0.0:
            return clear[int(ay) * nx + int(ax)] > 0
        ux, uy = (bx - ax) / length, (by - ay) / length
        sx, sy = ux > 0, uy > 0
        t = 0.0
        while True:
            x, y = ax + ux * t, ay + uy * t
            col, row = int(x), int(y)
            d = clear[row * nx + col]
            if d == 0:
                return False
            if t >= length:
                return True
            if d < 2:
                # Near obstacles, cell by cell on integer cells: a point recomputed from t can
                # sit a rounding error short of a border (a segment along a grid line) and
                # never cross it. The walk ends in a cell with room, or at the segment's end.
                tnx = t + (col + sx - x) / ux if ux else math.inf
                tny = t + (row + sy - y) / uy if uy else math.inf
                dtx = 1.0 / abs(ux) if ux else math.inf
                dty = 1.0 / abs(uy) if uy else math.inf
                while d < 2:
                    if min(tnx, tny) >= length - 1e-9:  # it ends in this cell or on its side
                        return clear[int(by) * nx + int(bx)] > 0
                    if tnx < tny:
                        t, tnx, col = tnx, tnx + dtx, col + (1 if sx else -1)
                    else:
                        t, tny, row = tny, tny + dty, row + (1 if sy else -1)
                    if not (0 <= col < nx and 0 <= row < ny):
                        return clear[int(by) * nx + int(bx)] > 0
                    d = clear[row * nx + col]
                    if d == 0:
                        return False
            # floor(clearance) - sqrt(2) > 1/2 cell around any point of this cell: skip ahead
            t += d - 1.4143
            if t > length:
                t = length

    def window(self, xmin: float, ymin: float, xmax: float, ymax: float) -> BlockedGrid:
        """The same grid, usable only inside the box (clipped to the current bounds)."""
        x0, y0, x1, y1 = self.bounds
        box = (max(x0, xmin), max(y0, ymin), min(x1, xmax), min(y1, ymax))
        return BlockedGrid(self.res, self.nx, self.ny, self.flags, self.steps, box, self.states)


def clearance_steps(blocked: np.ndarray) -> np.ndarray:
    """Per cell of the bool array ``blocked``, the distance from its centre to the nearest
    blocked cell's centre in whole cells (floored, 0 if blocked, at most ``STEPS_CAP``)."""
    if blocked.any():
        cells = np.floor(distance_transform_edt(~blocked))
    else:
        cells = np.full(blocked.shape, float(STEPS_CAP))
    cells[blocked] = 0
    out: np.ndarray = np.minimum(cells, STEPS_CAP).astype(np.uint8)
    return out


def _grid(geometry: GridGeometry, blocked: np.ndarray, states: bytes = b"") -> BlockedGrid:
    res = geometry.resolution_m
    return BlockedGrid(res, geometry.nx, geometry.ny, blocked.astype(np.uint8).tobytes(),
                       clearance_steps(blocked).tobytes(),
                       (0.0, 0.0, geometry.nx * res, geometry.ny * res), states)


def blocked_from_map(geometry: GridGeometry, states: np.ndarray,
                     inflation_m: float) -> BlockedGrid:
    """Blocked cells of a map of ``Cell`` states (unknown counts as free)."""
    return blocked_grids(geometry, states, (inflation_m,))[0]


def blocked_cells(geometry: GridGeometry, states: np.ndarray, inflation_m: float) -> np.ndarray:
    """``blocked_from_map``'s flags alone, as a (ny, nx) bool array: one distance transform,
    no clearance steps."""
    occupied: np.ndarray = np.asarray(states).reshape(geometry.shape) == Cell.OCCUPIED
    if not occupied.any():
        return occupied
    distance = distance_transform_edt(~occupied) * geometry.resolution_m
    out: np.ndarray = distance <= inflation_m + MARGIN_CELLS * geometry.resolution_m
    return out


def blocked_grids(geometry: GridGeometry, states: np.ndarray,
                  inflations_m: tuple[float, ...]) -> list[BlockedGrid]:
    """``blocked_from_map`` for several inflations [m] at the cost of one distance transform
    of the map (plus one per grid for its clearance steps)."""
    cells = np.asarray(states, np.uint8).reshape(geometry.shape)
    occupied, known = cells == Cell.OCCUPIED, cells.tobytes()
    if not occupied.any():
        return [_grid(geometry, occupied, known) for _ in inflations_m]
    distance = distance_transform_edt(~occupied) * geometry.resolution_m
    margin = MARGIN_CELLS * geometry.resolution_m
    return [_grid(geometry, distance <= inflation + margin, known) for inflation in inflations_m]


def blocked_from_circles(geometry: GridGeometry, circles: np.ndarray,
                         inflation_m: float) -> BlockedGrid:
    """Blocked cells for exact obstacles: discs given as rows (x, y, radius) [m; world]."""
    res = geometry.resolution_m
    blocked = np.zeros(geometry.shape, bool)
    for x, y, r in np.asarray(circles, float).reshape(-1, 3):
        reach = r + inflation_m + CIRCLE_MARGIN_CELLS * res
        c0 = max(0, math.floor((x - reach) / res))
        c1 = min(geometry.nx, math.floor((x + reach) / res) + 1)
        r0 = max(0, math.floor((y - reach) / res))
        r1 = min(geometry.ny, math.floor((y + reach) / res) + 1)
        if c1 <= c0 or r1 <= r0:
            continue  # a disc wholly outside the area
        cx = (np.arange(c0, c1) + 0.5) * res
        cy = (np.arange(r0, r1) + 0.5) * res
        blocked[r0:r1, c0:c1] |= np.hypot(cx[None, :] - x, cy[:, None] - y) <= reach
    return _grid(geometry, blocked)


def nearest_free(grid: BlockedGrid, x: float, y: float, radius: float,
                 beyond_m: float = 0.0, shadow: Shadow | None = None
                 ) -> tuple[float, float] | None:
    """The centre of the free cell inside the bounds nearest to (x, y), within ``radius`` [m],
    at least ``beyond_m`` [m] from every blocked cell (centre to centre) and, given a
    ``shadow`` and the grid's map states, out of it; (x, y) itself if it is such; None if
    there is none."""
    res = grid.res
    need = math.ceil(beyond_m / res - 1e-9) if beyond_m > 0 else 1
    roomy = grid.room(x, y) >= need * res - 1e-9
    shaded = shadow is not None and _has_states(grid)
    if roomy and not shaded:
        return x, y
    r0, r1, c0, c1 = _window(grid, x, y, radius)
    if c1 <= c0 or r1 <= r0:
        return None
    ok = np.frombuffer(grid.steps, np.uint8).reshape(grid.ny, grid.nx)[r0:r1, c0:c1] >= need
    if shaded:
        assert shadow is not None
        ok &= _out_of_shadow(grid, (r0, r1, c0, c1), shadow)
        if roomy and ok[math.floor(y / res) - r0, math.floor(x / res) - c0]:
            return x, y
    rows, cols = np.nonzero(ok)
    if not len(rows):
        return None
    cx, cy = (cols + c0 + 0.5) * res, (rows + r0 + 0.5) * res
    d = np.hypot(cx - x, cy - y)
    k = int(np.argmin(d))
    return (float(cx[k]), float(cy[k])) if d[k] <= radius else None


def shadow_test(grid: BlockedGrid, x: float, y: float, radius: float,
                shadow: Shadow | None) -> Callable[[float, float], bool]:
    """Whether a point inside the bounds within ``radius`` [m] of (x, y) is out of ``shadow``
    on the grid's map (always true without a shadow or map states)."""
    if shadow is None or not _has_states(grid):
        return lambda _x, _y: True
    res = grid.res
    r0, r1, c0, c1 = _window(grid, x, y, radius)
    if c1 <= c0 or r1 <= r0:
        return lambda _x, _y: True
    clear = _out_of_shadow(grid, (r0, r1, c0, c1), shadow)

    def test(px: float, py: float) -> bool:
        row, col = math.floor(py / res) - r0, math.floor(px / res) - c0
        return not (0 <= row < clear.shape[0] and 0 <= col < clear.shape[1]) \
            or bool(clear[row, col])
    return test


def _window(grid: BlockedGrid, x: float, y: float, radius: float) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 of the cells within ``radius`` [m] of (x, y) (as a
    square) inside the bounds; empty if there are none."""
    res, (bx0, by0, bx1, by1) = grid.res, grid.bounds
    c0 = max(0, math.floor(max(x - radius, bx0) / res))
    c1 = min(grid.nx, math.floor(min(x + radius, bx1) / res) + 1)
    r0 = max(0, math.floor(max(y - radius, by0) / res))
    r1 = min(grid.ny, math.floor(min(y + radius, by1) / res) + 1)
    return r0, r1, c0, c1


def _has_states(grid: BlockedGrid) -> bool:
    """Whether the grid carries its map's states (``common.shadow`` needs them)."""
    return len(grid.states) == grid.nx * grid.ny


def _out_of_shadow(grid: BlockedGrid, window: tuple[int, int, int, int],
                   shadow: Shadow) -> np.ndarray:
    """``common.shadow.out_of_shadow`` over rows r0:r1 and columns c0:c1 (``window``) of the
    grid's map."""
    r0, r1, c0, c1 = window
    states = np.frombuffer(grid.states, np.uint8).reshape(grid.ny, grid.nx)
    return out_of_shadow(states, grid.res, slice(r0, r1), slice(c0, c1), shadow)
