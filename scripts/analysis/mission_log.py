"""A mission as its recording tells it: the configuration, every drone's track, the shared map
as the agents received it, the coordinator's last status and its events, the world's events,
the tasks and the agents' statuses; who scanned which cell; and the ground coverage made again
from the recorded drone states.

Only valid messages count: each payload is decoded with the codec, like a live receiver does.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.codec import DecodeError, decode
from common.config import MissionConfig, build
from common.grid import CellStatus, GridGeometry
from common.keys import Keys
from common.messages import (
    AgentStatus,
    DroneState,
    MapUpdate,
    MissionEvent,
    MissionEventKind,
    MissionStatus,
    Task,
    TaskKind,
    WorldEvent,
)
from common.replica import MapReplica
from common.ticks import LEAD_FRAMES
from coordinator.recorder import RECORDING
from coordinator.recording import Recording, read_recording
from scripts.analysis.evaluation import coverage_of, wanted_ground
from world.coverage import RESOLUTION_M, GroundCoverage, detector_every
from world.forest import Forest, mission_forest


@dataclass
class MissionLog:
    cfg: MissionConfig
    states: dict[str, list[DroneState]] = field(default_factory=dict)  # in frame order
    map_states: np.ndarray | None = None  # (ny, nx) uint8 Cell values
    status: MissionStatus | None = None  # the coordinator's last
    events: list[MissionEvent] = field(default_factory=list)
    world_events: list[WorldEvent] = field(default_factory=list)
    # tasks, agents' statuses and the coordinator's events, in recorded order
    progress: list[Task | AgentStatus | MissionEvent] = field(default_factory=list)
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

    def scanned_by(self) -> dict[tuple[int, int], str]:
        """Coverage cell (col, row) -> the scout that scanned it, for every cell the
        coordinator's last status shows scanned (``cell_scanners``)."""
        if self.status is None:
            return {}
        nx = GridGeometry(self.cfg.forest.width_m, self.cfg.forest.height_m,
                          self.cfg.coverage.cell_m).nx
        return {(f % nx, f // nx): d
                for f, d in cell_scanners(self.progress, self.status.cell_array).items()}


def cell_scanners(progress: list[Task | AgentStatus | MissionEvent],
                  cell_states: np.ndarray) -> dict[int, str]:
    """Flat coverage cell -> the drone that scanned it, worked out as the coordinator's
    dispatcher does it (``coordinator.dispatch``): a scan task's cells are the drone's tour;
    a status about the drone's newest assignment claims the tour's cells up to its
    progress (those given up aside); the first claim of a cell wins; a drone lost claims
    nothing until it is given a newer task. Only cells ``cell_states`` (one per flat cell,
    ``CellStatus`` values) shows scanned are kept."""
    tours: dict[str, tuple[int, np.ndarray | None]] = {}  # drone -> assignment, scan cells
    done: dict[str, int] = {}  # drone -> progress through its tour so far
    lost: set[str] = set()
    out: dict[int, str] = {}
    for m in progress:
        if isinstance(m, Task):
            if m.assignment > tours.get(m.drone_id, (0, None))[0]:
                cells = m.cell_array if m.kind == TaskKind.SCAN else None
                tours[m.drone_id] = (m.assignment, cells)
                done[m.drone_id] = 0
                lost.discard(m.drone_id)
        elif isinstance(m, MissionEvent):
            if m.kind == MissionEventKind.DRONE_LOST and m.drone_id:
                lost.add(m.drone_id)
        else:
            assignment, cells = tours.get(m.sender, (0, None))
            if cells is None or m.sender in lost or m.assignment != assignment:
                continue
            skipped = set(m.skipped)
            upto = min(m.progress, len(cells))
            for i in range(done[m.sender], upto):
                if i not in skipped:
                    out.setdefault(int(cells[i]), m.sender)
            done[m.sender] = max(done[m.sender], upto)
    states = np.asarray(cell_states)
    return {f: d for f, d in sorted(out.items())
            if f < len(states) and states[f] == CellStatus.SCANNED}


def mission_config(recording: Recording) -> MissionConfig:
    """The configuration the recorder wrote into the recording's metadata."""
    meta = recording.metadata.get("mission")
    if meta is None or "config" not in meta:
        raise ValueError("the recording holds no mission configuration")
    return build(MissionConfig, json.loads(meta["config"]))


def decided(m: Task | AgentStatus | MissionEvent, frame_hz: float) -> tuple[int, int, str]:
    """Where the coordinator acted on ``m`` (``common.ticks``), whatever order the recorder
    heard it in: a status as the first tick decided after its frame hears it, before what that
    tick sends; a task or an event at the frame its tick was decided at; then by drone."""
    if isinstance(m, Task):
        return m.frame - LEAD_FRAMES, 1, m.drone_id
    if isinstance(m, MissionEvent):
        return round(m.sim_time * frame_hz), 1, m.drone_id
    return m.frame + 1, 0, m.sender


def read_log(recording: Recording, tracks: bool = True) -> MissionLog:
    """The mission of ``recording``; without ``tracks`` the drone states and the map are
    left out (``states`` empty, ``map_states`` None): the events, statuses and tasks only,
    in a fraction of the time."""
    cfg = mission_config(recording)
    log = MissionLog(cfg, {d: [] for d in cfg.all_drone_ids})
    keys = Keys(cfg.name)
    state_keys = {keys.drone_state(d): d for d in cfg.all_drone_ids}
    status_keys = {keys.drone_status(d): d for d in cfg.all_drone_ids}
    task_keys = {keys.drone_task(d): d for d in cfg.all_drone_ids}
    geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.map.resolution_m)
    replica = MapReplica(geometry)
    for m in recording.messages:
        try:
            if m.key in state_keys:
                if not tracks:
                    continue
                state = decode(DroneState, m.payload)
                if state.sender == "world" and state.drone_id == state_keys[m.key]:
                    log.states[state.drone_id].append(state)
            elif m.key in status_keys:
                status = decode(AgentStatus, m.payload)
                if status.sender == status_keys[m.key]:
                    log.progress.append(status)
            elif m.key in task_keys:
                task = decode(Task, m.payload)
                if task.drone_id == task_keys[m.key]:
                    log.progress.append(task)
            elif m.key == keys.map_update:
                if tracks:
                    replica.apply(decode(MapUpdate, m.payload))
                    replica.skip_gap()  # the recording holds what reached the bus, gaps and all
            elif m.key == keys.mission_status:
                log.status = decode(MissionStatus, m.payload)
            elif m.key == keys.mission_event:
                event = decode(MissionEvent, m.payload)
                log.events.append(event)
                log.progress.append(event)
            elif m.key == keys.world_event:
                log.world_events.append(decode(WorldEvent, m.payload))
        except (DecodeError, ValueError):
            log.invalid += 1
    log.map_states = replica.grid if tracks else None
    log.progress.sort(key=lambda m: decided(m, cfg.sim.frame_hz))
    return log


def recorded_log(run_dir: Path, tracks: bool = False) -> MissionLog | None:
    """``read_log`` of the run directory's recording (None when there is none or it holds no
    configuration); the report and the figures of one run read it once between them."""
    path = Path(run_dir) / RECORDING
    try:
        stat = path.stat()
    except OSError:
        return None
    return _read_cached(str(path.resolve()), stat.st_mtime_ns, stat.st_size, tracks)


@functools.lru_cache(maxsize=2)
def _read_cached(path: str, _mtime_ns: int, _size: int, tracks: bool) -> MissionLog | None:
    try:
        return read_log(read_recording(Path(path)), tracks)
    except ValueError:  # no mission configuration in it
        return None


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
    wanted = wanted_ground(cov.free, cov.resolution, cfg.coverage.cell_m, log.unreachable(),
                           cfg.forest.width_m, cfg.forest.height_m)
    return coverage_of(cov.seen_by, wanted, cov.resolution)
