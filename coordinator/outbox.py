"""What the coordinator publishes, stamped as the lockstep's rule asks (``common.ticks``)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import replace

from common.bus import Bus
from common.messages import (
    COORDINATOR,
    MapUpdate,
    MissionEvent,
    MissionPhase,
    MissionStatus,
    Task,
    Tick,
)


class Outbox:
    """The coordinator's publishers: tasks to each of ``drones``, events, statuses, map
    updates, and the tick that closes each frame's."""

    def __init__(self, bus: Bus, drones: Iterable[str]) -> None:
        keys = bus.keys
        self._tick = bus.publisher(keys.mission_tick)
        self._status = bus.publisher(keys.mission_status)
        self._tasks = {d: bus.publisher(keys.drone_task(d)) for d in drones}
        self._events = bus.publisher(keys.mission_event)
        self._updates = bus.publisher(keys.map_update)

    def tasks(self, tasks: Iterable[Task], frame: int) -> Counter[str]:
        """Publish ``tasks`` to take effect at ``frame``; how many went to each drone."""
        sent: Counter[str] = Counter()
        for task in tasks:
            self._tasks[task.drone_id].put(replace(task, frame=frame))
            sent[task.drone_id] += 1
        return sent

    def events(self, events: Iterable[MissionEvent]) -> None:
        for event in events:
            self._events.put(event)

    def status(self, status: MissionStatus) -> None:
        self._status.put(status)

    def update(self, update: MapUpdate) -> None:
        self._updates.put(update)

    def tick(self, frame: int, sim_time: float, phase: MissionPhase, map_seq: int,
             tasks: Counter[str]) -> None:
        """Everything that takes effect at ``frame``, decided at ``sim_time`` [s], is out."""
        drones = tuple(sorted(tasks))
        self._tick.put(Tick(COORDINATOR, frame, sim_time, phase.value, map_seq, drones,
                            tuple(tasks[d] for d in drones)))
