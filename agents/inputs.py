"""What a drone agent acts on at each control frame: the frame-stamping rule, on the agent's side.

An agent answers frame ``k`` only once it holds every input that takes effect at ``k``: the
drone's state of ``k``, the lidar scan, the person sighting and the traffic of ``k`` when the
state says the world published them, and, at a tick's frame while it follows the coordinator
(``synced``), the coordinator's ``Tick`` of ``k`` with every task and map update it counts.
Inputs stamped for a later frame wait for it: tasks until their ``frame``, map updates until a
tick lets their ``seq`` in. So what the agent does at ``k`` never depends on when a message
arrived. Without the coordinator (gone, silent, or none in the mission) tasks and map updates
apply as they come.
Pure: the node feeds it validated messages and asks what is due (``README``, "Time and
synchronisation").
"""

from __future__ import annotations

from dataclasses import dataclass, field

from common.messages import (
    DroneState,
    LidarScan,
    MapUpdate,
    PersonSighting,
    Task,
    Tick,
    Traffic,
)
from common.ticks import tick_of

Message = DroneState | LidarScan | PersonSighting | Traffic | Tick | Task | MapUpdate


@dataclass
class Due:
    """What the agent acts on at ``state``'s frame, each list in the order to act on it."""

    state: DroneState
    scans: list[LidarScan]
    sightings: list[PersonSighting]
    traffic: Traffic | None  # the newest of this frame or before, if any came since
    ticks: list[Tick]
    tasks: list[Task]
    updates: list[MapUpdate]


@dataclass
class Inputs:
    """The inputs an agent holds but has not acted on yet."""

    states: dict[int, DroneState] = field(default_factory=dict)
    scans: dict[int, LidarScan] = field(default_factory=dict)
    sightings: dict[int, PersonSighting] = field(default_factory=dict)
    traffic: dict[int, Traffic] = field(default_factory=dict)
    ticks: dict[int, Tick] = field(default_factory=dict)
    tasks: list[Task] = field(default_factory=list)
    updates: dict[int, MapUpdate] = field(default_factory=dict)
    map_seq: int = 0  # map updates up to this one may apply (the newest tick's)
    map_taken: int = 0  # the newest map update handed out (or loaded from a snapshot)

    def add(self, msg: Message) -> None:
        """Hold ``msg`` (already validated) until it is due."""
        if isinstance(msg, DroneState):
            self.states[msg.frame] = msg
        elif isinstance(msg, LidarScan):
            self.scans[msg.frame] = msg
        elif isinstance(msg, PersonSighting):
            self.sightings[msg.frame] = msg
        elif isinstance(msg, Traffic):
            self.traffic[msg.frame] = msg
        elif isinstance(msg, Tick):
            self.ticks[msg.frame] = msg
        elif isinstance(msg, Task):
            self.tasks.append(msg)
        else:
            self.updates[msg.seq] = msg

    def missing(self, frame: int, synced: bool) -> str | None:
        """What frame ``frame`` still waits for (None: nothing). Starts with "tick" when it is
        the coordinator's tick itself."""
        state = self.states[frame]
        if state.sensors & DroneState.SCAN and frame not in self.scans:
            return f"the lidar scan of frame {frame}"
        if state.sensors & DroneState.SIGHTING and frame not in self.sightings:
            return f"the person sighting of frame {frame}"
        if state.sensors & DroneState.TRAFFIC and frame not in self.traffic:
            return f"the traffic of frame {frame}"
        if not synced or tick_of(frame) is None:
            return None
        tick = self.ticks.get(frame)
        if tick is None:
            return f"tick of frame {frame}"
        tasks = sum(t.frame == frame for t in self.tasks)
        if tasks < tick.tasks_for(state.drone_id):
            return f"{tick.tasks_for(state.drone_id) - tasks} task(s) of frame {frame}"
        gap = [s for s in range(self.map_taken + 1, tick.map_seq + 1) if s not in self.updates]
        if gap:
            return f"map update {gap[0]} (of {tick.map_seq}) for frame {frame}"
        return None

    def newest(self) -> int | None:
        """The newest frame whose state is held (an agent answers the newest one)."""
        return max(self.states, default=None)

    def newest_untimed_before(self, frame: int) -> int | None:
        """The newest frame before ``frame`` whose state is held and at which no tick takes
        effect (so that acting on it never waits for a tick)."""
        return max((f for f in self.states if f < frame and tick_of(f) is None), default=None)

    def take(self, frame: int, synced: bool) -> Due:
        """Everything due at ``frame`` (held or not; ask ``missing`` first), forgetting states
        of older frames: those were never answered and never will be."""
        state = self.states.pop(frame)
        for old in [f for f in self.states if f < frame]:
            del self.states[old]
        scans = [self.scans.pop(f) for f in sorted(self.scans) if f <= frame]
        sightings = [self.sightings.pop(f) for f in sorted(self.sightings) if f <= frame]
        traffic = [self.traffic.pop(f) for f in sorted(self.traffic) if f <= frame]
        ticks = [self.ticks.pop(f) for f in sorted(self.ticks) if f <= frame]
        if ticks:
            self.map_seq = max(self.map_seq, *(t.map_seq for t in ticks))
        due_tasks = sorted((t for t in self.tasks if not synced or t.frame <= frame),
                           key=lambda t: (t.frame, t.assignment))
        self.tasks = [t for t in self.tasks if synced and t.frame > frame]
        limit = self.map_seq if synced else max(self.updates, default=0)
        updates = [self.updates.pop(s) for s in sorted(self.updates) if s <= limit]
        self.map_taken = max(self.map_taken, *(u.seq for u in updates), 0)
        return Due(state, scans, sightings, traffic[-1] if traffic else None, ticks, due_tasks,
                   updates)
