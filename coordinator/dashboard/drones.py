"""One drone as the dashboard knows it, from its state and status messages and its liveliness
token alone: the newest of each, its recent trail, and how the dashboard hears it (``Link``).
Pure: the wall time [s, any monotonic origin] each input arrived at is given, never read.

Positions are metres in the world frame, origin at the base corner (0, 0), x east, y north.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import StrEnum

from common.messages import COLUMN_WAIT, CRUISE_WAIT, AgentMode, AgentStatus, DroneState

STALE_AFTER_S = 2.0  # wall s without a drone state before its link counts as stale
TRAIL_EVERY_S = 0.5  # sim s between trail points ...
TRAIL_STEP_M = 0.1  # ... that lie this far apart at least: a hovering or landed drone adds none
TRAIL_POINTS = 60  # a scout's trail: the last 30 sim s
RESCUE_TRAIL_POINTS = 240  # a rescue drone's trail: its whole way to a person, usually
AIRBORNE = frozenset({AgentMode.TAKEOFF, AgentMode.FLYING, AgentMode.HOLDING,
                      AgentMode.LANDING, AgentMode.DELIVERING})


class Role(StrEnum):
    SCOUT = "scout"
    RESCUE = "rescue"


class Link(StrEnum):
    """How the dashboard hears a drone."""

    UNSEEN = "-"  # neither a liveliness token nor a state yet
    ALIVE = "alive"
    STALE = "stale"  # no state for more than STALE_AFTER_S wall s
    SILENT = "silent"  # the world stopped waiting for its agent (agent_silent, not back yet)
    LOST = "lost"  # its agent's liveliness token went away during the mission
    LEFT = "left"  # ... after the mission ended: it just exited


@dataclass(frozen=True, slots=True)
class DroneRow:
    """One drone as the dashboard shows it: positions [m; world], altitude [m], horizontal
    speed [m/s], the coverage cell (column, row) under it, cells it scanned."""

    drone_id: str
    role: Role
    index: int  # in the config's order of its role, from 0
    marker: str
    mode: str
    x: float | None
    y: float | None
    altitude: float | None
    speed: float | None
    cell: tuple[int, int] | None
    cells_done: int | None
    replans: int | None
    link: Link
    failsafe: bool
    rescuing: bool
    waits: str = ""  # what it waits for in the airspace (``airspace_wait``)


def airspace_wait(detail: str) -> str:
    """What an agent's status ``detail`` says its drone waits for in the airspace, in short:
    ``column`` (its request not heard yet), ``column: d1`` (the drone in the way), or ``""``
    when it does not wait."""
    if detail.startswith(COLUMN_WAIT):
        who = detail[len(COLUMN_WAIT):].split(" ")[0]
        return "column" if who == "its" else f"column: {who}"
    if detail.startswith(CRUISE_WAIT):
        return f"column: {detail[len(CRUISE_WAIT):].split(chr(39))[0]}"
    return ""


def drone_marker(role: Role, index: int) -> str:
    """The drone's one-character map marker: scouts 1..9 then a..z, rescue drones R, S, ..."""
    if role is Role.RESCUE:
        return "RSTUVWXYZ"[index] if index < 9 else "?"
    digits = "123456789abcdefghijklmnopqrstuvwxyz"
    return digits[index] if index < len(digits) else "?"


@dataclass(slots=True)
class DroneTrack:
    """The newest of what one drone's messages said, and its recent trail."""

    drone_id: str
    role: Role
    index: int  # in the config's order of its role, from 0
    trail: deque[tuple[float, float]]
    state: DroneState | None = None
    state_wall_s: float | None = None
    status: AgentStatus | None = None
    replans: int | None = None
    token: bool | None = None  # liveliness: None before any news
    silent: bool = False
    landed: bool = False  # the world's failsafe landed it (motors off), its agent not back
    rescuing: bool = False  # a scout sent to a person (no rescue drone left)
    next_trail_sim_s: float = -math.inf

    @classmethod
    def of(cls, drone_id: str, role: Role, index: int) -> DroneTrack:
        """A drone not heard from yet, with a trail as long as its role's."""
        points = RESCUE_TRAIL_POINTS if role is Role.RESCUE else TRAIL_POINTS
        return cls(drone_id, role, index, deque(maxlen=points))

    @property
    def failsafe(self) -> bool:
        """The world flies it on its failsafe (its newest state says so), not landed yet."""
        return self.state is not None and self.state.failsafe and not self.landed

    @property
    def airborne(self) -> bool:
        """Flying: its agent reports an airborne mode (take-off to landing) and the world
        neither flies it on the failsafe nor landed it so (an agent gone says no more)."""
        return (self.status is not None and self.status.mode in AIRBORNE
                and not self.failsafe and not self.landed)

    @property
    def role_name(self) -> str:
        """Its role now in words: ``scout``, ``rescue drone``, or ``scout standing in as
        rescue drone`` (a scout sent to a person)."""
        if self.role is Role.RESCUE:
            return "rescue drone"
        return "scout standing in as rescue drone" if self.rescuing else "scout"

    def on_state(self, msg: DroneState, wall_s: float) -> bool:
        """Take the world's state of the drone, arrived at ``wall_s``; False if it is older
        than the one held (and ignored)."""
        if self.state is not None and msg.frame < self.state.frame:
            return False
        self.state, self.state_wall_s = msg, wall_s
        if msg.sim_time >= self.next_trail_sim_s:
            x, y = msg.position[0], msg.position[1]
            last = self.trail[-1] if self.trail else None
            if last is None or math.hypot(x - last[0], y - last[1]) >= TRAIL_STEP_M:
                self.trail.append((x, y))
            self.next_trail_sim_s = msg.sim_time + TRAIL_EVERY_S
        return True

    def on_status(self, msg: AgentStatus) -> str | None:
        """Take the agent's status; the event line to log if it replanned since the last."""
        line = None
        if self.replans is not None and msg.replans > self.replans:
            more = msg.replans - self.replans
            line = (f"{msg.sender} replanned" + (f" {more} times" if more > 1 else "")
                    + f" ({msg.replans} so far)" + (f": {msg.detail}" if msg.detail else ""))
        self.replans = msg.replans if self.replans is None else max(self.replans, msg.replans)
        self.status = msg
        return line

    def link(self, now_wall_s: float, ended: bool) -> Link:
        """How the drone is heard at ``now_wall_s``; ``ended``: the mission or the world has."""
        if self.token is False:
            return Link.LEFT if ended else Link.LOST
        if self.silent:
            return Link.SILENT
        if self.state_wall_s is not None:
            return Link.STALE if now_wall_s - self.state_wall_s > STALE_AFTER_S else Link.ALIVE
        return Link.ALIVE if self.token else Link.UNSEEN

    def row(self, now_wall_s: float, ended: bool, cell: tuple[int, int] | None,
            cells_done: int | None) -> DroneRow:
        """The drone as shown at ``now_wall_s``, over coverage ``cell`` with ``cells_done``."""
        s = self.state
        x = y = z = speed = None
        if s is not None:
            x, y, z = s.position
            speed = math.hypot(s.velocity[0], s.velocity[1])
        return DroneRow(self.drone_id, self.role, self.index,
                        drone_marker(self.role, self.index),
                        self.status.mode if self.status is not None else "-", x, y, z, speed,
                        cell, cells_done, self.replans, self.link(now_wall_s, ended),
                        bool(s is not None and s.failsafe), self.rescuing,
                        airspace_wait(self.status.detail) if self.status is not None else "")
