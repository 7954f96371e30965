"""What the 3D view shows, kept from the mission's messages; pure.

``Scene`` takes the decoded messages of the bus (live, or from a recording, in the order they
came) and keeps what the view draws: every drone's last state and status and its trail, the
shared map, the coverage cells' states, the persons and the rescue flights. It knows no
transport and no clock but the sim time the messages carry.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from common.config import MissionConfig
from common.grid import Cell, GridGeometry
from common.messages import (
    AgentStatus,
    DroneState,
    MapUpdate,
    MissionEvent,
    MissionEventKind,
    MissionStatus,
    PlannedPath,
    WorldEvent,
)
from common.replica import MapReplica

TRAIL_EVERY_S = 0.25  # sim s between the points of a drone's trail
TRAIL_S = 30.0  # sim s of trail kept behind a drone


class PersonState:
    """What the mission knows of a person, in the order it learns it."""

    FOUND = "found"
    DISPATCHED = "dispatched"
    SERVED = "served"
    UNREACHABLE = "unreachable"


@dataclass
class Person:
    position: tuple[float, float, float]  # [m; world], the coordinator's estimate
    state: str = PersonState.FOUND
    rescuer: str = ""


@dataclass
class Rescue:
    """One rescue flight: who flies it to which person, from where [m; world], and the
    points it has flown since (sim s, x, y, z)."""

    drone_id: str
    person: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    flown: list[tuple[float, float, float, float]] = field(default_factory=list)
    done: bool = False
    planned: PlannedPath | None = None  # the drone's newest plan while it flies this rescue


@dataclass
class DroneView:
    """One drone as the view draws it."""

    role: str  # "scout" or "rescue"
    state: DroneState | None = None
    status: AgentStatus | None = None
    path: PlannedPath | None = None  # the newest path its agent planned
    lost: bool = False  # the coordinator declared it lost (until it answers again)
    trail: deque[tuple[float, float, float, float]] = field(
        default_factory=lambda: deque(maxlen=round(TRAIL_S / TRAIL_EVERY_S)))

    @property
    def mode(self) -> str:
        """Its agent's mode, or what the world and the coordinator say of it."""
        if self.state is not None and self.state.failsafe:
            return "failsafe"
        if self.lost:
            return "lost"
        return self.status.mode if self.status is not None else "unknown"


class Scene:
    """The mission as far as its messages have told it (see the module docstring)."""

    def __init__(self, cfg: MissionConfig) -> None:
        self.cfg = cfg
        self.drones = {d: DroneView("scout") for d in cfg.drone_ids}
        self.drones |= {r: DroneView("rescue") for r in cfg.rescuer_ids}
        f = cfg.forest
        self.map_geometry = GridGeometry(f.width_m, f.height_m, cfg.map.resolution_m)
        self.cell_geometry = GridGeometry(f.width_m, f.height_m, cfg.coverage.cell_m)
        self.map = MapReplica(self.map_geometry)
        self.map_version = 0  # counts the updates that changed an occupied cell
        self.status: MissionStatus | None = None
        self.persons: dict[int, Person] = {}
        self.rescues: list[Rescue] = []
        self.events: list[MissionEvent | WorldEvent] = []
        self.sim_time = 0.0  # [s] the newest sim time a message told
        self.invalid = 0  # messages that did not fit the mission (unknown drone, bad map)

    def on_message(self, msg: object) -> None:
        """Take one decoded, validated message of the mission."""
        if isinstance(msg, DroneState):
            self._on_state(msg)
        elif isinstance(msg, AgentStatus):
            view = self.drones.get(msg.sender)
            if view is None:
                self.invalid += 1
                return
            view.status, view.lost = msg, False
        elif isinstance(msg, PlannedPath):
            view = self.drones.get(msg.sender)
            if view is None:
                self.invalid += 1
                return
            view.path = msg
            for rescue in self.rescues:
                if rescue.drone_id == msg.sender and not rescue.done:
                    rescue.planned = msg
        elif isinstance(msg, MapUpdate):
            try:
                changed = self.map.apply(msg)
            except ValueError:
                self.invalid += 1
                return
            changed |= self.map.skip_gap()  # a viewer draws what reached it, gaps and all
            self.map_version += changed
        elif isinstance(msg, MissionStatus):
            if len(msg.cell_array) == self.cell_geometry.size:
                self.status = msg
            else:
                self.invalid += 1
        elif isinstance(msg, MissionEvent):
            self._on_event(msg)
        elif isinstance(msg, WorldEvent):
            self.events.append(msg)

    def _on_state(self, state: DroneState) -> None:
        view = self.drones.get(state.drone_id)
        if view is None:
            self.invalid += 1
            return
        view.state = state
        self.sim_time = max(self.sim_time, state.sim_time)
        point = (state.sim_time, *state.position)
        if not view.trail or state.sim_time - view.trail[-1][0] >= TRAIL_EVERY_S:
            view.trail.append(point)
            for rescue in self.rescues:
                if rescue.drone_id == state.drone_id and not rescue.done:
                    rescue.flown.append(point)

    def _on_event(self, event: MissionEvent) -> None:
        self.events.append(event)
        kind, person = event.kind, event.person
        if kind == MissionEventKind.PERSON_FOUND:
            self.persons.setdefault(person, Person(event.position))
        elif kind == MissionEventKind.RESCUE_DISPATCHED:
            view = self.drones.get(event.drone_id)
            start = view.state.position if view and view.state else event.position
            found = self.persons.setdefault(person, Person(event.position))
            found.state, found.rescuer = PersonState.DISPATCHED, event.drone_id
            for rescue in self.rescues:
                rescue.done |= rescue.drone_id == event.drone_id
            self.rescues.append(Rescue(event.drone_id, person, start, event.position))
        elif kind == MissionEventKind.RELIEF_DELIVERED:
            if person in self.persons:
                self.persons[person].state = PersonState.SERVED
            for rescue in self.rescues:
                rescue.done |= rescue.person == person and rescue.drone_id == event.drone_id
        elif kind == MissionEventKind.PERSON_UNREACHABLE:
            self.persons.setdefault(person, Person(event.position)).state = \
                PersonState.UNREACHABLE
        elif kind == MissionEventKind.DRONE_LOST and event.drone_id in self.drones:
            self.drones[event.drone_id].lost = True

    def occupied_centers(self) -> np.ndarray:
        """Centres (rows x, y) [m; world] of the shared map's occupied cells."""
        return self.map_geometry.centers(np.flatnonzero(self.map.states == Cell.OCCUPIED))
