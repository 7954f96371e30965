"""What the operator's dashboard knows, built from bus messages alone. Pure: no rich, no zenoh.

``DashboardState`` is fed decoded messages (``on_message``) and liveliness changes
(``on_alive``), each with the wall time [s, any monotonic origin] it arrived at; it never reads
a clock. Everything it shows is derived from those inputs: sim time [s], real-time factor,
coverage and its ETA, one ``DroneRow`` per configured drone (each followed by a
``coordinator.dashboard.drones.DroneTrack``), the shared map as a uint8
``common.grid.Cell`` grid, the persons found and a bounded log of event lines in sim-time
order.

Positions are metres in the world frame, origin at the base corner (0, 0), x east, y north.
"""

from __future__ import annotations

import bisect
import math
from collections import Counter, deque
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from common.config import MissionConfig
from common.grid import GridGeometry
from common.keys import AGENT_ROLE
from common.messages import (
    COORDINATOR,
    WORLD,
    AgentStatus,
    DroneState,
    EventKind,
    MapSnapshot,
    MapUpdate,
    MissionEvent,
    MissionEventKind,
    MissionPhase,
    MissionStatus,
    WorldEvent,
)
from common.replica import MapReplica
from coordinator.dashboard.drones import DroneRow, DroneTrack, Link, Role
from coordinator.dashboard.event_texts import cell_unreachable_text, lost_text, world_event_text
from coordinator.dashboard.separation import SeparationWatch

EVENT_LINES = 200
RTF_WINDOW_S = 10.0  # wall s over which the real-time factor is measured
RTF_SAMPLE_EVERY_S = 0.1  # wall s between (wall, sim) samples
SCAN_RATE_WINDOW_S = 30.0  # sim s over which the scan rate (for the ETA) is measured
MIN_RATE_SPAN_S = 2.0  # sim s of samples needed before a rate is given
PROCESS_ROLES = (WORLD, COORDINATOR)  # liveliness roles shown besides the agents'


class PersonStatus(StrEnum):
    FOUND = "found"
    DISPATCHED = "dispatched"
    SERVED = "served"
    UNREACHABLE = "unreachable"


@dataclass(frozen=True, slots=True)
class EventLine:
    """One line of the event log: ``sim_time`` [s], the ``kind`` (a ``MissionEventKind`` or
    ``EventKind`` value, ``"replanned"`` or ``"phase"``) and the text."""

    sim_time: float
    kind: str
    text: str


@dataclass(slots=True)
class PersonMark:
    """A person the coordinator announced, at ``xy`` [m; world]."""

    person: int
    xy: tuple[float, float]
    status: PersonStatus = PersonStatus.FOUND


