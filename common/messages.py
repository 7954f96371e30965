"""Bus messages: one frozen dataclass per message, with units and frames.

Frames: "world" is the initial frame, origin at the base corner of the area, x east, y north,
z up [m]. "body" is the drone's frame, x forward, y left, z up. Quaternions are (x, y, z, w),
body -> world, as PyBullet orders them.

Every message has ``sender`` and travels with a ``schema`` version (see ``common.codec``). The
class attribute ``KEY_ID_FIELD`` names the field that must equal the drone id in the key it is
published on (``drone/<id>/...``); ``check()`` raises ``ValueError`` on values out of bounds,
and on a sender other than ``WORLD`` or ``COORDINATOR`` where only that process publishes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar

import numpy as np

from common.keys import valid_name

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rpm4 = tuple[float, float, float, float]

MAX_RPM = 1.0e5
MAX_FRAME = 2**53
MAX_SIM_TIME = 1.0e7  # s; ten times the longest mission allowed (sim.max_sim_time_s)
WORLD = "world"  # the sender of what the world publishes
COORDINATOR = "coordinator"  # the sender of what the coordinator publishes


def _check_name(value: str, field: str) -> None:
    if not valid_name(value):
        raise ValueError(f"{field} {value!r} is not a valid id")


def _check_frame(frame: int) -> None:
    if not 0 <= frame < MAX_FRAME:
        raise ValueError(f"frame {frame} out of range")


def _check_time(sim_time: float) -> None:
    if not 0.0 <= sim_time <= MAX_SIM_TIME:
        raise ValueError(f"sim_time {sim_time} outside [0, {MAX_SIM_TIME:g}]")


def _check_sender(sender: str, expected: str) -> None:
    if sender != expected:
        raise ValueError(f"sender {sender!r}: only the {expected} publishes this")


@dataclass(frozen=True, slots=True)
class DroneState:
    """One drone's state at the start of control frame ``frame``, all in the world frame.

    position [m], orientation quaternion (x, y, z, w) body -> world, velocity [m/s],
    angular_velocity [rad/s], sim_time [s] since the world started. ``failsafe`` is True while
    the world, not the agent, flies the drone.
    """

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    frame: int
    sim_time: float
    position: Vec3
    orientation: Quat
    velocity: Vec3
    angular_velocity: Vec3
    failsafe: bool

    def check(self) -> None:
        _check_sender(self.sender, WORLD)
        _check_name(self.drone_id, "drone_id")
        _check_frame(self.frame)
        _check_time(self.sim_time)
        norm = math.sqrt(sum(q * q for q in self.orientation))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"orientation is not a unit quaternion (norm {norm:.4f})")


@dataclass(frozen=True, slots=True)
class RotorCommand:
    """Rotor speeds [RPM] for rotors 0..3 that answer the state of control frame ``frame``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    rpm: Rpm4

    def check(self) -> None:
        _check_frame(self.frame)
        if any(not 0.0 <= w <= MAX_RPM for w in self.rpm):
            raise ValueError(f"rpm {self.rpm} outside [0, {MAX_RPM:g}]")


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
    agent's replans so far over the whole mission, ``dropped`` the invalid messages it dropped."""

    SCHEMA: ClassVar[int] = 4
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

    def check(self) -> None:
        _check_frame(self.frame)
        _check_time(self.sim_time)
        AgentMode(self.mode)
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
    (uint32) of each waypoint of a scan."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    assignment: int
    kind: str
    altitude: float
    waypoints: bytes
    cells: bytes

    @property
    def waypoint_array(self) -> np.ndarray:
        return _array(self.waypoints, "<f4", "waypoints", width=2)

    @property
    def cell_array(self) -> np.ndarray:
        return _array(self.cells, "<u4", "cells")

    def check(self) -> None:
        _check_sender(self.sender, COORDINATOR)
        _check_name(self.drone_id, "drone_id")
        kind = TaskKind(self.kind)
        if self.assignment < 1:
            raise ValueError(f"assignment {self.assignment} < 1")
        if not 0.0 < self.altitude <= 1000.0:
            raise ValueError(f"altitude {self.altitude} outside (0, 1000]")
        points = self.waypoint_array
        _finite(points, "waypoints")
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
        _check_sender(self.sender, COORDINATOR)
        _check_time(self.sim_time)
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
        return _array(self.cell_states, "u1", "cell_states")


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
        _check_sender(self.sender, WORLD)
        _check_frame(self.frame)
        _check_time(self.sim_time)
        EventKind(self.kind)
        if self.drone_id:
            _check_name(self.drone_id, "drone_id")
        if len(self.detail) > 1000:
            raise ValueError("detail longer than 1000 characters")


def _array(data: bytes, dtype: str, field: str, width: int = 1) -> np.ndarray:
    """``data`` as a read-only numpy array of ``dtype`` (little-endian), ``width`` per row."""
    item = np.dtype(dtype).itemsize * width
    if len(data) % item:
        raise ValueError(f"{field}: {len(data)} bytes is not a whole number of items")
    out = np.frombuffer(data, dtype=dtype)
    return out.reshape(-1, width) if width > 1 else out


