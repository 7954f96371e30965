"""Bus messages: one frozen dataclass per message, with units and frames.

Frames: "world" is the initial frame, origin at the base corner of the area, x east, y north,
z up [m]. "body" is the drone's frame, x forward, y left, z up. Quaternions are (x, y, z, w),
body -> world, as PyBullet orders them.

Every message has ``sender`` and travels with a ``schema`` version (see ``common.codec``). The
class attribute ``KEY_ID_FIELD`` names the field that must equal the drone id in the key it is
published on (``drone/<id>/...``); ``check()`` raises ``ValueError`` on values out of bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar

from common.keys import valid_name

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rpm4 = tuple[float, float, float, float]

MAX_RPM = 1.0e5
MAX_FRAME = 2**53


def _check_name(value: str, field: str) -> None:
    if not valid_name(value):
        raise ValueError(f"{field} {value!r} is not a valid id")


def _check_frame(frame: int) -> None:
    if not 0 <= frame < MAX_FRAME:
        raise ValueError(f"frame {frame} out of range")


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
        _check_name(self.drone_id, "drone_id")
        _check_frame(self.frame)
        if self.sim_time < 0:
            raise ValueError("sim_time is negative")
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


@dataclass(frozen=True, slots=True)
class AgentStatus:
    """An agent's progress: mode, target [m; world] and whether it has arrived there."""

    SCHEMA: ClassVar[int] = 1
    KEY_ID_FIELD: ClassVar[str] = "sender"

    sender: str
    frame: int
    sim_time: float
    mode: str
    target: Vec3
    arrived: bool

    def check(self) -> None:
        _check_frame(self.frame)
        AgentMode(self.mode)


class EventKind(StrEnum):
    """Things the world reports as they happen."""

    STARTED = "started"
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
        _check_frame(self.frame)
        EventKind(self.kind)
        if len(self.detail) > 1000:
            raise ValueError("detail longer than 1000 characters")
