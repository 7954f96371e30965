"""The coordinator process: merges every drone's obstacle reports into the shared map,
publishes the changed cells at a bounded rate and answers snapshot queries; with dispatch on,
also runs the mission: waits for the scouts, splits the coverage grid among them, follows their
progress, judges which cells are reachable, sends them home and ends the mission.

Its clock is the simulation's: the newest ``sim_time`` seen in a report or status.
"""

from __future__ import annotations

import logging
import math
import pickle
import queue
import shutil
import threading
import time
import zlib
from collections import Counter
from pathlib import Path

import numpy as np

from common.bus import Bus
from common.config import MissionConfig
from common.files import write_json
from common.grid import CellStatus, GridGeometry
from common.inbox import drain
from common.layout import BASE_XY, launch_positions
from common.messages import (
    AgentStatus,
    EventKind,
    MapSnapshot,
    MapUpdate,
    MissionPhase,
    MissionStatus,
    ObstacleReport,
    PersonReport,
    WorldEvent,
)
from common.occupancy import blocked_from_map
from coordinator.coverage import Coverage
from coordinator.dispatch import Dispatcher
from coordinator.journal import Journal, recover
from coordinator.mapping import OccupancyGrid, trace_beams

log = logging.getLogger(__name__)
EDGE_MARGIN_M = 1.0  # a sensor origin may lie this far outside the area
RANGE_MARGIN_M = 0.5  # a beam end may lie this far beyond the lidar's range
STATUS_EVERY_S = 0.5  # sim s between mission status messages
REACH_EVERY_S = 1.0  # sim s between judgements of which cells are reachable
PROGRESS_EVERY_S = 5.0  # sim s between progress lines in the log
JOURNALED = ("grid", "published", "seq", "sim_time", "reports", "_last_report", "update_bytes",
             "dispatcher", "_next_reach", "_ticked_at")  # the state a snapshot holds
