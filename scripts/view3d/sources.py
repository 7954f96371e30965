"""Where the view's messages come from: the keys it listens to on the bus, and the same
messages decoded from a recording as a live receiver would (``common.codec``, and the drone
a per-drone key names must be the message's own)."""

from __future__ import annotations

from collections.abc import Iterator

from common.codec import DecodeError, decode
from common.config import MissionConfig
from common.keys import Keys
from common.messages import (
    AgentStatus,
    DroneState,
    MapUpdate,
    MissionEvent,
    MissionStatus,
    PlannedPath,
    WorldEvent,
)
from coordinator.recording import Recording


def subscriptions(keys: Keys) -> list[tuple[str, type]]:
    """(key expression, message class) of everything the view shows."""
    return [(keys.all_drones("state"), DroneState), (keys.all_drones("status"), AgentStatus),
            (keys.all_drones("path"), PlannedPath), (keys.map_update, MapUpdate),
            (keys.mission_status, MissionStatus), (keys.mission_event, MissionEvent),
            (keys.world_event, WorldEvent)]


def recorded(recording: Recording, cfg: MissionConfig) -> Iterator[object]:
    """Every valid message of ``recording`` the view shows, in recorded order."""
    keys = Keys(cfg.name)
    classes: dict[str, type] = {}
    for d in cfg.all_drone_ids:
        classes[keys.drone_state(d)] = DroneState
        classes[keys.drone_status(d)] = AgentStatus
        classes[keys.drone_path(d)] = PlannedPath
    classes |= dict(subscriptions(keys)[3:])
    for m in recording.messages:
        if (cls := classes.get(m.key)) is None:
            continue
        try:
            msg: object = decode(cls, m.payload)
        except DecodeError:
            continue
        id_field = getattr(cls, "KEY_ID_FIELD", "")
        if id_field and getattr(msg, id_field) != keys.drone_id_of(m.key):
            continue
        yield msg
