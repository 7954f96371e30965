"""The coordinator's recoverable state: everything a restarted coordinator takes up from its
journal. A snapshot of the journal is one ``CoordinatorState``; its log, the changes since, in
order: ``report`` (an obstacle report merged), ``update`` (a map update sent) and ``mission``
(the dispatcher, whenever its ``version`` moved). ``recover_state`` replays them.

Times: ``sim_time`` is the simulation's [s], the newest valid one seen in any message;
``ticked_at`` is the coordinator's clock (``common.clock.Clock``, wall s) when it last moved.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from common.config import MissionConfig
from common.grid import GridGeometry
from common.layout import launch_positions
from common.messages import MapUpdate, ObstacleReport
from coordinator.coverage import Coverage
from coordinator.dispatch import Dispatcher
from coordinator.journal import recover
from coordinator.mapping import SharedMap
from coordinator.validation import MissionTime

REACH_EVERY_S = 1.0  # sim s between judgements of which cells are reachable


class JournalError(Exception):
    """A journal holds something other than the coordinator's state."""


@dataclass
class CoordinatorState:
    """The shared map and what its replicas hold, the mission (the dispatcher holds the
    coverage grid), the sim clock, and the obstacle reports merged per drone."""

    map: SharedMap
    dispatcher: Dispatcher
    ticked_at: float  # clock s the sim time last moved
    sim_time: float = 0.0
    reports: Counter[str] = field(default_factory=Counter)  # obstacle reports merged, per drone
    last_report: dict[str, float] = field(default_factory=dict)  # sim s of each drone's last
    next_reach: float = REACH_EVERY_S  # sim s of the next judgement of reachability

    @classmethod
    def new(cls, cfg: MissionConfig, now: float) -> CoordinatorState:
        """The state of mission ``cfg`` before anything happened, at clock time ``now``."""
        homes = {d: (p[0], p[1]) for d, p in zip(cfg.all_drone_ids, launch_positions(cfg))}
        geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.map.resolution_m)
        return cls(SharedMap.empty(geometry, cfg.map),
                   Dispatcher(cfg, Coverage.for_mission(cfg), homes), now)

    @property
    def coverage(self) -> Coverage:
        return self.dispatcher.coverage

    def mission_time(self, now: float) -> MissionTime:
        """The sim clock as seen at clock time ``now``, for judging a message's time."""
        return MissionTime(self.sim_time, now - self.ticked_at)

    def tick(self, sim_time: float, now: float) -> None:
        """Move the sim clock on to a valid message's ``sim_time`` [s] at clock time ``now``."""
        if sim_time > self.sim_time:
            self.sim_time, self.ticked_at = sim_time, now

    def merge(self, report: ObstacleReport, now: float) -> None:
        """Merge one valid obstacle report, received at clock time ``now``."""
        self.map.merge(report)
        self.reports[report.sender] += 1
        self.last_report[report.sender] = report.sim_time
        self.tick(report.sim_time, now)


def recover_state(folder: Path, fresh: CoordinatorState,
                  now: float) -> tuple[CoordinatorState, dict[str, int]]:
    """The state the journal in ``folder`` kept (``fresh`` if it holds no snapshot), with
    every whole record logged after its snapshot replayed in order; and how many of each kind
    were replayed (``snapshot``: 1 if there was one). The clock keeps the snapshot's
    ``ticked_at`` (the sim ran on since: the wall time since then bounds how far), though never
    later than ``now``."""
    snapshot, records = recover(folder)
    if snapshot is not None and not isinstance(snapshot, CoordinatorState):
        raise JournalError(f"{folder}: the snapshot holds a {type(snapshot).__name__}")
    state = snapshot or fresh
    ticked_at = min(state.ticked_at, now)
    counts: Counter[str] = Counter()
    for kind, data in records:
        counts[kind] += 1
        if kind == "report" and isinstance(data, ObstacleReport):
            state.merge(data, ticked_at)
        elif kind == "update" and isinstance(data, MapUpdate):
            state.map.apply(data)
        elif kind == "mission" and isinstance(data, Dispatcher):
            state.dispatcher = data
        else:
            raise JournalError(f"{folder}: a {kind!r} record holds a {type(data).__name__}")
    state.ticked_at = ticked_at
    state.map.resync()  # what the replicas lack
    return state, {"snapshot": int(snapshot is not None), **counts}