@dataclass
class DashboardState:
    """The dashboard's model of mission ``cfg``; feed it with ``on_message`` and ``on_alive``."""

    cfg: MissionConfig
    event_lines: int = EVENT_LINES
    sim_time: float = field(default=0.0, init=False)
    first_wall_s: float | None = field(default=None, init=False)
    phase: str | None = field(default=None, init=False)
    status: MissionStatus | None = field(default=None, init=False)
    finished_wall_s: float | None = field(default=None, init=False)  # final phase or world stop
    world_stopped: bool = field(default=False, init=False)
    bus_rejects: int = field(default=0, init=False)  # set by the process from ``Bus.dropped``
    ignored: Counter[str] = field(default_factory=Counter, init=False)  # messages, by reason
    messages: int = field(default=0, init=False)
    processes: dict[str, bool] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        cfg = self.cfg
        self.map_geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m,
                                         cfg.map.resolution_m)
        self.cell_geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m,
                                          cfg.coverage.cell_m)
        self.map = MapReplica(self.map_geometry)
        self.drones: dict[str, DroneTrack] = {}
        for role, ids in ((Role.SCOUT, cfg.drone_ids), (Role.RESCUE, cfg.rescuer_ids)):
            for i, d in enumerate(ids):
                self.drones[d] = DroneTrack.of(d, role, i)
        self.events: list[EventLine] = []  # in sim-time order, the last ``event_lines``
        self.persons: dict[int, PersonMark] = {}
        self.separation = SeparationWatch()
        self.drone_cells: dict[str, int] = {}
        self._rtf_samples: deque[tuple[float, float]] = deque()
        self._scan_samples: deque[tuple[float, int]] = deque()
        self._handlers: dict[type, Any] = {
            DroneState: self._on_state, AgentStatus: self._on_status,
            MissionStatus: self._on_mission_status, MissionEvent: self._on_mission_event,
            MapUpdate: self._on_map_update, MapSnapshot: self._on_map_snapshot,
            WorldEvent: self._on_world_event}

    # ---- inputs

    def on_message(self, key: str, msg: object, wall_s: float) -> None:
        """Take one decoded message that arrived on ``key`` at ``wall_s``."""
        handler = self._handlers.get(type(msg))
        if handler is None:
            self.ignored[f"type {type(msg).__name__}"] += 1
            return
        if self.first_wall_s is None:
            self.first_wall_s = wall_s
        self.messages += 1
        handler(msg, wall_s)

    def on_alive(self, role: str, node_id: str, present: bool, wall_s: float) -> None:
        """A liveliness token ``alive/<role>/<node_id>`` appeared (``present``) or went away."""
        if role != AGENT_ROLE:
            if self.processes.get(role) and not present:
                self._log(self.sim_time, "link",
                          f"{role} gone" if node_id == role else f"{role} {node_id} gone")
            self.processes[role] = present
            return
        track = self.drones.get(node_id)
        if track is None:
            self.ignored["unknown drone"] += 1
            return
        if track.token and not present:
            ended = self.is_final or self.world_stopped
            self._log(self.sim_time, "link",
                      f"{node_id} left" if ended else f"{node_id}: liveliness token withdrawn")
        track.token = present

    # ---- derived

    @property
    def is_final(self) -> bool:
        return self.phase is not None and MissionPhase(self.phase).final

    def wall_elapsed(self, now_wall_s: float) -> float:
        """Wall s since the first message (0 before it)."""
        return 0.0 if self.first_wall_s is None else max(0.0, now_wall_s - self.first_wall_s)

    def rtf(self, now_wall_s: float) -> float | None:
        """Sim s per wall s over the last ``RTF_WINDOW_S`` wall s up to ``now_wall_s`` (it
        falls to 0 when the simulation stops); None until the samples span 0.5 wall s."""
        samples = self._rtf_samples
        if len(samples) < 2 or samples[-1][0] - samples[0][0] < 0.5:
            return None
        since = now_wall_s - RTF_WINDOW_S
        anchor = samples[-1]
        for sample in samples:
            if sample[0] >= since:
                anchor = sample
                break
        span = now_wall_s - anchor[0]
        if span <= 0:
            return None
        return max(0.0, self.sim_time - anchor[1]) / span

    @property
    def reachable_cells(self) -> int | None:
        s = self.status
        return None if s is None else s.cells_total - s.cells_unreachable

    def coverage(self) -> float | None:
        """Scanned share of the reachable cells (0..1); None before a mission status."""
        s, reachable = self.status, self.reachable_cells
        if s is None or reachable is None:
            return None
        return 1.0 if reachable <= 0 else s.cells_scanned / reachable

    def scan_rate(self) -> float | None:
        """Cells scanned per sim s over the last ``SCAN_RATE_WINDOW_S``; None when too short."""
        if not self._scan_samples:
            return None
        t1, n1 = self._scan_samples[-1]
        t0, n0 = self._scan_samples[0]
        return None if t1 - t0 < MIN_RATE_SPAN_S else (n1 - n0) / (t1 - t0)

    def eta_sim_s(self) -> float | None:
        """Sim s until every reachable cell is scanned at the recent rate; 0 when done, None
        when unknown (no status, or no cell scanned lately)."""
        s, reachable = self.status, self.reachable_cells
        if s is None or reachable is None:
            return None
        left = reachable - s.cells_scanned
        if left <= 0:
            return 0.0
        rate = self.scan_rate()
        return None if not rate or rate <= 0 else left / rate

    def link(self, drone_id: str, now_wall_s: float) -> Link:
        return self.drones[drone_id].link(now_wall_s, self.is_final or self.world_stopped)

    def rows(self, now_wall_s: float) -> list[DroneRow]:
        """Every configured drone, scouts first, as of ``now_wall_s``."""
        ended = self.is_final or self.world_stopped
        rows = []
        for t in self.drones.values():
            cell = None if t.state is None else self.cell_of(*t.state.position[:2])
            done = self.drone_cells.get(t.drone_id) if t.role is Role.SCOUT else None
            rows.append(t.row(now_wall_s, ended, cell, done))
        return rows

    def airborne(self) -> int:
        """Drones flying: their agent reports an airborne mode (take-off to landing) and the
        world neither flies them on the failsafe nor landed them so."""
        return sum(1 for t in self.drones.values() if t.airborne)

    def in_failsafe(self) -> int:
        """Drones the world flies on its failsafe now (not landed yet)."""
        return sum(1 for t in self.drones.values() if t.failsafe)

    def dropped_by(self) -> dict[str, int]:
        """Invalid messages dropped so far, as the coordinator's and each agent's statuses say
        (each counts its own, per key, in the report's ``bus.dropped``)."""
        out = {COORDINATOR: self.status.dropped if self.status is not None else 0}
        out.update({d: t.status.dropped for d, t in self.drones.items() if t.status is not None})
        return out

    def persons_found_served(self) -> tuple[int, int]:
        if self.status is not None:
            return self.status.persons_found, self.status.persons_served
        served = sum(1 for p in self.persons.values() if p.status is PersonStatus.SERVED)
        return len(self.persons), served

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        """Coverage cell (column, row) containing (x, y) [m; world], None outside the area."""
        g = self.cell_geometry
        col, row = math.floor(x / g.resolution_m), math.floor(y / g.resolution_m)
        return (col, row) if 0 <= col < g.nx and 0 <= row < g.ny else None

    def cell_states(self) -> np.ndarray | None:
        """The coverage grid (rows along y, columns along x) of 0 pending, 1 scanned,
        2 unreachable, from the latest mission status."""
        if self.status is None:
            return None
        states = self.status.cell_array
        if len(states) != self.cell_geometry.size:
            return None
        return states.reshape(self.cell_geometry.shape)

    # ---- handlers

    def _advance(self, sim_time: float, wall_s: float) -> None:
        if sim_time <= self.sim_time:
            return
        self.sim_time = sim_time
        samples = self._rtf_samples
        if not samples or wall_s - samples[-1][0] >= RTF_SAMPLE_EVERY_S:
            samples.append((wall_s, sim_time))
            # keep one sample older than the window as the anchor of a window that starts
            # between samples
            while len(samples) > 2 and samples[1][0] < wall_s - RTF_WINDOW_S:
                samples.popleft()

    def _track(self, drone_id: str) -> DroneTrack | None:
        track = self.drones.get(drone_id)
        if track is None:
            self.ignored["unknown drone"] += 1
        return track

    def _on_state(self, msg: DroneState, wall_s: float) -> None:
        track = self._track(msg.drone_id)
        if track is not None and track.on_state(msg, wall_s):
            self._advance(msg.sim_time, wall_s)
            self.separation.on_state(msg)

    def _on_status(self, msg: AgentStatus, wall_s: float) -> None:
        track = self._track(msg.sender)
        if track is None:
            return
        if line := track.on_status(msg):
            self._log(msg.sim_time, "replanned", line)
        self._advance(msg.sim_time, wall_s)

    def _on_mission_status(self, msg: MissionStatus, wall_s: float) -> None:
        if self.phase != msg.phase:
            detail = f": {msg.detail}" if msg.detail else ""
            self._log(msg.sim_time, "phase", f"mission {msg.phase}{detail}")
            self.phase = msg.phase
        self.status = msg
        self.drone_cells = dict(zip(msg.drones, msg.drone_cells))
        if self.is_final and self.finished_wall_s is None:
            self.finished_wall_s = wall_s
        samples = self._scan_samples
        if samples and msg.sim_time < samples[-1][0]:
            samples.clear()  # a restarted coordinator
        samples.append((msg.sim_time, msg.cells_scanned))
        while len(samples) > 2 and samples[1][0] <= msg.sim_time - SCAN_RATE_WINDOW_S:
            samples.popleft()
        self._advance(msg.sim_time, wall_s)

    def _on_mission_event(self, msg: MissionEvent, wall_s: float) -> None:
        kind, d, p = msg.kind, msg.drone_id, msg.person
        x, y = msg.position[0], msg.position[1]
        mark = self.persons.get(p) if p else None
        if p and mark is None and kind != MissionEventKind.CELL_UNREACHABLE:
            mark = self.persons[p] = PersonMark(p, (x, y))
        if kind == MissionEventKind.PERSON_FOUND:
            text = f"person {p} found by {d} at ({x:.1f}, {y:.1f})"
        elif kind == MissionEventKind.RESCUE_DISPATCHED:
            text = f"{d} dispatched to person {p}"
            if mark is not None:
                mark.status = PersonStatus.DISPATCHED
            track = self.drones.get(d)
            if track is not None and track.role is Role.SCOUT:
                track.rescuing = True
        elif kind == MissionEventKind.RELIEF_DELIVERED:
            text = f"relief delivered to person {p} by {d}"
            if mark is not None:
                mark.status = PersonStatus.SERVED
        elif kind == MissionEventKind.PERSON_UNREACHABLE:
            text = f"person {p} unreachable for {d}: {msg.detail}"
            if mark is not None:
                mark.status = PersonStatus.UNREACHABLE
        elif kind == MissionEventKind.DRONE_LOST:
            lost = self.drones.get(d)
            role = lost.role_name if lost is not None else "drone"
            text = lost_text(msg.detail, d, role)
            if mark is not None and mark.status is PersonStatus.DISPATCHED:
                mark.status = PersonStatus.FOUND  # it waits for another rescue drone
        else:
            text = cell_unreachable_text(msg.detail, self.cell_of(x, y))
        self._log(msg.sim_time, kind, text)
        self._advance(msg.sim_time, wall_s)

    def _on_world_event(self, msg: WorldEvent, wall_s: float) -> None:
        kind, d = msg.kind, msg.drone_id
        track = self.drones.get(d) if d else None
        if d and track is None:
            self.ignored["unknown drone"] += 1
            return
        if track is not None and kind in (EventKind.AGENT_SILENT, EventKind.AGENT_BACK):
            track.silent = kind == EventKind.AGENT_SILENT
            if kind == EventKind.AGENT_BACK:
                track.landed = False  # it flies again under its agent
        if track is not None and kind == EventKind.FAILSAFE_LANDED:
            track.landed = True
        if kind == EventKind.STOPPED:
            self.world_stopped = True
            if self.finished_wall_s is None:
                self.finished_wall_s = wall_s
        self._log(msg.sim_time, kind, world_event_text(kind, d, msg.detail))
        self._advance(msg.sim_time, wall_s)

    def _on_map_update(self, msg: MapUpdate, wall_s: float) -> None:
        try:
            self.map.apply(msg)
        except ValueError:
            self.ignored["map cell outside the grid"] += 1
            return
        if self.map.needs_snapshot:
            self.map.skip_gap()  # a viewer draws what it has rather than wait for a snapshot
        self._advance(msg.sim_time, wall_s)

    def _on_map_snapshot(self, msg: MapSnapshot, wall_s: float) -> None:
        try:
            self.map.load(msg)
        except ValueError:
            self.ignored["map snapshot of another grid"] += 1

    @property
    def map_grid(self) -> np.ndarray:
        """The shared map as the dashboard knows it, (ny, nx) ``Cell`` values."""
        return self.map.grid

    @property
    def map_seq(self) -> int:
        return self.map.seq

    @property
    def map_gaps(self) -> int:
        return self.map.gaps_skipped

    def _log(self, sim_time: float, kind: str, text: str) -> None:
        """Add an event line in sim-time order (the world's, the coordinator's and the agents'
        messages arrive each in their own order), after those of the same time; keep the
        last ``event_lines``."""
        line = EventLine(sim_time, str(kind), text)
        bisect.insort_right(self.events, line, key=lambda e: e.sim_time)
        if len(self.events) > self.event_lines:
            del self.events[:len(self.events) - self.event_lines]
