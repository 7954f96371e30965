"""A mission as its recording tells it: the configuration, every drone's track, the shared map
as the agents received it, the coordinator's last status and its events; and the ground
coverage made again from the recorded drone states.

Only valid messages count: each payload is decoded with the codec, like a live receiver does.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from common.codec import DecodeError, decode
from common.config import MissionConfig, build
from common.grid import CellStatus, GridGeometry
from common.keys import Keys
from common.messages import DroneState, MapUpdate, MissionEvent, MissionStatus
from common.replica import MapReplica
from coordinator.recording import Recording
from scripts.analysis.evaluation import coverage_of
from world.coverage import RESOLUTION_M, GroundCoverage, detector_every
from world.forest import Forest, mission_forest


@dataclass
class MissionLog:
    cfg: MissionConfig
    states: dict[str, list[DroneState]] = field(default_factory=dict)  # in frame order
    map_states: np.ndarray | None = None  # (ny, nx) uint8 Cell values
    status: MissionStatus | None = None  # the coordinator's last
    events: list[MissionEvent] = field(default_factory=list)
    invalid: int = 0  # recorded payloads that did not decode

    def tracks(self) -> dict[str, np.ndarray]:
        """Per drone the rows (sim time [s], x, y, z [m; world]) of every recorded state."""
        return {d: np.array([(s.sim_time, *s.position) for s in rows], float).reshape(-1, 4)
                for d, rows in self.states.items()}

    def unreachable(self) -> list[tuple[int, int]]:
        """Coverage cells (col, row) the coordinator last judged unreachable."""
        if self.status is None:
            return []
        nx = GridGeometry(self.cfg.forest.width_m, self.cfg.forest.height_m,
                          self.cfg.coverage.cell_m).nx
        flat = np.flatnonzero(self.status.cell_array == CellStatus.UNREACHABLE)
        return [(int(k % nx), int(k // nx)) for k in flat]


def mission_config(recording: Recording) -> MissionConfig:
    """The configuration the recorder wrote into the recording's metadata."""
    meta = recording.metadata.get("mission")
    if meta is None or "config" not in meta:
        raise ValueError("the recording holds no mission configuration")
    return build(MissionConfig, json.loads(meta["config"]))


def read_log(recording: Recording) -> MissionLog:
    cfg = mission_config(recording)
    log = MissionLog(cfg, {d: [] for d in cfg.all_drone_ids})
    keys = Keys(cfg.name)
    state_keys = {keys.drone_state(d): d for d in cfg.all_drone_ids}
    geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.map.resolution_m)
    replica = MapReplica(geometry)
    for m in recording.messages:
        try:
            if m.key in state_keys:
                state = decode(DroneState, m.payload)
                if state.sender == "world" and state.drone_id == state_keys[m.key]:
                    log.states[state.drone_id].append(state)
            elif m.key == keys.map_update:
                replica.apply(decode(MapUpdate, m.payload))
                replica.skip_gap()  # the recording holds what reached the bus, gaps and all
            elif m.key == keys.mission_status:
                log.status = decode(MissionStatus, m.payload)
            elif m.key == keys.mission_event:
                log.events.append(decode(MissionEvent, m.payload))
        except (DecodeError, ValueError):
            log.invalid += 1
    log.map_states = replica.grid
    return log


def replay_coverage(log: MissionLog, forest: Forest | None = None,
                    history_s: float = 1.0) -> GroundCoverage:
    """The ground the detectors saw, made again from the recorded states frame by frame as the
    world does it: drone ``i``'s detector runs on the frames ``(frame + i) % detect_every ==
    0`` at that frame's position; the seen area is recorded every ``history_s`` sim seconds."""
    cfg = log.cfg
    ids = list(cfg.all_drone_ids)
    coverage = GroundCoverage(forest or mission_forest(cfg), cfg.sensors, RESOLUTION_M, ids)
    every = detector_every(cfg.sim.frame_hz, cfg.sensors)
    frames: dict[int, list[tuple[int, DroneState]]] = {}
    for i, d in enumerate(ids):
        for s in log.states.get(d, []):
            frames.setdefault(s.frame, []).append((i, s))
    t = 0.0
    for frame in sorted(frames):
        for i, s in frames[frame]:
            if (frame + i) % every == 0:
                coverage.update(i, s.position)
            t = s.sim_time
        coverage.record_due(t, history_s)
    coverage.record(t)
    return coverage


def replayed_coverage_figures(log: MissionLog, cov: GroundCoverage) -> dict:
    """``coverage_of`` the replayed ground coverage ``cov``, over the cells the coordinator
    left reachable: comparable with the report's ``coverage``."""
    cfg = log.cfg
    return coverage_of(cov.seen_by, cov.free, cov.resolution, cfg.coverage.cell_m,
                       log.unreachable(), cfg.forest.width_m, cfg.forest.height_m)
