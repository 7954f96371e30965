"""Bus key builders. Every key lives under ``sar/<mission>/``; nodes never spell one."""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "sar"
AGENT_ROLE = "agent"  # liveliness role of a drone agent (its node id: the drone id)
_CHUNK = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")


def valid_name(name: str) -> bool:
    """True when ``name`` is usable as one key chunk (a mission name, a drone id, a role)."""
    return bool(_CHUNK.match(name))


@dataclass(frozen=True)
class Keys:
    """The key space of one mission."""

    mission: str

    def __post_init__(self) -> None:
        if not valid_name(self.mission):
            raise ValueError(f"mission name {self.mission!r} must match {_CHUNK.pattern}")

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.mission}"

    @property
    def everything(self) -> str:
        """Key expression matching every key of the mission."""
        return f"{self.prefix}/**"

    def drone_state(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/state"

    def drone_cmd(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/cmd"

    def drone_status(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/status"

    def drone_scan(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/scan"

    def drone_sighting(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/sighting"

    def drone_obstacles(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/obstacles"

    def drone_person(self, drone_id: str) -> str:
        """A person this drone saw, in the world frame (agent -> coordinator)."""
        return f"{self.prefix}/drone/{drone_id}/person"

    def drone_path(self, drone_id: str) -> str:
        """The path an agent follows (``PlannedPath``), for the viewers."""
        return f"{self.prefix}/drone/{drone_id}/path"

    def drone_task(self, drone_id: str) -> str:
        return f"{self.prefix}/drone/{drone_id}/task"

    @property
    def mission_status(self) -> str:
        return f"{self.prefix}/mission/status"

    @property
    def mission_event(self) -> str:
        return f"{self.prefix}/mission/event"

    @property
    def mission_tick(self) -> str:
        """The coordinator's ``Tick``: what takes effect at a frame is all published."""
        return f"{self.prefix}/mission/tick"

    def beat(self, node_id: str) -> str:
        """Heartbeat of one process (its node id: ``world``, ``coordinator``, a drone id)."""
        return f"{self.prefix}/beat/{node_id}"

    @property
    def all_beats(self) -> str:
        return f"{self.prefix}/beat/*"

    @property
    def map_update(self) -> str:
        return f"{self.prefix}/map/update"

    @property
    def map_snapshot(self) -> str:
        """Queryable: the coordinator answers with the whole map."""
        return f"{self.prefix}/map"

    def all_drones(self, topic: str) -> str:
        """Key expression matching ``topic`` (e.g. ``"cmd"``) of every drone."""
        return f"{self.prefix}/drone/*/{topic}"

    @property
    def world_event(self) -> str:
        return f"{self.prefix}/world/event"

    @property
    def traffic(self) -> str:
        """Every drone's position, velocity and claimed column (world -> agents)."""
        return f"{self.prefix}/world/traffic"

    def alive(self, role: str, node_id: str) -> str:
        """Liveliness token of one process."""
        return f"{self.prefix}/alive/{role}/{node_id}"

    def all_alive(self, role: str = "*") -> str:
        return f"{self.prefix}/alive/{role}/*"

    def drone_id_of(self, key: str) -> str | None:
        """The drone id inside a ``drone/<id>/...`` key of this mission, else None."""
        parts = key.split("/")
        head = self.prefix.split("/")
        if parts[: len(head)] != head or len(parts) < len(head) + 3:
            return None
        if parts[len(head)] != "drone":
            return None
        return parts[len(head) + 1]

    @staticmethod
    def last_chunk(key: str) -> str:
        return key.rsplit("/", 1)[-1]
