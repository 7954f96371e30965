"""Messages of the mission: the coordinator's tasks and status, the agents' progress and person
reports, and the events the world and the coordinator announce."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar

import numpy as np

from common.keys import valid_name
from common.messages.fields import (
    COORDINATOR,
    MAX_FRAME,
    WORLD,
    Vec3,
    array_of,
    check_finite,
    check_frame,
    check_name,
    check_sender,
    check_time,
)


class AgentMode(StrEnum):
    """What an agent is doing with its drone."""

    IDLE = "idle"
    TAKEOFF = "takeoff"
    FLYING = "flying"
    HOLDING = "holding"
    LANDING = "landing"
    LANDED = "landed"
    DELIVERING = "delivering"  # down to the delivery height over a person, then the drop


@dataclass(frozen=True, slots=True)
class AgentStatus:
    """An agent's progress: mode, target [m; world], whether it has arrived there, and why not
    if it cannot (``detail``, empty otherwise). On a task (``assignment`` > 0, 0 before any):
    ``progress`` waypoints of that task are behind it, passed or given up; ``skipped`` lists the
    indices of those given up (``detail`` says why the last one was). ``replans`` counts the
    agent's replans so far over the whole mission, ``dropped`` the invalid messages it dropped.
    ``reports`` counts the obstacle and person reports it sent of frames ``since`` to ``frame``
    (``since``: one past its previous status's frame), so that the coordinator knows when it
    holds all of them."""

    SCHEMA: ClassVar[int] = 5
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    sim_time: float
    mode: str
    target: Vec3
    arrived: bool
    detail: str
    assignment: int
    progress: int
    skipped: tuple[int, ...]
    replans: int
    dropped: int = 0  # invalid messages this agent dropped so far, all keys
    since: int = 0
    reports: int = 0

    def check(self) -> None:
        check_frame(self.frame)
        check_time(self.sim_time)
        AgentMode(self.mode)
        if not 0 <= self.since <= self.frame + 1 or self.reports < 0:
            raise ValueError(f"since {self.since} outside [0, frame + 1] or reports < 0")
        if self.assignment < 0 or self.progress < 0 or any(k < 0 for k in self.skipped):
            raise ValueError("negative assignment, progress or skipped index")
        if self.replans < 0 or self.dropped < 0:
            raise ValueError(f"replans {self.replans} or dropped {self.dropped} < 0")
        if any(k >= self.progress for k in self.skipped):
            raise ValueError("a skipped waypoint lies ahead of the progress")


class TaskKind(StrEnum):
    """What the coordinator asks of a drone."""

    SCAN = "scan"  # fly through the waypoints (coverage cell centres) in order, then hold
    RESCUE = "rescue"  # fly the shortest path to the one waypoint (a person), drop relief there
    RETURN = "return"  # fly to the one waypoint (home), then land there
    HOLD = "hold"  # hover where it is
    LAND = "land"  # land where it is


MAX_WAYPOINTS = 100_000


@dataclass(frozen=True, slots=True)
class Task:
    """The coordinator's order to drone ``drone_id``. ``assignment`` numbers the drone's tasks
    from 1; a newer one replaces an older, an older one is stale. Waypoints are (x, y) float32
    pairs [m; world] flown at ``altitude`` [m]; ``cells`` holds the flat coverage-cell index
    (uint32) of each waypoint of a scan. ``frame`` is the control frame it takes effect at
    (the coordinator's ``Tick`` of that frame counts it)."""

    SCHEMA: ClassVar[int] = 2
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    assignment: int
    kind: str
    altitude: float
    waypoints: bytes
    cells: bytes
    frame: int = 0

    @property
    def waypoint_array(self) -> np.ndarray:
        return array_of(self.waypoints, "<f4", "waypoints", width=2)

    @property
    def cell_array(self) -> np.ndarray:
        return array_of(self.cells, "<u4", "cells")

    def check(self) -> None:
        check_sender(self.sender, COORDINATOR)
        check_name(self.drone_id, "drone_id")
        check_frame(self.frame)
        kind = TaskKind(self.kind)
        if self.assignment < 1:
            raise ValueError(f"assignment {self.assignment} < 1")
        if not 0.0 < self.altitude <= 1000.0:
            raise ValueError(f"altitude {self.altitude} outside (0, 1000]")
        points = self.waypoint_array
        check_finite(points, "waypoints")
        if len(points) > MAX_WAYPOINTS:
            raise ValueError(f"{len(points)} waypoints, more than {MAX_WAYPOINTS}")
        wanted = {TaskKind.SCAN: None, TaskKind.RESCUE: 1, TaskKind.RETURN: 1, TaskKind.HOLD: 0,
                  TaskKind.LAND: 0}
        if wanted[kind] is not None and len(points) != wanted[kind]:
            raise ValueError(f"a {kind} task takes {wanted[kind]} waypoints, not {len(points)}")
        cells = len(self.cell_array)
        if cells != (len(points) if kind is TaskKind.SCAN else 0):
            raise ValueError(f"{cells} cells for {len(points)} waypoints of a {kind} task")


class MissionPhase(StrEnum):
    WAITING = "waiting"  # for the scouts to appear
    SCANNING = "scanning"
    RETURNING = "returning"  # every reachable cell scanned; drones on their way home
    COMPLETE = "complete"
    INCOMPLETE = "incomplete"  # time limit: cells left
    ABORTED = "aborted"

    @property
    def final(self) -> bool:
        return self in (MissionPhase.COMPLETE, MissionPhase.INCOMPLETE, MissionPhase.ABORTED)


@dataclass(frozen=True, slots=True)
class MissionStatus:
    """The coordinator's view of the mission at ``sim_time`` [s]: its phase and the coverage
    grid: cell counts, and ``cell_states`` one uint8 per cell, row-major from the base corner
    (0 pending, 1 scanned, 2 unreachable; ``common.grid.CellStatus``). Per scout in
    ``drones`` the cells it scanned (``drone_cells``); persons found and served so far;
    ``detail`` gives the reason of a final phase."""

    SCHEMA: ClassVar[int] = 3
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    sim_time: float
    phase: str
    cells_total: int
    cells_scanned: int
    cells_unreachable: int
    detail: str
    cell_states: bytes
    drones: tuple[str, ...]
    drone_cells: tuple[int, ...]
    persons_found: int
    persons_served: int
    dropped: int = 0  # invalid messages the coordinator dropped so far, all keys

    def check(self) -> None:
        check_sender(self.sender, COORDINATOR)
        check_time(self.sim_time)
        MissionPhase(self.phase)
        if not 0 <= self.cells_scanned + self.cells_unreachable <= self.cells_total:
            raise ValueError("cell counts do not add up")
        states = self.cell_array
        if len(states) != self.cells_total or (states > 2).any():
            raise ValueError(f"cell_states: {len(states)} states for {self.cells_total} cells, "
                             "each 0, 1 or 2")
        if (int((states == 1).sum()), int((states == 2).sum())) != (self.cells_scanned,
                                                                     self.cells_unreachable):
            raise ValueError("cell_states disagree with the cell counts")
        if len(self.drones) != len(self.drone_cells) or any(not valid_name(d)
                                                             for d in self.drones):
            raise ValueError("drones and drone_cells differ in length or hold a bad id")
        if any(n < 0 for n in self.drone_cells) or sum(self.drone_cells) > self.cells_scanned:
            raise ValueError("drone_cells negative or more than the cells scanned")
        if not 0 <= self.persons_served <= self.persons_found:
            raise ValueError("persons served exceed persons found, or negative")
        if self.dropped < 0:
            raise ValueError(f"dropped {self.dropped} < 0")

    @property
    def cell_array(self) -> np.ndarray:
        return array_of(self.cell_states, "u1", "cell_states")


MAX_PATH_POINTS = 10_000


@dataclass(frozen=True, slots=True)
class PlannedPath:
    """The path drone ``sender``'s agent follows from now on, as accepted at frame ``frame``
    (sim time [s]) for its assignment ``assignment``: vertices (x, y float32 pairs [m; world],
    in ``points``, about 1 m apart) at altitude ``altitude`` [m]. Sent once per plan, for the
    viewers; nobody flies by it."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    sim_time: float
    assignment: int
    altitude: float
    points: bytes

    @property
    def point_array(self) -> np.ndarray:
        return array_of(self.points, "<f4", "points", width=2)

    def check(self) -> None:
        check_name(self.sender, "sender")
        check_frame(self.frame)
        check_time(self.sim_time)
        if not 0 <= self.assignment <= MAX_FRAME:
            raise ValueError(f"assignment {self.assignment} outside [0, {MAX_FRAME}]")
        if not (math.isfinite(self.altitude) and 0 <= self.altitude <= 1000):
            raise ValueError(f"altitude {self.altitude} outside [0, 1000] m")
        points = self.point_array
        check_finite(points, "points")
        if len(points) > MAX_PATH_POINTS:
            raise ValueError(f"{len(points)} points, more than {MAX_PATH_POINTS}")


@dataclass(frozen=True, slots=True)
class PersonReport:
    """A person seen by drone ``sender`` at control frame ``frame``: where [m; world], from its
    detector's sighting and the drone's state of that frame."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    sim_time: float
    position: Vec3

    def check(self) -> None:
        check_frame(self.frame)
        check_time(self.sim_time)


class EventKind(StrEnum):
    """Things the world reports as they happen."""

    STARTED = "started"
    COLLISION = "collision"
    AGENT_SILENT = "agent_silent"
    AGENT_BACK = "agent_back"
    FAILSAFE = "failsafe"
    FAILSAFE_LANDED = "failsafe_landed"
    STOPPED = "stopped"


@dataclass(frozen=True, slots=True)
class WorldEvent:
    """An event of the world at control frame ``frame`` (sim_time [s]) about ``drone_id``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    frame: int
    sim_time: float
    kind: str
    drone_id: str
    detail: str

    def check(self) -> None:
        check_sender(self.sender, WORLD)
        check_frame(self.frame)
        check_time(self.sim_time)
        EventKind(self.kind)
        if self.drone_id:
            check_name(self.drone_id, "drone_id")
        if len(self.detail) > 1000:
            raise ValueError("detail longer than 1000 characters")


class MissionEventKind(StrEnum):
    """What the coordinator announces as it happens (``mission/event``)."""

    PERSON_FOUND = "person_found"
    RESCUE_DISPATCHED = "rescue_dispatched"
    RELIEF_DELIVERED = "relief_delivered"
    PERSON_UNREACHABLE = "person_unreachable"
    DRONE_LOST = "drone_lost"
    CELL_UNREACHABLE = "cell_unreachable"  # ``position``: the cell's centre; why in ``detail``


@dataclass(frozen=True, slots=True)
class MissionEvent:
    """An event of the mission at ``sim_time`` [s]: about ``drone_id`` and/or person
    ``person`` (0: none) at ``position`` [m; world]; ``detail`` in words."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    sim_time: float
    kind: str
    drone_id: str
    person: int
    position: Vec3
    detail: str

    def check(self) -> None:
        check_sender(self.sender, COORDINATOR)
        check_time(self.sim_time)
        MissionEventKind(self.kind)
        if self.person < 0:
            raise ValueError(f"person {self.person} < 0")
