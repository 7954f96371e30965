"""The shared occupancy map: hit and miss counts per cell, merged from every drone's reports.

A cell's log-odds is ``clip(hits * log_odds_hit + misses * log_odds_miss, min, max)``, computed
from the totals, so the map does not depend on the order in which reports arrive (clamping each
update as it comes would). Cells never observed are unknown; free and occupied follow from
thresholds on the log-odds. ``trace_beams`` is the pure ray tracer; ``OccupancyGrid`` owns the
counts and is mutated only through ``integrate``; ``SharedMap`` is the grid with what its
replicas were sent of it (numbered map updates, and the snapshot a late joiner asks for).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.config import MapConfig
from common.grid import Cell, GridGeometry
from common.messages import COORDINATOR, MapSnapshot, MapUpdate, ObstacleReport

SAMPLES_PER_CELL = 2  # points sampled per cell length along each beam
ONE = np.uint32(1)


def trace_beams(geometry: GridGeometry, origin_xy: Sequence[float] | np.ndarray,
                ends_xy: np.ndarray,
                hits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cells hit, cells passed through) as flat indices inside the area: the end cell of every
    beam that hit (unique), and each beam's cells before its end, once per beam (a cell crossed
    by several beams appears once for each), leaving out the cells this sweep hit."""
    origin = np.asarray(origin_xy, float)[:2]
    ends = np.asarray(ends_xy, float).reshape(-1, 2)
    hits = np.asarray(hits, bool)
    hit_cells = geometry.index_of(ends[hits])
    hit_cells = np.unique(hit_cells[hit_cells >= 0])
    step = geometry.resolution_m / SAMPLES_PER_CELL
    lengths = np.linalg.norm(ends - origin, axis=1)
    # free space stops half a cell before a hit; a beam that hit nothing is free to its end
    stop = np.where(hits, np.maximum(lengths - geometry.resolution_m / 2, 0.0), lengths)
    counts = np.ceil(stop / step).astype(np.int64)
    beam = np.repeat(np.arange(len(ends)), counts)
    t = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)) * step
    direction = (ends - origin) / np.maximum(lengths, 1e-12)[:, None]
    cells = geometry.index_of(origin + direction[beam] * t[:, None])
    # samples run along each beam in order: a cell repeats only in consecutive samples
    new = np.ones(len(cells), bool)
    new[1:] = (cells[1:] != cells[:-1]) | (beam[1:] != beam[:-1])
    passed = cells[new & (cells >= 0)]
    if len(hit_cells):
        passed = passed[~np.isin(passed, hit_cells)]
    return hit_cells, passed


class OccupancyGrid:
    """Hit and miss counts over ``geometry``; states per ``MapConfig`` thresholds."""

    def __init__(self, geometry: GridGeometry, params: MapConfig) -> None:
        self.geometry = geometry
        self.params = params
        self.hits = np.zeros(geometry.size, np.uint32)
        self.misses = np.zeros(geometry.size, np.uint32)

    def integrate(self, hit_cells: np.ndarray, passed_cells: np.ndarray) -> None:
        """Count one sweep: a hit for each of ``hit_cells``, a miss for each entry of
        ``passed_cells`` (repeats count again)."""
        np.add.at(self.hits, hit_cells, ONE)  # a uint32 one keeps add.at on its fast path
        np.add.at(self.misses, passed_cells, ONE)

    def log_odds(self, cells: np.ndarray | slice = slice(None)) -> np.ndarray:
        p = self.params
        value = (self.hits[cells].astype(np.float64) * p.log_odds_hit
                 + self.misses[cells].astype(np.float64) * p.log_odds_miss)
        return np.clip(value, p.log_odds_min, p.log_odds_max)

    def states(self, cells: np.ndarray | slice = slice(None)) -> np.ndarray:
        """``Cell`` state (uint8) of each cell."""
        value = self.log_odds(cells)
        seen = (self.hits[cells] > 0) | (self.misses[cells] > 0)
        out = np.full(value.shape, Cell.UNKNOWN, np.uint8)
        out[seen & (value > self.params.occupied_above)] = Cell.OCCUPIED
        out[seen & (value < self.params.free_below)] = Cell.FREE
        return out


@dataclass
class SharedMap:
    """The coordinator's map ``grid`` and what its replicas hold: the ``published`` state of
    each cell as of map update ``seq``; ``update_bytes`` counts the cell and state bytes sent.
    ``dirty`` marks the cells merged into since the last update; it is derived, so a pickle (the
    journal's snapshot) leaves it out and an unpickled map rebuilds it."""

    grid: OccupancyGrid
    published: np.ndarray
    seq: int = 0
    update_bytes: int = 0
    dirty: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.resync()

    @classmethod
    def empty(cls, geometry: GridGeometry, params: MapConfig) -> SharedMap:
        grid = OccupancyGrid(geometry, params)
        return cls(grid, grid.states())

    @property
    def geometry(self) -> GridGeometry:
        return self.grid.geometry

    def merge(self, report: ObstacleReport) -> None:
        """Count the beams of one (valid) obstacle report."""
        hit, passed = trace_beams(self.geometry, report.origin, report.end_array,
                                  report.hit_array)
        self.grid.integrate(hit, passed)
        self.dirty[hit] = True
        self.dirty[passed] = True

    def take_update(self, sim_time: float) -> MapUpdate | None:
        """The next map update at ``sim_time`` [s]: the cells whose state changed since the
        last one, now counted as published (None, and nothing counted, if none changed)."""
        cells = np.flatnonzero(self.dirty)
        self.dirty[cells] = False
        now = self.grid.states(cells)
        changed = now != self.published[cells]
        if not changed.any():
            return None
        cells, now = cells[changed], now[changed]
        self.published[cells] = now
        self.seq += 1
        update = MapUpdate(COORDINATOR, self.seq, sim_time, cells.astype("<u4").tobytes(),
                           now.astype(np.uint8).tobytes())
        self.update_bytes += len(update.cells) + len(update.states)
        return update

    def apply(self, update: MapUpdate) -> None:
        """Take an update this map sent before (replayed from the journal) as published."""
        self.published[update.cell_array] = update.state_array
        self.seq = update.seq

    def resync(self) -> None:
        """Mark dirty exactly the cells whose state the replicas lack."""
        self.dirty = self.grid.states() != self.published

    def snapshot(self) -> MapSnapshot:
        """The whole published map, as of update ``seq``."""
        ny, nx = self.geometry.shape
        return MapSnapshot(COORDINATOR, self.seq, nx, ny, self.geometry.resolution_m,
                           zlib.compress(self.published.tobytes(), 6))

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        del state["dirty"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.resync()
