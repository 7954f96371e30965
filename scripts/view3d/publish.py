"""The view's topics and when each is logged: the same for the live server and for the MCAP
export, since Foxglove channels send to every sink of their context.

Log times are sim times [ns], so Foxglove's timeline is the mission's. Scene topics are
Foxglove schemas (protobuf, as the SDK encodes them); ``/mission/status``,
``/mission/events`` and ``/drones`` are JSON with a JSON schema, for the plot and table panels.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

from common.messages import MissionEvent
from scripts.view3d import draw
from scripts.view3d.scene import Scene

DRONES_EVERY_S = 0.1  # sim s between drone poses (and transforms)
TABLE_EVERY_S = 0.5  # sim s between rows of the drone table
MAP_EVERY_S = 1.0  # sim s between redraws of the shared map (when it changed)
RESCUE_EVERY_S = 0.5  # sim s between redraws of the rescue flights (while one is flown)
STATIC_EVERY_S = 10.0  # sim s between repeats of what never changes (for late joiners)

SCENE_TOPICS = ("/scene/area", "/scene/trunks_true", "/scene/map", "/scene/cells",
                "/scene/drones", "/scene/persons", "/scene/rescue")
TF_TOPIC = "/tf"


def _schema(name: str, properties: dict[str, Any]) -> foxglove.Schema:
    body = {"type": "object", "title": name, "properties": properties}
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(body).encode())


NUM, STR, INT = {"type": "number"}, {"type": "string"}, {"type": "integer"}
STATUS_SCHEMA = _schema("sar.MissionStatus", {
    "sim_time": NUM, "phase": STR, "cells_total": INT, "cells_scanned": INT,
    "cells_unreachable": INT, "coverage": NUM, "persons_found": INT, "persons_served": INT,
    "detail": STR, "cell_states": {"type": "array", "items": INT}})
EVENT_SCHEMA = _schema("sar.Event", {
    "sim_time": NUM, "source": STR, "kind": STR, "drone_id": STR, "detail": STR})
DRONE_ROW = {"type": "object", "properties": {
    "id": STR, "role": STR, "mode": STR, "x": NUM, "y": NUM, "z": NUM, "speed": NUM,
    "detail": STR, "assignment": INT, "progress": INT}}
TABLE_SCHEMA = _schema("sar.Drones", {"sim_time": NUM,
                                      "drones": {"type": "array", "items": DRONE_ROW}})


def ns(sim_s: float) -> int:
    return max(0, round(sim_s * 1e9))


class Publisher:
    """Logs ``scene`` on the view's topics of ``context``, each at its own sim-time cadence;
    ``trees`` (rows x, y, radius [m; world]), when known, are the true trunks."""

    def __init__(self, scene: Scene, context: foxglove.Context,
                 trees: np.ndarray | None = None) -> None:
        self.scene, self.trees = scene, trees
        self.scenes = {t: SceneUpdateChannel(t, context=context) for t in SCENE_TOPICS}
        self.tf = FrameTransformsChannel(TF_TOPIC, context=context)
        self.status = foxglove.Channel("/mission/status", schema=STATUS_SCHEMA,
                                       message_encoding="json", context=context)
        self.events = foxglove.Channel("/mission/events", schema=EVENT_SCHEMA,
                                       message_encoding="json", context=context)
        self.table = foxglove.Channel("/drones", schema=TABLE_SCHEMA, message_encoding="json",
                                      context=context)
        self.counts: Counter[str] = Counter()  # messages logged per topic
        self._next: dict[str, float] = {}
        self._map_version = 0  # an empty map is not drawn
        self._status: object = None
        self._cells: bytes = b""
        self._events_done = 0
        self._persons: list[tuple[int, str]] = []
        self._rescues = (0, 0, 0)  # flights dispatched and done, their plans, as last drawn

    def _due(self, what: str, now: float, every_s: float) -> bool:
        """Whether ``what`` is due at sim time ``now``: once in each ``every_s`` of the sim
        time grid (0, every_s, 2 every_s, ...)."""
        if now + 1e-9 < self._next.get(what, -1.0):
            return False
        self._next[what] = (math.floor(now / every_s + 1e-9) + 1) * every_s
        return True

    def _scene(self, topic: str, update: Any, now: float) -> None:
        self.scenes[topic].log(update, log_time=ns(now))
        self.counts[topic] += 1

    def _json(self, channel: foxglove.Channel, message: dict[str, Any], now: float) -> None:
        channel.log(message, log_time=ns(now))
        self.counts[channel.topic()] += 1

    def emit(self) -> None:
        """Log whatever is due at the scene's sim time."""
        scene, now = self.scene, self.scene.sim_time
        f = scene.cfg.forest
        if self._due("static", now, STATIC_EVERY_S):
            self._scene("/scene/area", draw.ground(f.width_m, f.height_m, now), now)
            if self.trees is not None:
                self._scene("/scene/trunks_true",
                            draw.true_trunks(self.trees, f.tree_height_m, now), now)
        if any(v.state is not None for v in scene.drones.values()) \
                and self._due("drones", now, DRONES_EVERY_S):
            self._scene("/scene/drones", draw.drones(scene), now)
            self.tf.log(draw.transforms(scene), log_time=ns(now))
            self.counts[TF_TOPIC] += 1
        if scene.map_version != self._map_version and self._due("map", now, MAP_EVERY_S):
            self._map_version = scene.map_version
            self._scene("/scene/map", draw.mapped(scene.occupied_centers(),
                                                  scene.map_geometry.resolution_m, now), now)
        if scene.status is not None and scene.status is not self._status:
            self._status = scene.status
            self._json(self.status, status_row(scene), now)
            if scene.status.cell_states != self._cells:
                self._cells = scene.status.cell_states
                self._scene("/scene/cells", draw.cells(scene.cell_geometry,
                                                       scene.status.cell_array, now), now)
        for event in scene.events[self._events_done:]:
            self._json(self.events, event_row(event), now)
        self._events_done = len(scene.events)
        persons = [(i, p.state) for i, p in scene.persons.items()]
        if persons != self._persons:
            self._persons = persons
            self._scene("/scene/persons", draw.persons(scene.persons, now), now)
        flights = (len(scene.rescues), sum(r.done for r in scene.rescues),
                   sum(r.planned.frame for r in scene.rescues if r.planned is not None))
        if flights != self._rescues or (flights[1] < flights[0]
                                        and self._due("rescue", now, RESCUE_EVERY_S)):
            self._rescues = flights
            self._scene("/scene/rescue", draw.rescues(scene.rescues, now), now)
        if self._due("table", now, TABLE_EVERY_S):
            self._json(self.table, table_row(scene), now)