def _finite(values: np.ndarray, field: str) -> None:
    if values.size and not np.isfinite(values).all():
        raise ValueError(f"{field}: contains a non-finite number")


@dataclass(frozen=True, slots=True)
class LidarScan:
    """One sweep of drone ``drone_id``'s stabilised horizontal lidar at control frame ``frame``.

    Beam i points at ``angle_min + i * angle_step`` [rad] from body x towards body y, in the
    horizontal plane through the drone (the scanner is levelled; its heading follows the body).
    ``ranges`` holds float32 distances [m]; ``max_range`` means the beam hit nothing.
    """

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    frame: int
    sim_time: float
    angle_min: float
    angle_step: float
    max_range: float
    ranges: bytes

    @property
    def range_array(self) -> np.ndarray:
        return _array(self.ranges, "<f4", "ranges")

    def check(self) -> None:
        _check_sender(self.sender, WORLD)
        _check_name(self.drone_id, "drone_id")
        _check_frame(self.frame)
        _check_time(self.sim_time)
        r = self.range_array
        _finite(r, "ranges")
        if not 0 < self.max_range <= 1000:
            raise ValueError(f"max_range {self.max_range} outside (0, 1000]")
        if r.size and (r.min() < 0 or r.max() > self.max_range):
            raise ValueError("ranges outside [0, max_range]")


@dataclass(frozen=True, slots=True)
class PersonSighting:
    """A person seen by drone ``drone_id``'s downward detector: the offset from the drone to
    the person [m] in the drone's heading frame (x forward, y left, z up, levelled)."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "drone_id"

    sender: str
    drone_id: str
    frame: int
    sim_time: float
    offset: Vec3

    def check(self) -> None:
        _check_sender(self.sender, WORLD)
        _check_name(self.drone_id, "drone_id")
        _check_frame(self.frame)
        _check_time(self.sim_time)


@dataclass(frozen=True, slots=True)
class ObstacleReport:
    """What one lidar sweep showed, in the world frame: the sensor ``origin`` [m] and, per beam,
    its end point (x, y float32 pairs [m], in ``ends``) and whether it hit something there
    (``hits``, one byte per beam, 1 = hit). Free space lies along every beam before its end."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    sim_time: float
    origin: Vec3
    ends: bytes
    hits: bytes

    @property
    def end_array(self) -> np.ndarray:
        return _array(self.ends, "<f4", "ends", width=2)

    @property
    def hit_array(self) -> np.ndarray:
        return _array(self.hits, "u1", "hits").astype(bool)

    def check(self) -> None:
        _check_frame(self.frame)
        _check_time(self.sim_time)
        ends = self.end_array
        _finite(ends, "ends")
        if len(ends) != len(self.hits):
            raise ValueError(f"{len(ends)} beam ends but {len(self.hits)} hit flags")


@dataclass(frozen=True, slots=True)
class MapUpdate:
    """Cells of the shared map whose state changed: flat indices (``cells``, uint32) and their
    new ``common.grid.Cell`` states (``states``, uint8). ``seq`` counts updates from 1; an update
    applies on top of snapshot or update ``seq - 1``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    seq: int
    sim_time: float
    cells: bytes
    states: bytes

    @property
    def cell_array(self) -> np.ndarray:
        return _array(self.cells, "<u4", "cells")

    @property
    def state_array(self) -> np.ndarray:
        return _array(self.states, "u1", "states")

    def check(self) -> None:
        _check_sender(self.sender, COORDINATOR)
        _check_time(self.sim_time)
        if self.seq < 1:
            raise ValueError(f"seq {self.seq} < 1")
        if len(self.cell_array) != len(self.states):
            raise ValueError("cells and states differ in length")
        if self.states and max(self.states) > 2:
            raise ValueError("unknown cell state")


@dataclass(frozen=True, slots=True)
class MapSnapshot:
    """The whole shared map after update ``seq``: a ``ny`` x ``nx`` grid of ``resolution`` [m]
    cells, row-major uint8 ``common.grid.Cell`` states, zlib-compressed in ``states``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = ""

    sender: str
    seq: int
    nx: int
    ny: int
    resolution: float
    states: bytes

    def check(self) -> None:
        _check_sender(self.sender, COORDINATOR)
        if self.seq < 0 or not 0 < self.nx <= 100_000 or not 0 < self.ny <= 100_000:
            raise ValueError("bad seq or grid size")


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
        _check_frame(self.frame)
        _check_time(self.sim_time)


@dataclass(frozen=True, slots=True)
class PackageDrop:
    """Drone ``sender`` releases its relief package at control frame ``frame``."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int

    def check(self) -> None:
        _check_frame(self.frame)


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
        _check_sender(self.sender, COORDINATOR)
        _check_time(self.sim_time)
        MissionEventKind(self.kind)
        if self.person < 0:
            raise ValueError(f"person {self.person} < 0")
