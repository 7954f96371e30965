"""Bus messages: one frozen dataclass per message, with units and frames.

Frames: "world" is the initial frame, origin at the base corner of the area, x east, y north,
z up [m]. "body" is the drone's frame, x forward, y left, z up. Quaternions are (x, y, z, w),
body -> world, as PyBullet orders them.

Every message has ``sender`` and travels with a ``schema`` version (see ``common.codec``). The
class attribute ``KEY_ID_FIELD`` names the field that must equal the drone id in the key it is
published on (``drone/<id>/...``); ``check()`` raises ``ValueError`` on values out of bounds,
and on a sender other than ``WORLD`` or ``COORDINATOR`` where only that process publishes.

The messages live by subject in ``drone`` (world <-> agent), ``mission`` (tasks, statuses,
reports, events), ``map`` (obstacle reports, map updates, snapshots) and ``sync`` (the
coordinator's tick, heartbeats); ``fields`` holds what they share. Import them from here:
``from common.messages import DroneState``.
"""

from __future__ import annotations

from common.messages.drone import (
    DroneState,
    LidarScan,
    PersonSighting,
    RotorCommand,
)
from common.messages.fields import (
    COORDINATOR,
    MAX_FRAME,
    MAX_RPM,
    MAX_SIM_TIME,
    WORLD,
    Quat,
    Rpm4,
    Vec3,
)
from common.messages.map import (
    MapSnapshot,
    MapUpdate,
    ObstacleReport,
)
from common.messages.mission import (
    MAX_PATH_POINTS,
    MAX_WAYPOINTS,
    AgentMode,
    AgentStatus,
    EventKind,
    MissionEvent,
    MissionEventKind,
    MissionPhase,
    MissionStatus,
    PersonReport,
    PlannedPath,
    Task,
    TaskKind,
    WorldEvent,
)
from common.messages.sync import Beat, Tick
from common.messages.traffic import COLUMN_WAIT, CRUISE_WAIT, Claim, Traffic

__all__ = [
    "COLUMN_WAIT",
    "COORDINATOR",
    "CRUISE_WAIT",
    "MAX_FRAME",
    "MAX_PATH_POINTS",
    "MAX_RPM",
    "MAX_SIM_TIME",
    "MAX_WAYPOINTS",
    "WORLD",
    "AgentMode",
    "AgentStatus",
    "Beat",
    "Claim",
    "DroneState",
    "EventKind",
    "LidarScan",
    "MapSnapshot",
    "MapUpdate",
    "MissionEvent",
    "MissionEventKind",
    "MissionPhase",
    "MissionStatus",
    "ObstacleReport",
    "PersonReport",
    "PersonSighting",
    "PlannedPath",
    "Quat",
    "RotorCommand",
    "Rpm4",
    "Task",
    "TaskKind",
    "Tick",
    "Traffic",
    "Vec3",
    "WorldEvent",
]