def status_row(scene: Scene) -> dict[str, Any]:
    s = scene.status
    assert s is not None
    return {"sim_time": s.sim_time, "phase": s.phase, "cells_total": s.cells_total,
            "cells_scanned": s.cells_scanned, "cells_unreachable": s.cells_unreachable,
            "coverage": s.cells_scanned / s.cells_total if s.cells_total else 0.0,
            "persons_found": s.persons_found, "persons_served": s.persons_served,
            "detail": s.detail, "cell_states": s.cell_array.tolist()}


def event_row(event: Any) -> dict[str, Any]:
    source = "coordinator" if isinstance(event, MissionEvent) else "world"
    return {"sim_time": event.sim_time, "source": source, "kind": str(event.kind),
            "drone_id": event.drone_id, "detail": event.detail}


def table_row(scene: Scene) -> dict[str, Any]:
    rows = []
    for d, v in scene.drones.items():
        s, st = v.state, v.status
        x, y, z = s.position if s else (0.0, 0.0, 0.0)
        rows.append({"id": d, "role": v.role, "mode": v.mode, "x": x, "y": y, "z": z,
                     "speed": float(np.linalg.norm(s.velocity)) if s else 0.0,
                     "detail": st.detail if st else "",
                     "assignment": st.assignment if st else 0,
                     "progress": st.progress if st else 0})
    return {"sim_time": scene.sim_time, "drones": rows}