FINAL_GRACE_S = 5.0  # wall s the final status is repeated while waiting for the world to stop
SNAPSHOT_EVERY_S = 5.0  # wall s between snapshots of the journal
WORLD_GRACE_S = 1.0  # wall s the world's token may be gone before its stop event arrives
CLOCK_JUMP_S = 10.0  # sim s a message may lie ahead of the coordinator's clock, plus...
MAX_RTF = 1000.0  # ...this many sim s per wall s since the clock last moved (the config's top)
RECOVERY_GRACE_S = 3.0  # wall s after a restart before absent drones count as lost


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
    """Owns the shared map of mission ``cfg`` and, if ``dispatch``, runs its coverage."""

    def __init__(self, cfg: MissionConfig, bus: Bus, run_dir: Path | None = None,
                 dispatch: bool = True, journal: Path | None = None,
                 recover: bool = False) -> None:
        self.cfg = cfg
        self.dispatch = dispatch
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
        self._ticked_at = time.time()  # wall time [s, epoch] the clock last moved
        self._last_report: dict[str, float] = {}
        self._inbox: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        keys = bus.keys
        bus.subscribe(keys.all_drones("obstacles"), ObstacleReport,
                      lambda key, m: self._inbox.put(("report", key, m)))
        bus.subscribe(keys.world_event, WorldEvent, lambda key, m: self._inbox.put(("event", m)))
        homes = {d: (p[0], p[1]) for d, p in zip(cfg.all_drone_ids, launch_positions(cfg))}
        self.coverage = Coverage.for_mission(cfg)
        self.dispatcher = Dispatcher(cfg, self.coverage, homes)
        self.present: set[str] = set()
        self._started_wall = time.monotonic()
        self._next_status = 0.0
        self._next_progress = 0.0
        self._next_reach = REACH_EVERY_S
        self._status_pub = bus.publisher(keys.mission_status)
        self._tasks = {d: bus.publisher(keys.drone_task(d)) for d in cfg.all_drone_ids}
        self._events = bus.publisher(keys.mission_event)
        if dispatch:
            bus.subscribe(keys.all_drones("status"), AgentStatus,
                          lambda key, m: self._inbox.put(("status", key, m)))
            bus.subscribe(keys.all_drones("person"), PersonReport,
                          lambda key, m: self._inbox.put(("person", key, m)))
            bus.watch_alive(keys.all_alive("agent"),
                            lambda node, up: self._inbox.put(("alive", node, up)))
        self._updates = bus.publisher(keys.map_update)
        self.journal: Journal | None = None
        self.recovered: dict[str, int] = {}
        if journal is not None:
            if recover:
                self.recovered = self._recover(journal)
            elif journal.exists():
                shutil.rmtree(journal)
            self.journal = Journal(journal)
            self.journal.snapshot(self._state())  # a clean base (and log) for this run
            self._next_snapshot = time.monotonic() + SNAPSHOT_EVERY_S
        self._mission_blob = pickle.dumps(self.dispatcher) if self.journal else b""
        self._snapshots = bus.serve(keys.map_snapshot)
        # wall time the world's token vanished; after a restart, until the world's shows up
        self.world_gone_at: float | None = time.monotonic() + RECOVERY_GRACE_S \
            if recover else None
        self._recovered_at = time.monotonic() if recover else None
        bus.watch_alive(keys.all_alive("world"), lambda _id, up: self._inbox.put(("world", up)))
        self._token = bus.declare_token("coordinator", "coordinator")

    def merge(self, report: ObstacleReport) -> bool:
        """Validate and merge one report; False (counted and logged) if it was refused."""
        key = self.bus.keys.drone_obstacles(report.sender)
        problem = ("no such drone in this mission" if report.sender not in self.cfg.all_drone_ids
                   else report_problem(self.cfg, report)
                   or self.time_problem(report.frame, report.sim_time))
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
        self._tick(report.sim_time)
        if self.journal is not None:
            self.journal.append("report", report)
        return True

    def time_problem(self, frame: int, sim_time: float) -> str | None:
        """Why a message of control frame ``frame`` at ``sim_time`` [s] cannot be from this
        mission now (None if it can): its time must be its frame's, within the mission's
        limit, and no further ahead of the coordinator's clock than the sim can have run since
        the clock last moved (``CLOCK_JUMP_S`` plus ``MAX_RTF`` times the wall time since), so
        that no pause of the traffic, and no restart, ever locks genuine messages out."""
        dt = 1.0 / self.cfg.sim.frame_hz
        if abs(sim_time - frame * dt) > dt / 2:
            return f"sim time {sim_time} s is not that of frame {frame}"
        if sim_time > self.cfg.sim.max_sim_time_s + dt:
            return f"sim time {sim_time} s is beyond the mission's {self.cfg.sim.max_sim_time_s} s"
        reach = self.sim_time + CLOCK_JUMP_S + MAX_RTF * max(time.time() - self._ticked_at, 0.0)
        if sim_time > reach:
            return f"sim time {sim_time} s is far ahead of the mission's {self.sim_time:.2f} s"
        return None

    def _tick(self, sim_time: float) -> None:
        """Move the clock on to a valid message's sim time [s]."""
        if sim_time > self.sim_time:
            self.sim_time, self._ticked_at = sim_time, time.time()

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
        if self.journal is not None:  # ahead of the update: replicas never run ahead of it
            self.journal.append("update", update)
            self.journal.commit()
        self._updates.put(update)
        return update

    def snapshot(self) -> MapSnapshot:
        ny, nx = self.geometry.shape
        return MapSnapshot("coordinator", self.seq, nx, ny, self.geometry.resolution_m,
                           zlib.compress(self.published.tobytes(), 6))

    def step(self, timeout: float = 0.05) -> None:
        """Merge what arrived, publish an update when due, answer snapshot queries, move the
        mission on."""
        for item in drain(self._inbox, timeout):
            if item[0] == "report":
                self.merge(item[2])
            elif item[0] == "status":
                self._on_status(item[1], item[2])
            elif item[0] == "person":
                self._on_person(item[1], item[2])
            elif item[0] == "alive":
                self._on_alive(item[1], item[2])
            elif item[0] == "world":
                self.world_gone_at = None if item[1] else time.monotonic()
            else:
                self._on_world_event(item[1])
        due = self.sim_time >= self._next_update or self.world_stopped
        if due and self.publish_update() is not None:
            self._next_update = self.sim_time + 1.0 / self.cfg.map.update_hz
        self._snapshots.answer(lambda _params: self.snapshot())
        if self.dispatch:
            self._run_mission()
        if self.journal is not None:
            self.journal.commit()
            if time.monotonic() >= self._next_snapshot:
                self._next_snapshot = time.monotonic() + SNAPSHOT_EVERY_S
                self.journal.snapshot(self._state())

    def _on_world_event(self, event: WorldEvent) -> None:
        """A stalled agent (the world stopped waiting for it) counts as lost until it answers
        again; then it is given work anew (its old assignment stays fenced off)."""
        key = self.bus.keys.world_event
        if event.drone_id and event.drone_id not in self.cfg.all_drone_ids:
            self.bus.reject("world_event", key, f"no drone {event.drone_id!r} in this mission")
            return
        if problem := self.time_problem(event.frame, event.sim_time):
            self.bus.reject("world_event", key, problem)
            return
        self._tick(event.sim_time)
        if event.kind == EventKind.STOPPED:
            self.world_stopped = True
        if not self.dispatch or self.dispatcher.phase is MissionPhase.WAITING:
            return
        if event.kind == EventKind.AGENT_SILENT:
            log.warning("agent %s stalled: %s", event.drone_id, event.detail)
            self.dispatcher.drone_lost(event.drone_id, event.sim_time)
        elif event.kind == EventKind.AGENT_BACK:
            self.dispatcher.drone_back(event.drone_id, event.sim_time)

    def _on_alive(self, drone: str, up: bool) -> None:
        if up:
            self.present.add(drone)
            return
        self.present.discard(drone)
        if self.dispatcher.phase is not MissionPhase.WAITING:
            log.warning("agent %s is gone (liveliness token withdrawn)", drone)
            self.dispatcher.drone_lost(drone, self.sim_time)

    def _on_person(self, key: str, report: PersonReport) -> None:
        x, y, z = report.position
        w, h, m = self.cfg.forest.width_m, self.cfg.forest.height_m, EDGE_MARGIN_M
        if report.sender not in self.cfg.all_drone_ids:
            self.bus.reject("person", key, "no such drone in this mission")
        elif not (-m <= x <= w + m and -m <= y <= h + m and -m <= z <= 10 * m):
            self.bus.reject("person", key, f"position {report.position} is outside the area")
        elif problem := self.time_problem(report.frame, report.sim_time):
            self.bus.reject("person", key, problem)
        elif self.dispatcher.phase.final or self.dispatcher.phase is MissionPhase.WAITING:
            return
        else:
            self._tick(report.sim_time)
            self.dispatcher.on_person(report, self.sim_time)

    def _on_status(self, key: str, status: AgentStatus) -> None:
        if status.sender not in self.cfg.all_drone_ids:
            self.bus.reject("status", key, "no such drone in this mission")
            return
        if problem := self.time_problem(status.frame, status.sim_time):
            self.bus.reject("status", key, problem)
            return
        self._tick(status.sim_time)
        self.dispatcher.on_status(status, self.sim_time)

    def _run_mission(self) -> None:
        d, t = self.dispatcher, self.sim_time
        before = d.phase
        if self._recovered_at is not None and \
                time.monotonic() - self._recovered_at > RECOVERY_GRACE_S:
            self._recovered_at = None  # whoever died while it was gone left no token behind
            for drone in self.cfg.all_drone_ids:
                if drone not in self.present and d.phase is not MissionPhase.WAITING:
                    log.warning("agent %s did not come back while the coordinator was gone",
                                drone)
                    d.drone_lost(drone, t)
        if d.phase is MissionPhase.WAITING:
            scouts = [x for x in self.cfg.drone_ids if x in self.present]
            late = time.monotonic() - self._started_wall > self.cfg.sim.startup_timeout_s
            if len(scouts) == len(self.cfg.drone_ids) or (late and scouts):
                if len(scouts) < len(self.cfg.drone_ids):
                    log.warning("starting with scouts %s only", scouts)
                d.start(t, scouts)
        elif not d.phase.final:
            if t >= self._next_reach:
                self._next_reach = t + REACH_EVERY_S
                self._judge_reachability(t)
            d.tick(t)
        tasks, events = d.take_outbox(), d.take_events()
        self._journal_mission()  # ahead of the tasks it sent: they are never sent twice anew
        for task in tasks:
            self._tasks[task.drone_id].put(task)
        for event in events:
            self._events.put(event)
        if d.phase is not before or t >= self._next_status or d.phase.final:
            self._next_status = t + STATUS_EVERY_S
            status = self.mission_status()
            self._status_pub.put(status)
            if d.phase is not before or t >= self._next_progress:
                self._next_progress = t + PROGRESS_EVERY_S
                log.info("progress: %s at %.1f s sim, %d/%d cells scanned, %d unreachable%s",
                         status.phase, t, status.cells_scanned, status.cells_total,
                         status.cells_unreachable, f" ({d.detail})" if d.detail else "")

    def _judge_reachability(self, t: float) -> None:
        blocked = blocked_from_map(self.geometry, self.published, self.cfg.planning.inflation_m)
        flags = np.frombuffer(blocked.flags, np.uint8).reshape(self.geometry.shape).astype(bool)
        found, moved = self.coverage.judge_reachability(self.geometry, flags, BASE_XY)
        for flat, why in found:
            log.info("cell %s unreachable: %s", self.coverage.cell_id(flat), why)
            self.dispatcher.cell_unreachable(t, flat, why)
        for flat in moved:
            log.info("cell %s: waypoint moved to %s, the nearest ground joined to the base",
                     self.coverage.cell_id(flat), self.coverage.moved[flat])
        if found or moved:
            self.dispatcher.drop_unreachable(t, moved)

    def mission_status(self) -> MissionStatus:
        c, d = self.coverage, self.dispatcher
        by = Counter(c.scanned_by.values())
        served = sum(not p.status.open for p in d.persons)
        return MissionStatus("coordinator", self.sim_time, d.phase.value, c.total,
                             c.count(CellStatus.SCANNED), c.count(CellStatus.UNREACHABLE),
                             d.detail, c.status.tobytes(), tuple(d.scouts),
                             tuple(by.get(s, 0) for s in d.scouts), len(d.persons), served,
                             sum(self.bus.dropped.values()))

    def run(self, stop: threading.Event) -> bool:
        """Until the world stops (or ``stop``); with dispatch, the mission's end stops the world:
        the final status is repeated until it has (at most ``FINAL_GRACE_S``). True when the
        world vanished instead (its token gone for ``WORLD_GRACE_S`` without a stop): the
        mission is aborted."""
        final_since = None
        lost = False
        while not stop.is_set() and not self.world_stopped:
            self.step()
            gone = self.world_gone_at
            if gone is not None and time.monotonic() - gone > WORLD_GRACE_S:
                lost = True
                why = (f"the world process is gone (its liveliness token vanished at "
                       f"{self.sim_time:.1f} s sim)")
                log.error("%s: aborting the mission", why)
                self.dispatcher.abort(why)
                break
            if self.dispatcher.phase.final:
                final_since = final_since or time.monotonic()
                if time.monotonic() - final_since > FINAL_GRACE_S:
                    log.warning("the world did not stop after the mission ended")
                    break
        self.step(0.0)
        if self.journal is not None:
            self.journal.close()
        if self.run_dir is not None:
            self.write_map(self.run_dir / "map.npz")
            write_json(self.run_dir / "coordinator_results.json", self.results())
        return lost

    def _journal_mission(self) -> None:
        """Log the mission state (coverage, assignments, persons) when it changed."""
        if self.journal is None:
            return
        blob = pickle.dumps(self.dispatcher, protocol=pickle.HIGHEST_PROTOCOL)
        if blob != self._mission_blob:
            self._mission_blob = blob
            self.journal.append("mission", blob)
            self.journal.commit()

    def _state(self) -> dict:
        """Everything the journal keeps (the dispatcher holds the coverage grid)."""
        return {name: getattr(self, name) for name in JOURNALED}

    def _recover(self, folder: Path) -> dict[str, int]:
        """Take up the state the journal in ``folder`` kept: the newest snapshot, then every
        whole record logged after it, in order."""
        state, records = recover(folder)
        for name, value in (state or {}).items():
            setattr(self, name, value)
        ticked_at = self._ticked_at  # the snapshot's: replaying the log below moves it
        counts: Counter[str] = Counter()
        for kind, data in records:
            counts[kind] += 1
            if kind == "report":
                self.merge(data)
            elif kind == "update":
                cells = data.cell_array
                self.published[cells] = data.state_array
                self.seq = data.seq
            elif kind == "mission":
                self.dispatcher = pickle.loads(data)
        self.coverage = self.dispatcher.coverage
        self._ticked_at = ticked_at  # the sim ran on since: the snapshot's wall time bounds it
        self._dirty[:] = self.grid.states() != self.published  # what the replicas lack
        d = self.dispatcher
        log.warning("recovered from the journal (%s snapshot, %s): phase %s at %.1f s sim, map "
                    "update %d, %d/%d cells scanned, %d persons", "a" if state else "no",
                    dict(counts) or "no records", d.phase.value, self.sim_time, self.seq,
                    self.coverage.count(CellStatus.SCANNED), self.coverage.total,
                    len(d.persons))
        return {"snapshot": int(state is not None), **counts}

    def write_map(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, hits=self.grid.hits, misses=self.grid.misses,
                            states=self.grid.states(), shape=np.array(self.geometry.shape),
                            resolution=self.geometry.resolution_m)
        tmp.replace(path)

    def results(self) -> dict:
        merge_ms = sorted(1e3 * s for s in self.merge_s)
        out = {"sim_time_s": self.sim_time, "reports": dict(self.reports),
               "map_updates": self.seq, "map_update_bytes": self.update_bytes,
               "merge_ms_median": merge_ms[len(merge_ms) // 2] if merge_ms else math.nan,
               "bus_dropped": dict(self.bus.dropped), "bus_sent": dict(self.bus.sent),
               "journal": {"records": self.journal.records if self.journal else 0,
                           "recovered": self.recovered}}
        if self.dispatch:
            out["mission"] = self.mission_record()
        return out

    def mission_record(self) -> dict:
        """The coverage mission as the coordinator saw it, for the report."""
        d, c = self.dispatcher, self.coverage
        final = d.phase.final
        return {"outcome": d.phase.value if final else MissionPhase.ABORTED.value,
                "reason": d.detail if final else f"stopped in phase {d.phase.value}",
                "allocator": self.cfg.coverage.allocator,
                "coverage_time_s": d.coverage_time_s,
                "cell_m": self.cfg.coverage.cell_m, "speed_mps": self.cfg.coverage.speed_mps,
                "inflation_m": self.cfg.planning.inflation_m,
                "rescue_arrive_m": self.cfg.rescue.arrive_radius_m,
                "grid": [c.geometry.nx, c.geometry.ny],
                "cells_total": c.total, "cells_scanned": c.count(CellStatus.SCANNED),
                "cells_unreachable": c.count(CellStatus.UNREACHABLE),
                "unreachable": {str(list(c.cell_id(f))): why for f, why in c.reasons.items()},
                "persons": [p.record() for p in d.persons],
                "rescue_order": d.rescue_order,
                "rescuers": {tr.drone_id: {"altitude_m": tr.altitude, "tasks": tr.assignment,
                                           "lost": tr.lost}
                             for tr in d.rescuers.values() if tr.drone_id not in d.scouts},
                "taken_over": d.taken_over,
                "drones": {tr.drone_id: {"altitude_m": tr.altitude,
                                         "cells_scanned": tr.cells_scanned,
                                         "tasks": tr.assignment, "lost": tr.lost,
                                         "tours": [[list(c.cell_id(f)) for f in tour]
                                                   for tour in d.tours[tr.drone_id]]}
                           for tr in map(d.track, d.scouts) if tr is not None}}
