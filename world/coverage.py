"""Ground coverage from what the person detectors actually saw along the flown trajectories.

The ground of the area [0, width] x [0, height] is rastered at ``resolution_m`` (a raster point
is a cell's centre, on the ground z = 0). Each detector run marks the free raster points in that
drone's view: inside the downward cone and range (the rule of ``world.sensors.in_detector_view``),
not inside a trunk disc (that is no free ground and never counts) and in line of sight: the ray
from the drone down to the point must not pass through a trunk. Trunks are vertical cylinders from
the ground to ``tree_height_m``, so the ray is tested in 2-D against the trunk circles, over the
part of it that runs below the crowns (all of it while the drone flies below them).

Which drones saw each point is kept as a bit mask (bit i = drone index i, 0..63), so overlap
and per-drone areas follow. Pure numpy and scipy.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from scipy.spatial import cKDTree

from common.config import SensorConfig
from world.forest import Forest

MAX_DRONES = 64  # bits of the uint64 mask
RESOLUTION_M = 0.25  # the world's ground raster


def detector_every(frame_hz: float, sensors: SensorConfig) -> int:
    """Control frames between two runs of one drone's person detector (drone ``i`` runs it on
    the frames where ``(frame + i) % detector_every == 0``)."""
    return max(1, round(frame_hz / sensors.detector_hz))


class GroundCoverage:
    """The ground seen by the drones' detectors in ``forest``, on a raster of ``resolution_m``.

    ``drone_ids`` name the drone indices in ``results()``, in the saved arrays and in the
    coverage history (``record``, ``history``: seen area against sim time)."""

    def __init__(self, forest: Forest, sensors: SensorConfig, resolution_m: float = 0.25,
                 drone_ids: Sequence[str] = ()) -> None:
        if resolution_m <= 0:
            raise ValueError(f"resolution_m must be positive, not {resolution_m}")
        if len(drone_ids) > MAX_DRONES:
            raise ValueError(f"at most {MAX_DRONES} drones, not {len(drone_ids)}")
        if {"t", "all"} & set(drone_ids):
            raise ValueError("'t' and 'all' name the history's columns, not drones")
        self.sensors = sensors
        self.resolution = float(resolution_m)
        self.width = float(forest.width_m)
        self.height = float(forest.height_m)
        self.tree_height = float(forest.tree_height_m)
        self.drone_ids = tuple(drone_ids)
        # round: every cell centre lies inside the area (which is covered exactly when its
        # sides are multiples of the resolution)
        self.nx = max(1, round(self.width / self.resolution))
        self.ny = max(1, round(self.height / self.resolution))
        self.xc = (np.arange(self.nx) + 0.5) * self.resolution  # cell centres [m; world]
        self.yc = (np.arange(self.ny) + 0.5) * self.resolution
        self.trees = np.asarray(forest.trees, float).reshape(-1, 3)
        self._tree_index = cKDTree(self.trees[:, :2]) if len(self.trees) else None
        self._max_radius = float(self.trees[:, 2].max()) if len(self.trees) else 0.0
        self.free = self._free_ground()
        self.seen_by = np.zeros((self.ny, self.nx), dtype=np.uint64)
        self.updates = 0
        self._history: list[tuple[float, float, list[float]]] = []  # (t, all, per drone) [s, m^2]

    def _free_ground(self) -> np.ndarray:
        """Mask (ny, nx) of the raster points outside every trunk disc."""
        free = np.ones((self.ny, self.nx), dtype=bool)
        for x, y, r in self.trees:
            i0, i1 = self._span(x, r, self.nx)
            j0, j1 = self._span(y, r, self.ny)
            if i0 >= i1 or j0 >= j1:
                continue
            dx = self.xc[i0:i1] - x
            dy = self.yc[j0:j1, None] - y
            free[j0:j1, i0:i1] &= dx * dx + dy * dy > r * r
        return free

    def _span(self, centre: float, radius: float, n: int) -> tuple[int, int]:
        """Index range [lo, hi) of the cells whose centres may lie within ``radius`` of
        ``centre`` along one axis."""
        lo = math.ceil((centre - radius) / self.resolution - 0.5)
        hi = math.floor((centre + radius) / self.resolution - 0.5) + 1
        return max(lo, 0), min(hi, n)

    def visible(self, position: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Raster indices (iy, ix) of the free points seen from ``position`` [m; world]."""
        pos = np.asarray(position, float)
        x, y, z = float(pos[0]), float(pos[1]), float(pos[2])
        r = self.sensors.footprint_m(z)
        empty = np.zeros(0, dtype=np.intp)
        if r <= 0:
            return empty, empty
        i0, i1 = self._span(x, r + 1e-9, self.nx)
        j0, j1 = self._span(y, r + 1e-9, self.ny)
        if i0 >= i1 or j0 >= j1:
            return empty, empty
        # in_detector_view's rule for a ground point: horizontal distance <= z tan(half angle)
        # and distance <= range, i.e. horizontal distance <= the footprint radius
        dx = self.xc[i0:i1] - x
        dy = self.yc[j0:j1] - y
        inside = (dy * dy)[:, None] + (dx * dx)[None, :] <= r * r
        jj, ii = np.nonzero(inside & self.free[j0:j1, i0:i1])
        px, py = self.xc[i0 + ii], self.yc[j0 + jj]
        ii += i0
        jj += j0
        if len(ii) and self._tree_index is not None:
            near = self._tree_index.query_ball_point((x, y), r + self._max_radius)
            if near:
                clear = self._clear(x, y, z, px, py, self.trees[near])
                ii, jj = ii[clear], jj[clear]
        return jj, ii

    def _clear(self, x: float, y: float, z: float, px: np.ndarray, py: np.ndarray,
               trees: np.ndarray) -> np.ndarray:
        """Mask of the ground points (px, py) whose ray from (x, y, z) passes no trunk."""
        # trace of the ray: a + s d, s in [0, 1], at height z (1 - s); it runs inside trunk
        # circle (centre c, radius r) between the roots s1 < s2 of a s^2 + 2 b s + c2 with
        # a = |d|^2, b = d.(a - c), c2 = |a - c|^2 - r^2, where disc = b^2 - a c2 > 0
        s_low = max(0.0, 1.0 - self.tree_height / z)  # the trunks only block for s >= s_low
        fx = x - trees[:, 0]
        fy = y - trees[:, 1]
        c2 = fx * fx + fy * fy - trees[:, 2] ** 2
        above = c2 < 0  # the drone above a trunk (s1 < 0 < s2), or in it
        if s_low == 0 and above.any():  # the drone's centre inside a trunk sees nothing
            return np.zeros(len(px), dtype=bool)
        dx = (px - x)[:, None]  # (M, 1)
        dy = (py - y)[:, None]
        a = dx * dx + dy * dy
        b = dx * fx + dy * fy  # (M, T)
        disc = b * b - a * c2
        # from outside a circle (c2 > 0) to a free point, the roots are both in (0, 1) iff the
        # circle is crossed at all: their mean -b / a lies in (0, 1)
        crossed = (disc > 0) & (b < 0) & (-b < a)
        if s_low > 0:
            # blocked only if the ray is still inside the circle below the crowns: s2 > s_low,
            # i.e. sqrt(disc) > q = a s_low + b; this also holds for the trunks the drone is
            # right above (c2 < 0: s1 < 0 < s2 whatever the point)
            q = a * s_low + b
            crossed = (crossed | above) & ((q < 0) | (disc > q * q))
        return ~crossed.any(axis=1)

    def update(self, drone: int, position: Sequence[float]) -> int:
        """Mark what drone index ``drone`` sees from ``position`` [m; world]; returns how many
        raster points it saw this time."""
        if not 0 <= drone < MAX_DRONES:
            raise ValueError(f"drone index {drone} outside 0..{MAX_DRONES - 1}")
        jj, ii = self.visible(position)
        self.seen_by[jj, ii] |= np.uint64(1) << np.uint64(drone)
        self.updates += 1
        return len(ii)

    # --- summaries -----------------------------------------------------------------------

    @property
    def cell_area(self) -> float:
        return self.resolution * self.resolution

    def seen_mask(self, drone: int | None = None) -> np.ndarray:
        """Points seen by any drone, or by drone index ``drone``."""
        if drone is None:
            return self.seen_by != 0
        return (self.seen_by & (np.uint64(1) << np.uint64(drone))) != 0

    def overlap_mask(self) -> np.ndarray:
        """Points seen by more than one drone (more than one bit set)."""
        m = self.seen_by
        return (m & (m - np.uint64(1))) != 0  # m - 1 wraps only where m == 0, masked by &

    def results(self) -> dict:
        """Free, seen and overlapping areas [m^2], and each drone's seen area."""
        cell = self.cell_area
        free = float(self.free.sum()) * cell
        seen = float(self.seen_mask().sum()) * cell
        names = list(self.drone_ids) or [str(i) for i in range(self._highest_bit() + 1)]
        return {"resolution_m": self.resolution,
                "free_area_m2": round(free, 4),
                "seen_area_m2": round(seen, 4),
                "seen_fraction": round(seen / free, 6) if free else 0.0,
                "overlap_area_m2": round(float(self.overlap_mask().sum()) * cell, 4),
                "drones": {name: {"seen_area_m2":
                                  round(float(self.seen_mask(i).sum()) * cell, 4)}
                           for i, name in enumerate(names)}}

    def record(self, t: float) -> None:
        """Append to the history the area [m^2] seen so far by each of ``drone_ids`` and by all
        together at sim time ``t`` [s]; a record at the last recorded time replaces it. Costs
        one pass over the raster per drone, so call it about once per sim second."""
        if self._history and t < self._history[-1][0]:
            raise ValueError(f"coverage history runs forward: {t} s after "
                             f"{self._history[-1][0]} s")
        cell = self.cell_area
        entry = (float(t), float(np.count_nonzero(self.seen_by)) * cell,
                 [float(np.count_nonzero(self.seen_mask(i))) * cell
                  for i in range(len(self.drone_ids))])
        if self._history and t == self._history[-1][0]:
            self._history[-1] = entry
        else:
            self._history.append(entry)

    def record_due(self, t: float, every_s: float) -> None:
        """``record(t)`` at the first call of each ``every_s`` sim-second period [s] (the
        world calls it every frame; a replay of the frames the same way)."""
        if not self._history or t >= (math.floor(self._history[-1][0] / every_s + 1e-9) + 1) \
                * every_s - 1e-9:
            self.record(t)

    def history(self) -> dict[str, np.ndarray]:
        """The recorded history as arrays of equal length: ``t`` sim time [s], ``all`` the area
        [m^2] seen by any drone, and per drone id the area [m^2] that drone saw."""
        n = len(self._history)
        t = np.array([h[0] for h in self._history], float)
        seen = np.array([h[1] for h in self._history], float)
        each = np.array([h[2] for h in self._history], float).reshape(n, len(self.drone_ids))
        return {"t": t, "all": seen, **{d: each[:, i] for i, d in enumerate(self.drone_ids)}}

    def save_history(self, path: Path) -> None:
        """Write ``history()`` as npz, crash-safely (see ``write_npz``)."""
        write_npz(Path(path), **self.history())

    def _highest_bit(self) -> int:
        any_bits = int(np.bitwise_or.reduce(self.seen_by, axis=None))
        return any_bits.bit_length() - 1

    def save(self, path: Path) -> None:
        """Write the raster as npz (``seen_by`` uint64 (ny, nx), ``free`` bool (ny, nx),
        ``resolution``, ``width``, ``height``, ``drone_ids``) via a temporary file and a
        rename, so a crash never leaves a half-written file under ``path``."""
        write_npz(Path(path), seen_by=self.seen_by, free=self.free,
                  resolution=np.float64(self.resolution), width=np.float64(self.width),
                  height=np.float64(self.height), drone_ids=np.array(self.drone_ids, dtype=str))


def write_npz(path: Path, **arrays: np.ndarray | np.generic) -> None:
    """Write ``arrays`` compressed to a temporary file, fsync it, then rename it over ``path``."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        np.savez_compressed(f, **cast(dict[str, Any], arrays))  # stubs: a key could be allow_pickle
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)
