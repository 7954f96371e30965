"""The coordinator process: merges every drone's obstacle reports into the shared map,
publishes the changed cells at a bounded rate and answers snapshot queries.

Its clock is the simulation's: the newest ``sim_time`` seen in a report.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
import zlib
from collections import Counter
from pathlib import Path

import numpy as np

from common.bus import Bus
from common.config import MissionConfig
from common.files import write_json
from common.grid import GridGeometry
from common.inbox import drain
from common.messages import EventKind, MapSnapshot, MapUpdate, ObstacleReport, WorldEvent
from coordinator.mapping import OccupancyGrid, trace_beams

log = logging.getLogger(__name__)
EDGE_MARGIN_M = 1.0  # a sensor origin may lie this far outside the area
RANGE_MARGIN_M = 0.5  # a beam end may lie this far beyond the lidar's range


def report_problem(cfg: MissionConfig, report: ObstacleReport) -> str | None:
    """Why ``report`` must not touch the map, or None if it may."""
    x, y, z = report.origin
    if not (-EDGE_MARGIN_M <= x <= cfg.forest.width_m + EDGE_MARGIN_M
            and -EDGE_MARGIN_M <= y <= cfg.forest.height_m + EDGE_MARGIN_M and 0 <= z <= 1000):
        return f"sensor origin {report.origin} is outside the area"
    ends = report.end_array
    if len(ends) > cfg.map.max_report_points:
        return f"{len(ends)} beams, more than {cfg.map.max_report_points}"
    if len(ends):
        reach = float(np.max(np.hypot(ends[:, 0] - x, ends[:, 1] - y)))
        if reach > cfg.sensors.lidar_range_m + RANGE_MARGIN_M:
            return f"a beam ends {reach:.1f} m from its origin, beyond the lidar's range"
    return None


class CoordinatorNode:
    """Owns the shared map of mission ``cfg``."""

    def __init__(self, cfg: MissionConfig, bus: Bus, run_dir: Path | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.run_dir = run_dir
        self.geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m,
                                     cfg.map.resolution_m)
        self.grid = OccupancyGrid(self.geometry, cfg.map)
        self.published = self.grid.states()  # what the replicas hold
        self._dirty = np.zeros(self.geometry.size, bool)
        self.seq = 0
        self.sim_time = 0.0
        self._next_update = 0.0
        self.reports: Counter[str] = Counter()
        self.update_bytes = 0
        self.merge_s: list[float] = []
        self.world_stopped = False
        self._last_report: dict[str, float] = {}
        self._inbox: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        keys = bus.keys
        bus.subscribe(keys.all_drones("obstacles"), ObstacleReport,
                      lambda key, m: self._inbox.put(("report", key, m)))
        bus.subscribe(keys.world_event, WorldEvent, lambda key, m: self._inbox.put(("event", m)))
        self._updates = bus.publisher(keys.map_update)
        self._snapshots = bus.serve(keys.map_snapshot)
        self._token = bus.declare_token("coordinator", "coordinator")

    def merge(self, report: ObstacleReport) -> bool:
        """Validate and merge one report; False (counted and logged) if it was refused."""
        key = self.bus.keys.drone_obstacles(report.sender)
        problem = report_problem(self.cfg, report)
        if problem is None and report.sim_time < self._last_report.get(report.sender, -1.0):
            problem = f"sim time {report.sim_time} is older than this drone's last report"
        if problem is not None:
            self.bus.reject("obstacles", key, problem)
            return False
        t0 = time.perf_counter()
        hit, passed = trace_beams(self.geometry, report.origin, report.end_array,
                                  report.hit_array)
        self.grid.integrate(hit, passed)
        self._dirty[hit] = True
        self._dirty[passed] = True
        self.merge_s.append(time.perf_counter() - t0)
        self.reports[report.sender] += 1
        self._last_report[report.sender] = report.sim_time
        self.sim_time = max(self.sim_time, report.sim_time)
        return True

    def publish_update(self) -> MapUpdate | None:
        """Publish the cells whose state changed since the last update (None if none did)."""
        cells = np.flatnonzero(self._dirty)
        self._dirty[cells] = False
        now = self.grid.states(cells)
        changed = now != self.published[cells]
        if not changed.any():
            return None
        cells, now = cells[changed], now[changed]
        self.published[cells] = now
        self.seq += 1
        update = MapUpdate("coordinator", self.seq, self.sim_time,
                           cells.astype("<u4").tobytes(), now.astype(np.uint8).tobytes())
        self.update_bytes += len(update.cells) + len(update.states)
        self._updates.put(update)
        return update

    def snapshot(self) -> MapSnapshot:
        ny, nx = self.geometry.shape
        return MapSnapshot("coordinator", self.seq, nx, ny, self.geometry.resolution_m,
                           zlib.compress(self.published.tobytes(), 6))

    def step(self, timeout: float = 0.05) -> None:
        """Merge what arrived, publish an update when due, answer snapshot queries."""
        for item in drain(self._inbox, timeout):
            if item[0] == "report":
                self.merge(item[2])
            elif item[1].kind == EventKind.STOPPED:
                self.world_stopped = True
        due = self.sim_time >= self._next_update or self.world_stopped
        if due and self.publish_update() is not None:
            self._next_update = self.sim_time + 1.0 / self.cfg.map.update_hz
        self._snapshots.answer(lambda _params: self.snapshot())

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set() and not self.world_stopped:
            self.step()
        self.step(0.0)
        if self.run_dir is not None:
            self.write_map(self.run_dir / "map.npz")
            write_json(self.run_dir / "coordinator_results.json", self.results())

    def write_map(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, hits=self.grid.hits, misses=self.grid.misses,
                            states=self.grid.states(), shape=np.array(self.geometry.shape),
                            resolution=self.geometry.resolution_m)
        tmp.replace(path)

    def results(self) -> dict:
        merge_ms = sorted(1e3 * s for s in self.merge_s)
        return {"sim_time_s": self.sim_time, "reports": dict(self.reports),
                "map_updates": self.seq, "map_update_bytes": self.update_bytes,
                "merge_ms_median": merge_ms[len(merge_ms) // 2] if merge_ms else math.nan,
                "bus_dropped": dict(self.bus.dropped)}
